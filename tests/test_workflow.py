"""The Snakemake workflow: lint, config validation, and an end-to-end run on .test/config.yaml."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[1]


def snakemake(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), *args],
                          cwd=cwd, capture_output=True, text=True, timeout=600)


def test_lint_is_clean():
    out = snakemake("--lint")
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Lints for" not in out.stdout + out.stderr


def test_bad_config_fails_before_any_job(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid:\n  n: 8\nsweep:\n  oblate: [0.9]\n")
    out = snakemake("-n", "--directory", str(tmp_path), "--configfile", str(bad))
    assert out.returncode != 0
    text = out.stdout + out.stderr
    assert "8 is less than the minimum of 16" in text, text
    assert not (tmp_path / "results").exists()


def test_end_to_end_on_the_test_config(tmp_path):
    out = snakemake("-j2", "--directory", str(tmp_path), "--configfile", str(ROOT / ".test" / "config.yaml"))
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    table = xr.load_dataset(tmp_path / "results" / "shapes.nc")
    assert sorted(table.case.values) == ["oblate-tau0.900-n16", "prolate-tau0.900-n16"]
    for fig in ("initial_shapes", "phase_diagram", "shape_gallery", "time_series", "cross_sections"):
        assert (tmp_path / "results" / "figures" / f"{fig}.png").stat().st_size > 10_000, fig
    sweep = xr.load_dataset(tmp_path / "results" / "sweep.nc")
    assert list(sweep.case.values) == ["oblate-tau0.900-n16", "prolate-tau0.900-n16"]
    assert list(sweep.family.values) == ["oblate", "prolate"]
    # the .test config runs 40 steps of dt = 5e-6
    np.testing.assert_allclose(sweep.t_final, 2e-4, rtol=1e-12)
    for name, var in sweep.variables.items():
        assert var.attrs.get("long_name") and "units" in var.attrs, name
    for rule in ("initial_shape", "simulate", "case_summary"):
        for case in table.case.values:
            assert (tmp_path / "results" / "logs" / rule / f"{case}.log").exists(), rule
            assert (tmp_path / "results" / "benchmarks" / rule / f"{case}.tsv").exists(), rule
    # the per-case runs open lazily as one dataset (the README's analysis example)
    runs = xr.open_mfdataset(sorted((tmp_path / "results" / "cases").glob("*/run.nc")), combine="nested",
                             concat_dim="case")
    assert runs.sizes["case"] == 2 and runs.phi.chunks is not None
    runs.close()
    # the browsable report of the figures
    report = tmp_path / "report.html"
    out = snakemake("--directory", str(tmp_path), "--configfile", str(ROOT / ".test" / "config.yaml"),
                    "--report", str(report))
    assert out.returncode == 0 and report.stat().st_size > 100_000, out.stderr[-2000:]


def test_schema_model_and_run_sections_match_params():
    # The schema is the workflow's first gate; Params is the authoritative validation. They must
    # name the same fields with the same choices and bounds.
    from dataclasses import fields

    import yaml

    from vesiflow.model.params import _CHOICES, _RANGES, Params

    schema = yaml.safe_load((ROOT / "workflow" / "schemas" / "config.schema.yaml").read_text())
    props = {**schema["properties"]["model"]["properties"], **schema["properties"]["run"]["properties"]}
    assert set(props) == {f.name for f in fields(Params)}
    for name, spec in props.items():
        if name in _CHOICES:
            assert tuple(spec["enum"]) == _CHOICES[name], name
            continue
        lo, hi, lo_inc, hi_inc = _RANGES[name]
        if lo is not None:
            assert spec["minimum" if lo_inc else "exclusiveMinimum"] == lo, name
        if hi is not None:
            assert spec["maximum" if hi_inc else "exclusiveMaximum"] == hi, name


def test_every_config_validates_over_the_default_and_paper_runs_to_t_end():
    # Snakemake reads config/config.yaml first and merges a --configfile over it key by key, so a
    # config that means to switch off one of the default's run settings must set it to null; the
    # merged result must pass the schema and build Params. The paper's runs go to t = 4.5 (its
    # figures' times): the default sweep's stationarity stop must not be inherited.
    import yaml
    from snakemake.utils import update_config, validate

    from vesiflow.model.params import Params

    schema = str(ROOT / "workflow" / "schemas" / "config.schema.yaml")
    default = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    resolved = {}
    for path in sorted((ROOT / "config").glob("*.yaml")) + [ROOT / ".test" / "config.yaml"]:
        merged = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
        update_config(merged, yaml.safe_load(path.read_text()))
        validate(merged, schema)
        resolved[path.name if path.parent.name == "config" else ".test"] = Params.from_dict(
            {**merged["model"], **merged["run"]})
        for family, keys in merged.get("family_run", {}).items():     # each family's own run
            Params.from_dict({**merged["model"], **merged["run"], **keys})
    assert resolved["config.yaml"].stationary_window == default["run"]["stationary_window"] > 0
    paper = resolved["paper.yaml"]
    assert paper.stationary_window is None and paper.t_end == 4.5 and paper.area_constraint == 0.0


def test_family_run_overrides_the_run_section_of_one_family(tmp_path):
    """``family_run`` (the default sweep's stomatocytes: time_accuracy null) reaches that family's
    simulate jobs only: here the prolate runs to t_end 1e-5 (2 steps), the oblate to the run
    section's 2e-5; a misspelt key in it fails before any job."""
    cfg = tmp_path / "fam.yaml"
    cfg.write_text("grid:\n  n: 16\nsweep:\n  oblate: [0.9]\n  prolate: [0.9]\n  discocyte: []\n"
                   "  dumbbell: []\n  stomatocyte: []\nshape:\n  equivalent_radius: 0.18\n"
                   "run:\n  t_end: 2.0e-5\n  dt: 5.0e-6\n  diagnostics_every: 2\n"
                   "family_run:\n  prolate:\n    t_end: 1.0e-5\n")
    runs = [f"results/cases/{c}-tau0.900-n16/run.nc" for c in ("oblate", "prolate")]
    out = snakemake(*runs, "-j2", "--directory", str(tmp_path), "--configfile", str(cfg))   # (--configfile takes all that follows)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    t = [float(xr.load_dataset(tmp_path / r).time[-1]) for r in runs]
    np.testing.assert_allclose(t, [2e-5, 1e-5], rtol=1e-12)
    bad = tmp_path / "bad.yaml"
    bad.write_text("grid:\n  n: 16\nsweep:\n  oblate: [0.9]\nfamily_run:\n  prolate:\n    dt_gian: 7.0\n")
    out = snakemake("-n", "--directory", str(tmp_path / "b"), "--configfile", str(bad))
    assert out.returncode != 0 and "dt_gian" in out.stdout + out.stderr
