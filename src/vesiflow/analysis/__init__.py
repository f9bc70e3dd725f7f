"""Layer 5, analysis: ``sweep`` (per-case files → tables and ``sweep.nc``), ``plotting``
(figures from datasets only), ``verify`` (the paper's theorem, eq 2 = eq 27, as a convergence
study). Reads datasets; never imports the solver (docs/architecture.md).
"""
