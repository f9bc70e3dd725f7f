from vesiflow.runs.cases import run_case
from vesiflow.runs.io import logged

with logged(snakemake.log[0]):
    run_case(snakemake.input[0], snakemake.params.model, snakemake.output[0], threads=snakemake.threads)
