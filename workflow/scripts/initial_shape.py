from vesiflow.runs.cases import CaseSpec, write_initial_shape
from vesiflow.runs.io import logged

with logged(snakemake.log[0]):
    write_initial_shape(CaseSpec.from_dict(snakemake.params.case), snakemake.output[0])
