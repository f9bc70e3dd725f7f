"""Re-run one finished workflow case with some parameters changed, and print its energy law.

Reads the case's ``init.nc`` (the initial φ) and ``run.nc`` (its parameters, ``config`` attribute),
overrides ``--set KEY=VALUE`` (``vesiflow.model.params.Params`` fields; values parsed as YAML),
runs it in this process (one thread) and prints, beside the original run's, the energy law
after the transient (:func:`vesiflow.analysis.energy_law.energy_law`: records checked, rises,
largest rise per record), the reduced energy e at the end and the largest area drifts
(regularised, marching cubes). Usage::

    python bench/case_variants.py results/cases/oblate-tau0.900-n32 --set eps_cells=3
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import xarray as xr  # noqa: E402
import yaml  # noqa: E402

from vesiflow.analysis.energy_law import energy_law  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.runs.io import grid_from_dataset  # noqa: E402
from vesiflow.runs.simulate import SimulationError, simulate  # noqa: E402


def row(label, ds, wall=None):
    law = energy_law(ds)
    return (f"| {label} | {ds.sizes['time']} | {ds.attrs.get('stop_reason', '')} | {law.checked} | {law.rises} | "
            f"{law.max_rise:+.2e} ({law.max_rise_time:.4f}) | {float(ds.energy[-1]):.5f} | "
            f"{float(np.abs(ds.area_drift).max()):.2e} / {float(np.abs(ds.area_drift_mesh).max()):.2e} | "
            f"{'' if wall is None else f'{wall:.0f}'} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", help="a case folder with init.nc and run.nc")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    a = ap.parse_args(argv)
    run = xr.load_dataset(os.path.join(a.case, "run.nc"))
    init = xr.load_dataset(os.path.join(a.case, "init.nc"))
    params = json.loads(run.attrs["config"])["params"]
    changes = {}
    for item in a.set:
        key, _, value = item.partition("=")
        if key not in params:
            raise SystemExit(f"--set {item}: {key!r} is not a parameter of the run ({sorted(params)})")
        changes[key] = yaml.safe_load(value)
    params.update(changes)
    print("| run | records | stop | checked | rises | largest rise per record (t) | e at the end | "
          "max abs(area drift), regularised / mesh | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|")
    print(row(f"{run.attrs.get('case', a.case)} as run", run))
    t0 = time.perf_counter()
    try:
        ds = simulate(init.phi.values, grid_from_dataset(init), Params.from_dict(params), threads=1)
    except SimulationError as err:
        raise SystemExit(f"{changes}: {err}")
    print(row(", ".join(f"{k} = {v}" for k, v in changes.items()) or "re-run", ds, time.perf_counter() - t0))


if __name__ == "__main__":
    main()
