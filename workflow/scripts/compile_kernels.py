from pathlib import Path

from vesiflow.runs.io import logged
from vesiflow.runs.warmup import warm_up

with logged(snakemake.log[0]):
    seconds = warm_up(snakemake.params.model)
    Path(snakemake.output[0]).write_text(f"Numba kernels compiled and cached ({seconds:.1f} s)\n")
