"""Run one workflow rule on the stored fixtures and compare what it writes with the stored outputs.

The fixtures (``tests/workflow/unit/``) are one run of the workflow on ``unit/config.yaml``:
its ``results/`` tree (netCDF files as the rules wrote them; for a figure, ``<png>.json`` with
the pixel size of the PNG and the record of what it plotted, :mod:`spy/figure_spy`) and
``manifest.json``, the jobs of every rule (inputs, outputs). A rule's test copies the inputs of
its jobs into an empty folder, runs only that rule (``--allowed-rules``) and compares each output
with the stored one. ``regenerate.py`` rewrites the fixtures with the same :func:`run_rule`.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import xarray as xr

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
UNIT = HERE / "unit"
CONFIG = UNIT / "config.yaml"
MANIFEST = UNIT / "manifest.json"
SPY = HERE / "spy"
REGENERATE = "python tests/workflow/regenerate.py"

#: Global attributes that differ between two runs of the same code on the same inputs.
VOLATILE_ATTRS = frozenset({"created", "git_commit", "vesiflow_version", "compute_time_total_s"})
#: Variables that hold wall-clock times (compared for presence, dims and attributes, not values).
VOLATILE_VARIABLES = frozenset({"compute_time"})

#: Tolerance of the rules' netCDF outputs: |actual - expected| <= rtol (|expected| + scale), scale
#: the largest |expected| of the variable (so that entries near zero, e.g. phi on the membrane
#: or a drift of 1e-7, are held to the variable's magnitude). The rules that only rearrange,
#: reduce or interpolate their inputs (shapes table, case summary, sweep) and the initial shape
#: (closed forms, bisection to machine precision, sums) repeat bitwise on one machine; another
#: BLAS, SIMD width or numpy summation order changes sums by ~1e-16 relative: 1e-12 leaves a
#: factor 1e4.
DEFAULT_RTOL = 1e-12
#: Rules whose output amplifies rounding (bench/rule_tolerances.py; docs/validation.md, "Per-rule workflow tests").
RTOL = {
    # 10 stabilised time steps amplify rounding: measured 4.2e-12 with one ulp more in phi0 and
    # 1.6e-12 with numpy's AVX2 loops and OpenBLAS's AVX2 kernels off (FFTW_MEASURE may also
    # pick another algorithm per process; phi and p are stored as float32)
    "simulate": 1e-9,
    # a trust-region minimisation per tau through LAPACK: 1.1e-15 measured with OpenBLAS's SSE
    # kernels against AVX2; 1e-10 also allows a different iteration count elsewhere
    "reference_branches": 1e-10,
}
#: Variables whose value is rounding noise, compared with an absolute tolerance instead (the
#: rtol of the rule does not apply): the divergence left by the projection (1e-13 to 1.5e-12 in
#: the fixtures at velocities near 50; one ulp more in phi0 moves it by 10 %; a projection that
#: fails leaves O(|u| / h) ~ 1e3) and the residuals of the reference shapes (KKT 4e-15, shape
#: equation 7e-13 and 1.2e-11, spectral tail 5e-16, moved by up to 52 % by another SIMD path;
#: the tracer accepts a shape at a tail of 1e-8).
ABSOLUTE = {"max_divergence": 1e-9, "kkt_residual": 1e-10, "el_residual": 1e-10, "full_el_residual": 1e-10,
            "spectral_tail": 1e-10}
#: Figure records: the data handed to matplotlib come from the fixed inputs by arithmetic (and
#: marching cubes), bitwise repeatable on one machine.
FIGURE_RTOL = 1e-9


def rtol_of(rule: str) -> float:
    return RTOL.get(rule, DEFAULT_RTOL)


# ----------------------------------------------------------------------------- running
def snakemake_command(workdir: Path, *args: str) -> list[str]:
    """``python -m snakemake`` with this interpreter (CI runs the tests from a fresh venv) on the
    workflow with the unit config, in ``workdir``."""
    return [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "--directory", str(workdir),
            "--configfile", str(CONFIG), *args]


def spy_environment(spy_dir: Path) -> dict:
    """The environment that makes every Python process record its saved figures under ``spy_dir``."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SPY), *filter(None, [env.get("PYTHONPATH")])])
    env["VESIFLOW_FIGURE_SPY"] = str(spy_dir)
    return env


def run_rule(rule: str, jobs: list[dict], store: Path, workdir: Path, spy_dir: Path,
             timeout: float = 600) -> subprocess.CompletedProcess:
    """Copy the inputs of ``jobs`` (from ``store``) into the empty ``workdir`` and run only
    ``rule`` for their outputs."""
    for job in jobs:
        for name in job["inputs"]:
            dest = workdir / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(store / name, dest)
    targets = [name for job in jobs for name in job["outputs"]]
    cores = str(max(1, min(len(jobs), os.cpu_count() or 1)))
    cmd = snakemake_command(workdir, "--allowed-rules", rule, "--cores", cores, "--show-failed-logs", *targets)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=spy_environment(spy_dir))


def list_rules() -> list[str]:
    """Every rule of the workflow (``snakemake --list-rules``)."""
    out = subprocess.run(snakemake_command(ROOT, "--list-rules"), capture_output=True, text=True, timeout=300)
    if out.returncode != 0:
        raise RuntimeError(f"snakemake --list-rules failed:\n{out.stdout}\n{out.stderr}")
    return [line.strip() for line in out.stdout.splitlines() if re.fullmatch(r"\w+", line.strip())]


def dag_jobs() -> list[dict]:
    """Every job of the workflow on the unit config: rule, inputs, outputs (a forced dry run)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(snakemake_command(Path(tmp), "--dry-run", "--forceall"),
                             capture_output=True, text=True, timeout=600)
    text = out.stdout + "\n" + out.stderr
    if out.returncode != 0:
        raise RuntimeError(f"the dry run of the workflow on {CONFIG} failed:\n{text}")
    jobs = []
    for m in re.finditer(r"^(?:local)?rule (\w+):\n((?:    \S.*\n?)*)", text, re.M):
        fields = dict(re.findall(r"^    (\w+): (.*)$", m.group(2), re.M))
        split = lambda key: [f.strip() for f in fields.get(key, "").split(",") if f.strip()]  # noqa: E731
        jobs.append({"rule": m.group(1), "inputs": split("input"), "outputs": split("output")})
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", text.split("Job stats:", 1)[-1], re.M))
    found = {r: sum(j["rule"] == r for j in jobs) for r in {j["rule"] for j in jobs}}
    if not jobs or any(int(counts.get(r, -1)) != n for r, n in found.items()):
        raise RuntimeError(f"could not read the jobs from the dry run (Snakemake's format changed?): "
                           f"job stats {counts}, parsed {found}")
    return sorted(jobs, key=lambda j: (j["rule"], j["outputs"]))


def load_manifest() -> dict:
    return json.loads(MANIFEST.read_text()) if MANIFEST.exists() else {}


# ----------------------------------------------------------------------------- comparing
def compare_netcdf(actual: Path, expected: Path, rtol: float) -> list[str]:
    """Differences between two netCDF files by content: variables, coordinates, dims, dtypes,
    values (within ``rtol``, NaN where NaN), every attribute but :data:`VOLATILE_ATTRS`."""
    problems = []
    with xr.open_dataset(actual) as a, xr.open_dataset(expected) as e:
        a, e = a.load(), e.load()
        for kind, names_a, names_e in (("variables", a.data_vars, e.data_vars), ("coordinates", a.coords, e.coords)):
            if set(names_a) != set(names_e):
                problems.append(f"{kind}: extra {sorted(set(names_a) - set(names_e))}, "
                                f"missing {sorted(set(names_e) - set(names_a))}")
        if dict(a.sizes) != dict(e.sizes):
            problems.append(f"dimensions {dict(a.sizes)} != expected {dict(e.sizes)}")
        for name in sorted(set(a.variables) & set(e.variables)):
            problems += [f"{name}: {p}" for p in _compare_variable(a[name].variable, e[name].variable, rtol,
                                                                   name in VOLATILE_VARIABLES, ABSOLUTE.get(name))]
        attrs_a = {k: v for k, v in a.attrs.items() if k not in VOLATILE_ATTRS}
        attrs_e = {k: v for k, v in e.attrs.items() if k not in VOLATILE_ATTRS}
        for key in sorted(set(attrs_a) | set(attrs_e)):
            if not _same_attr(attrs_a.get(key), attrs_e.get(key)):
                problems.append(f"global attribute {key!r}: {_short(attrs_a.get(key))} != "
                                f"expected {_short(attrs_e.get(key))}")
    return problems


def _short(value, n=200) -> str:
    text = repr(value)
    return text if len(text) <= n else text[:n] + "..."


def _same_attr(x, y) -> bool:
    """Equal attributes, a NaN equal to a NaN (an attribute that is not defined for a run's
    scheme, e.g. ``time_selective_slowdown`` of the isotropic symbol)."""
    if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
        return np.array_equal(np.asarray(x), np.asarray(y), equal_nan=np.asarray(x).dtype.kind == "f")
    if isinstance(x, float) and isinstance(y, float) and np.isnan(x) and np.isnan(y):
        return True
    return x == y


def _compare_variable(a: xr.Variable, e: xr.Variable, rtol: float, volatile: bool,
                      atol: float | None = None) -> list[str]:
    if a.dims != e.dims or a.shape != e.shape:
        return [f"dims {a.dims}{a.shape} != expected {e.dims}{e.shape}"]
    problems = []
    if a.dtype != e.dtype:
        problems.append(f"dtype {a.dtype} != expected {e.dtype}")
    for key in sorted(set(a.attrs) | set(e.attrs)):
        if not _same_attr(a.attrs.get(key), e.attrs.get(key)):
            problems.append(f"attribute {key!r}: {_short(a.attrs.get(key))} != expected {_short(e.attrs.get(key))}")
    if volatile or problems:
        return problems
    va, ve = np.asarray(a.values), np.asarray(e.values)
    if ve.dtype.kind not in "fc":
        if not np.array_equal(va, ve):
            problems.append(f"values differ: {_short(va.tolist())} != expected {_short(ve.tolist())}")
        return problems
    fin_a, fin_e = np.isfinite(va), np.isfinite(ve)
    if not (np.array_equal(fin_a, fin_e) and np.array_equal(va[~fin_e], ve[~fin_e], equal_nan=True)):
        problems.append(f"NaN or infinite at other entries: {int((fin_a != fin_e).sum())} of {ve.size}")
        return problems
    if atol is not None:
        err = float(np.abs(va[fin_e].astype(np.float64) - ve[fin_e]).max(initial=0.0))
        if err > atol:
            problems.append(f"values differ by up to {err:.3g} > atol {atol:g}")
        return problems
    needed = relative_difference(va, ve)
    if needed > rtol:
        da, de = va[fin_e].astype(np.float64), ve[fin_e].astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            err = np.abs(da - de) / (np.abs(de) + np.abs(de).max())
        k = int(np.argmax(err))
        problems.append(f"values differ by up to {needed:.3g} > rtol {rtol:g} (relative to |expected| + the "
                        f"variable's largest |value|) at {int((err > rtol).sum())} of {de.size} entries "
                        f"(worst: {da[k]!r} against {de[k]!r})")
    return problems


def relative_difference(actual, expected) -> float:
    """The smallest rtol with |actual - expected| <= rtol (|expected| + max |expected|) at every
    finite entry; inf where a NaN or an infinity of one is not the same in the other."""
    a, e = np.asarray(actual, np.float64), np.asarray(expected, np.float64)
    fin_a, fin_e = np.isfinite(a), np.isfinite(e)
    if not (np.array_equal(fin_a, fin_e) and np.array_equal(a[~fin_e], e[~fin_e], equal_nan=True)):
        return math.inf
    if not fin_e.any():
        return 0.0
    a, e = a[fin_e], e[fin_e]
    err = np.abs(a - e)
    den = np.abs(e) + np.abs(e).max()
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(err == 0, 0.0, err / den)
    return float(ratio.max())


def netcdf_differences(actual: Path, expected: Path) -> dict[str, float]:
    """:func:`relative_difference` of every floating variable the two files share."""
    with xr.open_dataset(actual) as a, xr.open_dataset(expected) as e:
        return {name: relative_difference(a[name].values, e[name].values) for name in sorted(set(a.variables) & set(e.variables))
                if e[name].dtype.kind == "f" and name not in VOLATILE_VARIABLES and a[name].shape == e[name].shape}


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_size(path: Path) -> tuple[int, int]:
    """(width, height) of a PNG file from its header; ``ValueError`` if it is not a PNG."""
    head = Path(path).read_bytes()[:24]
    if len(head) < 24 or head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise ValueError(f"{path} is not a PNG file")
    return struct.unpack(">II", head[16:24])


def compare_figure(png: Path, record: Path, expected: Path) -> list[str]:
    """A valid PNG of the expected pixel size whose figure plotted what the expected record says."""
    import matplotlib.image

    want = json.loads(expected.read_text())
    try:
        width, height = png_size(png)
        pixels = matplotlib.image.imread(png)  # decodes the whole image (checksums included)
    except Exception as exc:  # noqa: BLE001 - any decoding failure is the finding
        return [f"{png.name}: not a valid PNG ({exc})"]
    problems = []
    if [width, height] != want["png_size"] or pixels.shape[:2] != (height, width):
        problems.append(f"{png.name}: {width}x{height} pixels, expected {want['png_size'][0]}x{want['png_size'][1]}")
    if not record.exists():
        return problems + [f"{png.name}: no record of what it plotted (the figure spy did not run: {record})"]
    problems += [f"{png.name}: {p}" for p in compare_records(json.loads(record.read_text()), want["record"])]
    return problems


def compare_records(actual, expected, rtol: float = FIGURE_RTOL, where: str = "") -> list[str]:
    """Differences between two figure records (:mod:`figure_spy`): the same calls in the same
    order with the same arguments, numbers within ``rtol`` of the scale of their array."""
    if isinstance(expected, dict) and "proj" in expected and isinstance(actual, dict):
        scale = max(abs(expected.get("min", 0.0)), abs(expected.get("max", 0.0)))
        problems = []
        for key in ("shape", "nonfinite"):
            if actual.get(key) != expected.get(key):
                problems.append(f"{where}{key}: {actual.get(key)} != expected {expected.get(key)}")
        for key in ("min", "max", "mean"):
            if key in expected and not math.isclose(actual.get(key, math.nan), expected[key], rel_tol=0.0,
                                                    abs_tol=rtol * scale):
                problems.append(f"{where}{key}: {actual.get(key)} != expected {expected[key]}")
        for key in ("l1", "proj"):
            if not math.isclose(actual.get(key, math.nan), expected[key], rel_tol=0.0,
                                abs_tol=rtol * max(expected["l1"], 1e-300)):
                problems.append(f"{where}{key}: {actual.get(key)} != expected {expected[key]}")
        return problems
    if isinstance(expected, dict):
        if not isinstance(actual, dict) or set(actual) != set(expected):
            return [f"{where}: {_short(actual)} != expected {_short(expected)}"]
        return [p for key in sorted(expected) for p in compare_records(actual[key], expected[key], rtol,
                                                                       f"{where}.{key}" if where else key)]
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            got = len(actual) if isinstance(actual, list) else actual
            return [f"{where}: {got} entries, expected {len(expected)} ({_short(actual)} != {_short(expected)})"]
        return [p for i, (x, y) in enumerate(zip(actual, expected)) for p in compare_records(x, y, rtol, f"{where}[{i}]")]
    if isinstance(expected, float) and isinstance(actual, (int, float)) and not isinstance(actual, bool):
        if not math.isclose(actual, expected, rel_tol=rtol, abs_tol=0.0) and not (math.isnan(actual)
                                                                                   and math.isnan(expected)):
            return [f"{where}: {actual!r} != expected {expected!r}"]
        return []
    return [] if actual == expected else [f"{where}: {_short(actual)} != expected {_short(expected)}"]


def compare_output(rule: str, name: str, workdir: Path, store: Path, spy_dir: Path) -> list[str]:
    """Differences between the output ``name`` of a job in ``workdir`` and its stored counterpart."""
    actual = workdir / name
    if not actual.exists():
        return [f"{name}: not written"]
    if name.endswith(".png"):
        return compare_figure(actual, spy_dir / (name + ".json"), store / (name + ".json"))
    if name.endswith(".nc"):
        return [f"{name}: {p}" for p in compare_netcdf(actual, store / name, rtol_of(rule))]
    return [] if actual.read_bytes() == (store / name).read_bytes() else [f"{name}: content differs"]


def record_difference(actual, expected) -> float:
    """The smallest rtol with which :func:`compare_records` finds no difference (inf when
    something other than a number differs)."""
    if isinstance(expected, dict) and "proj" in expected and isinstance(actual, dict):
        if any(actual.get(k) != expected.get(k) for k in ("shape", "nonfinite")):
            return math.inf
        scale = max(abs(expected.get("min", 0.0)), abs(expected.get("max", 0.0)))
        out = 0.0
        for key in ("min", "max", "mean", "l1", "proj"):
            if key in expected:
                den = scale if key in ("min", "max", "mean") else expected["l1"]
                err = abs(actual.get(key, math.nan) - expected[key])
                out = max(out, 0.0 if err == 0 else err / den if den else math.inf)
        return out
    if isinstance(expected, dict):
        if not isinstance(actual, dict) or set(actual) != set(expected):
            return math.inf
        return max([record_difference(actual[k], expected[k]) for k in expected], default=0.0)
    if isinstance(expected, list):
        if not isinstance(actual, list) or len(actual) != len(expected):
            return math.inf
        return max([record_difference(x, y) for x, y in zip(actual, expected)], default=0.0)
    if isinstance(expected, float) and isinstance(actual, (int, float)) and not isinstance(actual, bool):
        if actual == expected or (math.isnan(actual) and math.isnan(expected)):
            return 0.0
        return abs(actual - expected) / abs(expected) if expected else math.inf
    return 0.0 if actual == expected else math.inf
