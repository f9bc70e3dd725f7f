"""The comparisons of the per-rule tests find what they should and only that."""

from __future__ import annotations

import importlib.util
import json
import math

import numpy as np
import pytest
import xarray as xr

import rule_checks

_spec = importlib.util.spec_from_file_location("figure_spy", rule_checks.SPY / "figure_spy.py")
figure_spy = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(figure_spy)
fingerprint = figure_spy.fingerprint


def _dataset(rng) -> xr.Dataset:
    x = np.linspace(0.0, 1.0, 8)
    phi = rng.standard_normal((8, 8)) * 0.1
    phi[0, 0] = 0.0  # an entry at zero: held to the variable's scale
    ds = xr.Dataset(
        {"phi": (("x", "z"), phi, {"long_name": "level set", "units": "1"}),
         "drift": ((), 3e-7, {"long_name": "relative area change", "units": "1"}),
         "gap": (("x",), np.r_[np.inf, np.full(7, 2.5)], {"long_name": "gap", "units": "1"}),
         "energy": (("x",), np.r_[np.nan, np.ones(7)], {"long_name": "energy", "units": "1"}),
         "max_divergence": (("x",), np.full(8, 1e-13), {"long_name": "max |div u|", "units": "1"})},
        coords={"x": ("x", x, {"long_name": "x", "units": "1"}), "z": ("z", x, {"long_name": "z", "units": "1"})},
        attrs={"created": "2026-01-01T00:00:00", "git_commit": "abc", "vesiflow_version": "0.1.0",
               "config": '{"n": 16}', "title": "t"})
    return ds


def _compare(tmp_path, expected: xr.Dataset, actual: xr.Dataset, rtol=1e-12) -> list[str]:
    expected.to_netcdf(tmp_path / "e.nc")
    actual.to_netcdf(tmp_path / "a.nc")
    return rule_checks.compare_netcdf(tmp_path / "a.nc", tmp_path / "e.nc", rtol)


def test_provenance_is_left_out(tmp_path, rng):
    ds = _dataset(rng)
    other = ds.copy(deep=True)
    other.attrs.update(created="2027-05-05T12:00:00", git_commit="def-dirty", vesiflow_version="0.2.0")
    assert _compare(tmp_path, ds, other) == []


@pytest.mark.parametrize("change, needle", [
    (lambda d: d["phi"].values.__setitem__((2, 3), d["phi"].values[2, 3] * (1 + 1e-10)), "phi: values differ"),
    (lambda d: d["phi"].values.__setitem__((0, 0), 1e-12 * float(abs(d["phi"]).max()) * 10), "phi: values differ"),
    (lambda d: d.__setitem__("drift", d["drift"] * (1 + 1e-10)), "drift: values differ"),
    (lambda d: d["gap"].values.__setitem__(0, 2.5), "gap: NaN or infinite"),
    (lambda d: d["energy"].values.__setitem__(0, 1.0), "energy: NaN or infinite"),
    (lambda d: d["phi"].attrs.__setitem__("units", "m"), "phi: attribute 'units'"),
    (lambda d: d.attrs.__setitem__("config", '{"n": 32}'), "global attribute 'config'"),
    (lambda d: d.__setitem__("extra", ((), 1.0)), "variables: extra ['extra']"),
    (lambda d: d["max_divergence"].values.__setitem__(3, 1e-3), "max_divergence: values differ by up to"),
])
def test_a_change_is_found_and_named(tmp_path, rng, change, needle):
    ds = _dataset(rng)
    other = ds.copy(deep=True)
    change(other)
    problems = _compare(tmp_path, ds, other)
    assert any(needle in p for p in problems), problems


def test_a_nan_attribute_equals_a_nan_and_not_a_number(tmp_path, rng):
    """An attribute undefined for a run's scheme is NaN in both files: no difference; a NaN
    against a number is one."""
    ds = _dataset(rng)
    ds.attrs["time_selective_slowdown"] = float("nan")
    assert _compare(tmp_path, ds, ds.copy(deep=True)) == []
    other = ds.copy(deep=True)
    other.attrs["time_selective_slowdown"] = 1.0
    assert any("global attribute 'time_selective_slowdown'" in p for p in _compare(tmp_path, ds, other))


def test_dtype_change_is_found(tmp_path, rng):
    ds = _dataset(rng)
    other = ds.copy(deep=True)
    other["phi"] = other["phi"].astype(np.float32)
    assert any("phi: dtype float32 != expected float64" in p for p in _compare(tmp_path, ds, other, rtol=1e-6))


def test_a_change_within_the_tolerance_passes(tmp_path, rng):
    ds = _dataset(rng)
    other = ds.copy(deep=True)
    other["phi"] = other["phi"] * (1 + 1e-13)
    other["drift"] = other["drift"] * (1 + 1e-13)
    other["max_divergence"] = other["max_divergence"] * 10  # rounding noise: an absolute tolerance
    assert _compare(tmp_path, ds, other) == []


def test_relative_difference_is_the_smallest_passing_rtol(rng):
    e = rng.standard_normal(50)
    a = e + 1e-9 * rng.standard_normal(50)
    r = rule_checks.relative_difference(a, e)
    assert np.all(np.abs(a - e) <= r * (np.abs(e) + np.abs(e).max()) * (1 + 1e-12))
    assert np.any(np.abs(a - e) > 0.999 * r * (np.abs(e) + np.abs(e).max()))
    assert rule_checks.relative_difference([1.0, np.nan], [1.0, 2.0]) == math.inf


def test_figure_records(rng):
    data = rng.standard_normal(40)
    record = {"calls": [{"call": "plot", "axes": 0, "args": [fingerprint(data), "o"], "kwargs": {"label": "a"}}],
              "axes": [{"title": "t", "xlabel": "x", "ylabel": "y", "legend": ["a"]}], "suptitle": ""}
    same = json.loads(json.dumps(record))
    assert rule_checks.compare_records(same, record) == []
    moved = data.copy()
    moved[7] += 1e-6
    swapped = data.copy()
    swapped[[3, 4]] = swapped[[4, 3]]
    for args, needle in (([fingerprint(moved), "o"], "proj"), ([fingerprint(swapped), "o"], "proj"),
                         ([fingerprint(data), "s"], "args[1]"), ([fingerprint(data[:-1]), "o"], "shape")):
        other = json.loads(json.dumps(record))
        other["calls"][0]["args"] = args
        problems = rule_checks.compare_records(other, record)
        assert any(needle in p for p in problems), (needle, problems)
    other = json.loads(json.dumps(record))
    other["axes"][0]["title"] = "u"
    assert rule_checks.compare_records(other, record) == ["axes[0].title: 'u' != expected 't'"]
    other["calls"].append(other["calls"][0])
    assert any("calls: 2 entries, expected 1" in p for p in rule_checks.compare_records(other, record))


def test_png_size_reads_the_header(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(3, 2))
    fig.savefig(tmp_path / "f.png", dpi=50)
    plt.close(fig)
    assert rule_checks.png_size(tmp_path / "f.png") == (150, 100)
    (tmp_path / "g.png").write_bytes(b"GIF89a" + bytes(30))
    with pytest.raises(ValueError, match="not a PNG"):
        rule_checks.png_size(tmp_path / "g.png")
