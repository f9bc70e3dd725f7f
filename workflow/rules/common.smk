# Helpers shared by the rules: config validation and the table of sweep cases.
from snakemake.utils import validate

validate(config, os.path.join(workflow.basedir, "workflow", "schemas", "config.schema.yaml"))

from vesiflow.runs.cases import cases_from_config

CASES = {case.id: case for case in cases_from_config(config)}


wildcard_constraints:
    case="|".join(sorted(CASES)),
    figure="phase_diagram|shape_gallery|time_series|cross_sections|meridians",


def case_params(wildcards):
    return CASES[wildcards.case].to_dict()


def init_files():
    return expand("results/cases/{case}/init.nc", case=sorted(CASES))


def summary_files():
    return expand("results/cases/{case}/summary.nc", case=sorted(CASES))


def model_params(wildcards):
    """The solver parameters (vesiflow.model.params.Params fields) of a case: the model and run
    sections, with the keys of family_run for the case's family over the run section (sweep
    cases only: an explicit case of the cases section, and a rule without a case, take the run
    section as it is)."""
    case = CASES.get(getattr(wildcards, "case", None))      # None: a rule of no case (compile_kernels)
    family_run = config.get("family_run", {}).get(case.family, {}) if case is not None and case.name is None else {}
    return {**config.get("model", {}), **config.get("run", {}), **family_run}


FIGURES = ["phase_diagram", "shape_gallery", "time_series", "cross_sections", "meridians"]


def all_outputs():
    return [
        "results/shapes.nc",
        "results/figures/initial_shapes.png",
        "results/sweep.nc",
        *expand("results/figures/{figure}.png", figure=FIGURES),
        # the paper's Figs 1-2 for its explicit cases (config "cases:")
        *expand("results/figures/cases/{case}.png", case=sorted(c for c in CASES if CASES[c].name is not None)),
    ]
