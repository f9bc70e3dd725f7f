"""How far each workflow rule's outputs move under rounding: the evidence for the tolerances of
the per-rule tests (tests/workflow/rule_checks.py, RTOL and DEFAULT_RTOL).

For every rule with fixtures (or those named), on the stored inputs (tests/workflow/unit/):

- ``repeat``: the rule run again in a new process, as its test runs it (FFTW plans are measured
  per process, so a solver step may round differently);
- ``1-ulp inputs``: the rule run on inputs whose floating values are each moved by one unit in
  the last place of their dtype (random sign, seeded), a stand-in for another machine rounding
  the upstream steps differently ("-" for a rule without inputs).

Each column is the largest relative difference of the rule's outputs from the stored ones
(rule_checks.relative_difference; figure records: rule_checks.record_difference), the smallest
rtol that the test could use; ``margin`` is the test's rtol over the larger of the two.

    python bench/rule_tolerances.py [rule ...]
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "workflow"))
import rule_checks  # noqa: E402


def perturbed_store(jobs, store: Path, dest: Path, rng) -> None:
    """Copies of the jobs' inputs with every floating data value moved by one ulp of its dtype."""
    for name in {i for j in jobs for i in j["inputs"]}:
        src, out = store / name, dest / name
        out.parent.mkdir(parents=True, exist_ok=True)
        if not name.endswith(".nc"):
            shutil.copyfile(src, out)
            continue
        ds = xr.load_dataset(src)
        for var in ds.data_vars.values():
            if var.dtype.kind == "f":
                v = var.values
                sign = rng.choice([-1.0, 1.0], size=v.shape)
                var.values = (v + sign * np.spacing(np.abs(v).astype(v.dtype))).astype(v.dtype)
        ds.to_netcdf(out, engine="netcdf4")


def output_difference(rule, jobs, work: Path, spy: Path) -> float:
    worst = 0.0
    for name in (o for j in jobs for o in j["outputs"]):
        if name.endswith(".nc"):
            worst = max([worst, *rule_checks.netcdf_differences(work / name, rule_checks.UNIT / name).values()])
        elif name.endswith(".png"):
            import json

            got = json.loads((spy / (name + ".json")).read_text())
            want = json.loads((rule_checks.UNIT / (name + ".json")).read_text())["record"]
            worst = max(worst, rule_checks.record_difference(got, want))
    return worst


def run(rule, jobs, store, tmp: Path) -> float:
    work, spy = tmp / "work", tmp / "spy"
    work.mkdir(parents=True)
    out = rule_checks.run_rule(rule, jobs, store, work, spy)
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
    print(f"| rule | test rtol | repeat | 1-ulp inputs | margin |\n|---|---|---|---|---|", flush=True)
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
        worst = max(repeat, ulp or 0.0)
        margin = f"{rtol / worst:.1e}" if worst else "inf"
        print(f"| {rule} | {rtol:.0e} | {repeat:.1e} | {'-' if ulp is None else f'{ulp:.1e}'} | {margin} |",
              flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
