# Helpers shared by the rules: config validation and the table of sweep cases.
from snakemake.utils import validate

validate(config, os.path.join(workflow.basedir, "workflow", "schemas", "config.schema.yaml"))

from vesiflow.cases import cases_from_config

CASES = {case.id: case for case in cases_from_config(config)}


wildcard_constraints:
    case="|".join(sorted(CASES)),


def case_params(wildcards):
    return CASES[wildcards.case].to_dict()


def init_files():
    return expand("results/cases/{case}/init.nc", case=sorted(CASES))


def all_outputs():
    return ["results/shapes.nc", "results/figures/initial_shapes.png"]
