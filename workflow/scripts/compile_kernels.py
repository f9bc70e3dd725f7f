import logging
from pathlib import Path

from vesiflow.runs.io import logged
from vesiflow.runs.warmup import warm_up

with logged(snakemake.log[0]):
    seconds = warm_up(snakemake.params.model)
    logging.getLogger("vesiflow").info("Numba kernels compiled and cached in %.1f s", seconds)
    # the flag's content is fixed (the time goes to the log), so that the rule is deterministic
    Path(snakemake.output[0]).write_text("Numba kernels compiled and cached\n")
