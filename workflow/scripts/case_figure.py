from vesiflow.analysis.plotting import case_snapshots
from vesiflow.runs.io import logged

with logged(snakemake.log[0]):
    case_snapshots(snakemake.input[0], snakemake.output[0])
