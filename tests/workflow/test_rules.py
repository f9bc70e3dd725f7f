"""One test per workflow rule: the rule alone, on stored inputs, writes the stored outputs.

Each ``test_rule[<rule>]`` copies the inputs of the rule's jobs (tests/workflow/unit/manifest.json)
from tests/workflow/unit/results/ into an empty folder, runs only that rule with
``python -m snakemake --allowed-rules <rule>`` and compares every output: netCDF by content
(rule_checks.compare_netcdf: values within the rule's tolerance, attributes, dtypes, leaving out
creation time, git commit, version and wall-clock times), a figure as a valid PNG of the stored
pixel size whose record of plotted data (spy/figure_spy.py) matches the stored one. After an
intended change of a rule's output: ``python tests/workflow/regenerate.py <rule>``.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import pytest

import rule_checks
from rule_checks import REGENERATE

MANIFEST = rule_checks.load_manifest()
TESTED = sorted(r for r, spec in MANIFEST.items() if spec["jobs"])


def _run(rule, tmp):
    work, spy = tmp / "work", tmp / "spy"
    work.mkdir()
    return rule_checks.run_rule(rule, MANIFEST[rule]["jobs"], rule_checks.UNIT, work, spy), work, spy


@pytest.fixture(scope="module")
def rule_runs(request, tmp_path_factory):
    """The selected rules' runs, started together (one Snakemake per rule, as many at once as
    there are cores: most of each run is process start-up), each test waiting for its own."""
    selected = [item.callspec.params["rule"] for item in request.session.items
                if getattr(item, "originalname", None) == "test_rule" and hasattr(item, "callspec")]
    with ThreadPoolExecutor(max_workers=max(1, min(len(selected), os.cpu_count() or 1))) as pool:
        yield {rule: pool.submit(_run, rule, tmp_path_factory.mktemp(rule)) for rule in selected}


@pytest.mark.parametrize("rule", TESTED)
def test_rule(rule, rule_runs):
    out, work, spy = rule_runs[rule].result()
    hint = f"if the workflow or the rule changed on purpose, regenerate the fixtures: {REGENERATE} {rule}"
    assert out.returncode == 0, f"rule {rule} failed ({hint}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    problems = [p for job in MANIFEST[rule]["jobs"] for name in job["outputs"]
                for p in rule_checks.compare_output(rule, name, work, rule_checks.UNIT, spy)]
    assert not problems, f"rule {rule} wrote other outputs than its fixtures ({hint}):\n  " + "\n  ".join(problems)


def test_every_rule_and_job_has_fixtures():
    with ThreadPoolExecutor(max_workers=2) as pool:
        rules, jobs = pool.submit(rule_checks.list_rules), pool.submit(rule_checks.dag_jobs)
        rules, jobs = rules.result(), jobs.result()
    missing = sorted(set(rules) - set(MANIFEST))
    assert not missing, (f"rules without a unit test: {missing}; create their fixtures with "
                         f"{REGENERATE} {' '.join(missing)}")
    stale = sorted(set(MANIFEST) - set(rules))
    assert not stale, f"fixtures of rules the workflow no longer has: {stale}; rebuild them with {REGENERATE}"
    for rule in set(rules) - set(TESTED):
        assert MANIFEST[rule].get("untested"), rule
    # a new job of a tested rule (a figure added to the figure rule) or other inputs of a job
    key = lambda j: (tuple(j["inputs"]), tuple(j["outputs"]))  # noqa: E731
    changed = sorted({j["rule"] for j in jobs if j["outputs"]}
                     - {r for r in TESTED if sorted(map(key, MANIFEST[r]["jobs"])) ==
                        sorted(key(j) for j in jobs if j["rule"] == r)})
    assert not changed, (f"the jobs of rules {changed} are not those of their fixtures (new outputs or other "
                         f"inputs); regenerate them: {REGENERATE} {' '.join(changed)}")
