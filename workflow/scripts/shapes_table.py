from vesiflow.runs.io import logged
from vesiflow.analysis.sweep import write_shapes_table

with logged(snakemake.log[0]):
    write_shapes_table(list(snakemake.input), snakemake.output[0])
