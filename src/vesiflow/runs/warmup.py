"""Compile the Numba kernels of a run once, before the cases of a sweep fan out.

Every kernel is compiled with ``cache=True``: the machine code goes to the ``__pycache__``
directories beside the sources (or ``$NUMBA_CACHE_DIR``) and a later process loads it instead of
compiling. On a fresh machine, though, the first cases of ``snakemake -j2`` start together and
each compiles everything at once. :func:`warm_up` runs the model of a sweep on a tiny grid
(a 16³ prolate, a few steps, the diagnostics of every step), which compiles and caches every
kernel with the signatures a run uses (Numba specialises on the array types, not their sizes),
so that the cases that follow only load it. The workflow's ``compile_kernels`` rule calls it
before any ``simulate`` job; ``python -m vesiflow.runs.warmup`` does it by hand.
"""

from __future__ import annotations

import argparse
import logging
import time
import warnings
from typing import Mapping

from vesiflow.grid import Grid
from vesiflow.model import shapes
from vesiflow.model.params import Params

__all__ = ["warm_up", "main"]

log = logging.getLogger(__name__)


def warm_up(params: Params | Mapping | None = None, n: int = 16, steps: int = 3) -> float:
    """Run ``steps`` steps of ``params`` (a :class:`Params` or a dict of its fields; the model
    of a sweep) on an ``n``³ prolate with the diagnostics of every step, on one thread;
    returns the wall time in seconds (compilation included, unless the cache had it)."""
    from vesiflow.runs.simulate import simulate

    base = params.to_dict() if isinstance(params, Params) else dict(params or {})
    base.update(t_end=1.0, max_steps=steps, diagnostics_every=1, dt=None, equilibrium_tol=None,
                output_interval=None, checkpoint_every_steps=None, checkpoint_every_seconds=None)
    grid = Grid(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)   # the tiny prolate is thin in cells
        phi = shapes.prolate(grid, 0.9, R0=0.2)
    t0 = time.perf_counter()
    simulate(phi, grid, Params.from_dict(base), threads=1)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, help="workflow config whose model section is warmed up")
    args = ap.parse_args(argv)
    model = {}
    if args.config:
        import yaml

        with open(args.config) as fh:
            model = dict((yaml.safe_load(fh) or {}).get("model", {}))
    print(f"kernels compiled and cached in {warm_up(model):.1f} s")


if __name__ == "__main__":
    main()
