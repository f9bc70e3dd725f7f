from vesiflow.io import logged
from vesiflow.sweep import write_sweep

with logged(snakemake.log[0]):
    write_sweep(list(snakemake.input.summaries), snakemake.output[0], reference=snakemake.input.reference)
