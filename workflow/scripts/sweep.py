from vesiflow.runs.io import logged
from vesiflow.analysis.sweep import write_sweep

with logged(snakemake.log[0]):
    write_sweep(list(snakemake.input.summaries), snakemake.output[0], reference=snakemake.input.reference)
