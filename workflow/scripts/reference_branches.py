from vesiflow.runs.io import logged
from vesiflow.model.reference import BRANCHES, DEFAULT_TAUS, write_table

with logged(snakemake.log[0]):
    write_table(snakemake.output[0], c0=snakemake.params.c0, taus=snakemake.params.taus or DEFAULT_TAUS,
                branches=snakemake.params.branches or BRANCHES)
