# vesiflow sweep: initial shapes at many reduced volumes τ → (solver runs) → datasets → figures.
# Rules live in workflow/rules/, helpers in workflow/rules/common.smk, physics in config/.
import os

configfile: os.path.join(workflow.basedir, "config", "config.yaml")


include: "workflow/rules/common.smk"
include: "workflow/rules/shapes.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/sweep.smk"


rule all:
    input:
        all_outputs(),
    default_target: True
