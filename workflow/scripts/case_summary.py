from vesiflow.runs.io import logged
from vesiflow.analysis.sweep import write_case_summary

with logged(snakemake.log[0]):
    write_case_summary(snakemake.input[0], snakemake.output[0])
