"""Regenerate the fixtures of the per-rule workflow tests (tests/workflow/test_rules.py).

    python tests/workflow/regenerate.py              # every rule, from nothing
    python tests/workflow/regenerate.py RULE [...]   # these rules and every rule downstream of them

The jobs come from the workflow itself (a dry run on tests/workflow/unit/config.yaml), so a rule
added to workflow/rules/ is picked up. Each rule runs exactly as its test runs it
(rule_checks.run_rule), in dependency order, on the stored outputs of the rules before it; its
outputs are stored in tests/workflow/unit/results/ (as written; a figure as ``<png>.json``, its
pixel size and the record of what it plotted, and the PNG itself only if another rule reads it)
and the jobs of every rule in tests/workflow/unit/manifest.json. Run it after an intended change of a rule's output, and
commit the changed fixtures with the change.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import rule_checks  # noqa: E402
from rule_checks import CONFIG, MANIFEST, ROOT, UNIT  # noqa: E402


def rule_order(jobs: list[dict]) -> list[str]:
    """The rules in dependency order (a rule after every rule whose outputs it reads)."""
    producer = {o: j["rule"] for j in jobs for o in j["outputs"]}
    rules = list(dict.fromkeys(j["rule"] for j in jobs))
    needs = {r: {producer[i] for j in jobs if j["rule"] == r for i in j["inputs"] if i in producer} - {r}
             for r in rules}
    order = []
    while len(order) < len(rules):
        ready = [r for r in rules if r not in order and needs[r] <= set(order)]
        if not ready:
            raise SystemExit(f"cycle among rules {sorted(set(rules) - set(order))}")
        order += ready
    return order


def downstream(rules: set[str], jobs: list[dict]) -> set[str]:
    """``rules`` and every rule that reads, directly or not, an output of one of them."""
    out = set(rules)
    while True:
        made = {o for j in jobs if j["rule"] in out for o in j["outputs"]}
        more = {j["rule"] for j in jobs if set(j["inputs"]) & made} - out
        if not more:
            return out
        out |= more


def regenerate(requested: list[str]) -> None:
    jobs = rule_checks.dag_jobs()
    order = rule_order(jobs)
    listed = rule_checks.list_rules()
    missing = sorted(set(listed) - set(order))
    if missing:
        raise SystemExit(f"rules {missing} have no job on {CONFIG}: extend that config so that the workflow "
                         f"runs them, then regenerate")
    unknown = sorted(set(requested) - set(listed))
    if unknown:
        raise SystemExit(f"no rule {unknown} in the workflow (rules: {listed})")
    testable = [r for r in order if any(j["outputs"] for j in jobs if j["rule"] == r)]
    todo = [r for r in testable if r in downstream(set(requested), jobs)] if requested else testable
    consumed = {i for j in jobs if j["rule"] in testable for i in j["inputs"]}
    with tempfile.TemporaryDirectory(prefix="vesiflow-fixtures-") as tmp:
        tmp = Path(tmp)
        store = UNIT if requested else tmp / "store"
        for rule in todo:
            rule_jobs = [j for j in jobs if j["rule"] == rule]
            work, spy = tmp / rule / "work", tmp / rule / "spy"
            work.mkdir(parents=True)
            print(f"{rule}: {len(rule_jobs)} job(s)", flush=True)
            out = rule_checks.run_rule(rule, rule_jobs, store, work, spy)
            if out.returncode != 0:
                raise SystemExit(f"rule {rule} failed:\n{out.stdout[-4000:]}\n{out.stderr[-4000:]}")
            for name in (o for j in rule_jobs for o in j["outputs"]):
                src, dest = work / name, store / name
                dest.parent.mkdir(parents=True, exist_ok=True)
                if name.endswith(".png"):
                    record = spy / (name + ".json")
                    if not record.exists():
                        raise SystemExit(f"{rule}: the figure spy left no record of {name}")
                    size = list(rule_checks.png_size(src))
                    dest.with_name(dest.name + ".json").write_text(json.dumps(
                        {"png_size": size, "record": json.loads(record.read_text())}, indent=1, sort_keys=True)
                        + "\n")
                    if name in consumed:  # another rule reads the PNG itself
                        shutil.copyfile(src, dest)
                else:
                    shutil.copyfile(src, dest)
        old = rule_checks.load_manifest() if requested else {}
        # (a partial run keeps the entries of the other rules: the coverage test then names any
        # rule whose jobs changed, or that has no fixtures yet)
        manifest = {r: {"jobs": [{"inputs": j["inputs"], "outputs": j["outputs"]} for j in jobs if j["rule"] == r]}
                    if r in todo else old[r] for r in order if r in testable and (r in todo or r in old)}
        manifest.update({r: {"jobs": [], "untested": "writes no file (a target rule; the end-to-end test runs it)"}
                         for r in order if r not in testable})
        if not requested:
            if (UNIT / "results").exists():
                shutil.rmtree(UNIT / "results")
            shutil.copytree(store / "results", UNIT / "results")
        MANIFEST.write_text(json.dumps(manifest, indent=1) + "\n")
    total = sum(f.stat().st_size for f in (UNIT / "results").rglob("*") if f.is_file())
    print(f"fixtures: {len(todo)} rule(s) regenerated; {UNIT.relative_to(ROOT)}/results holds {total / 1024:.0f} kB")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("rules", nargs="*", help="rules to regenerate (default: all)")
    args = parser.parse_args(argv)
    np.seterr(all="raise")
    regenerate(args.rules)
    return 0


if __name__ == "__main__":
    sys.exit(main())
