from vesiflow.runs.io import logged
from vesiflow.model.reference import write_table

with logged(snakemake.log[0]):
    write_table(snakemake.output[0], c0=snakemake.params.c0)
