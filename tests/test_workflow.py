"""The Snakemake workflow: lint, config validation, and an end-to-end run on .test/config.yaml."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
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
    assert (tmp_path / "results" / "figures" / "initial_shapes.png").stat().st_size > 10_000
    for case in table.case.values:
        assert (tmp_path / "results" / "logs" / "initial_shape" / f"{case}.log").exists()
        assert (tmp_path / "results" / "benchmarks" / "initial_shape" / f"{case}.tsv").exists()
