from vesiflow.runs.io import logged
from vesiflow.analysis.plotting import initial_shapes_figure

with logged(snakemake.log[0]):
    initial_shapes_figure(snakemake.input[0], snakemake.output[0])
