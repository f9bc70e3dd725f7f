"""How far each workflow rule's outputs move under rounding: the evidence for the tolerances of
the per-rule tests (tests/workflow/rule_checks.py, RTOL and DEFAULT_RTOL).

For every rule with fixtures (or those named), on the stored inputs (tests/workflow/unit/):

- ``repeat``: the rule run again in a new process, as its test runs it (FFTW plans are measured
  per process, so a solver step may round differently);
- ``1-ulp inputs``: the rule run on inputs whose float64 values are each moved by one unit in
  the last place (random sign, seeded): how much the rule amplifies a rounding difference in its
  own float64 arithmetic, as another machine's would make ("-" for a rule without inputs;
  float32 inputs are left, a rule that copies them would only report the perturbation);
- ``other SIMD``: the rule run with numpy's AVX2 loops off (``NPY_DISABLE_CPU_FEATURES=X86_V3``)
  and OpenBLAS's SSE kernels (``OPENBLAS_CORETYPE=Nehalem``), a stand-in for another CPU
  (FFTW's and Numba's code paths stay).

Each column is the largest relative difference of the rule's outputs from the stored ones
(rule_checks.relative_difference; figure records: rule_checks.record_difference), the smallest
rtol that the test could use; ``margin`` is the test's rtol over the larger of the two.

    python bench/rule_tolerances.py [rule ...]
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "workflow"))
import rule_checks  # noqa: E402


def perturbed_store(jobs, store: Path, dest: Path, rng) -> None:
    """Copies of the jobs' inputs with every float64 data value moved by one ulp."""
    for name in {i for j in jobs for i in j["inputs"]}:
        src, out = store / name, dest / name
        out.parent.mkdir(parents=True, exist_ok=True)
        if not name.endswith(".nc"):
            shutil.copyfile(src, out)
            continue
        ds = xr.load_dataset(src)
        for var in ds.data_vars.values():
            if var.dtype == np.float64:
                v = var.values
                sign = rng.choice([-1.0, 1.0], size=v.shape)
                var.values = (v + sign * np.spacing(np.abs(v).astype(v.dtype))).astype(v.dtype)
        ds.to_netcdf(out, engine="netcdf4")


def output_difference(rule, jobs, work: Path, spy: Path) -> float:
    worst = 0.0
    for name in (o for j in jobs for o in j["outputs"]):
        if name.endswith(".nc"):
            diffs = rule_checks.netcdf_differences(work / name, rule_checks.UNIT / name)
            worst = max([worst, *(v for k, v in diffs.items() if k not in rule_checks.ABSOLUTE)])
        elif name.endswith(".png"):
            import json

            got = json.loads((spy / (name + ".json")).read_text())
            want = json.loads((rule_checks.UNIT / (name + ".json")).read_text())["record"]
            worst = max(worst, rule_checks.record_difference(got, want))
    return worst


OTHER_SIMD = {"NPY_DISABLE_CPU_FEATURES": "X86_V3", "OPENBLAS_CORETYPE": "Nehalem"}


def run(rule, jobs, store, tmp: Path, env: dict | None = None) -> float:
    work, spy = tmp / "work", tmp / "spy"
    work.mkdir(parents=True)
    saved = {k: os.environ.get(k) for k in env or {}}
    os.environ.update(env or {})
    try:
        out = rule_checks.run_rule(rule, jobs, store, work, spy)
    finally:
        for k, v in saved.items():
            os.environ.pop(k) if v is None else os.environ.__setitem__(k, v)
    if out.returncode != 0:
        raise SystemExit(f"{rule} failed:\n{out.stderr[-3000:]}")
    return output_difference(rule, jobs, work, spy)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rules", nargs="*")
    args = parser.parse_args(argv)
    manifest = rule_checks.load_manifest()
    rules = args.rules or [r for r, spec in manifest.items() if spec["jobs"]]
    rng = np.random.default_rng(20110212)
    print("| rule | test rtol | repeat | 1-ulp inputs | other SIMD | margin |\n|---|---|---|---|---|---|", flush=True)
    for rule in rules:
        jobs = manifest[rule]["jobs"]
        rtol = rule_checks.RTOL.get(rule, rule_checks.FIGURE_RTOL if any(
            o.endswith(".png") for j in jobs for o in j["outputs"]) else rule_checks.DEFAULT_RTOL)
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            repeat = run(rule, jobs, rule_checks.UNIT, tmp / "repeat")
            if any(j["inputs"] for j in jobs):
                perturbed_store(jobs, rule_checks.UNIT, tmp / "store", rng)
                ulp = run(rule, jobs, tmp / "store", tmp / "ulp")
            else:
                ulp = None
            simd = run(rule, jobs, rule_checks.UNIT, tmp / "simd", OTHER_SIMD)
        worst = max(repeat, ulp or 0.0, simd)
        margin = f"{rtol / worst:.1e}" if worst else "inf"
        print(f"| {rule} | {rtol:.0e} | {repeat:.1e} | {'-' if ulp is None else f'{ulp:.1e}'} | {simd:.1e} | "
              f"{margin} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
