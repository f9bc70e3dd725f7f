"""Layer 4, runs: ``simulate`` (the loop and its observers), ``diagnostics`` (what a run
records), ``checkpoint``, ``io`` (atomic netCDF, CF attributes, provenance, job logs), ``cases``
(case ids, the initial shape and run of one case). Imports the layers above (docs/architecture.md).
"""
