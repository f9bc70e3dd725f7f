from vesiflow.analysis import plotting
from vesiflow.runs.io import logged

with logged(snakemake.log[0]):
    plotting.FIGURES[snakemake.wildcards.figure](snakemake.input[0], snakemake.output[0])
