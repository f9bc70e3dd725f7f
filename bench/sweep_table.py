"""Per-case table of a finished sweep (the workflow's ``results/``), optionally against a
second sweep of the same cases (issue 18: the default sweep with another time stepping).

Reads ``<dir>/results/sweep.nc`` (stop reason, t reached, final e and τ, ``energy_excess``
against the branch of the case's own shape class, area and volume drift, ``time_axis``), each
case's ``results/cases/<case>/run.nc`` (steps, median dt, its ratio to the explicit step
dt_safety · the bending limit, the ``time_dt_shape_rate`` and ``time_shape_mobility``
attributes) and ``results/benchmarks/simulate/<case>.tsv`` (the simulate job's wall seconds;
its ``cpu_time`` samples the process tree and undercounts, so it is not printed). Prints a markdown table; with ``--against DIR`` also the differences of e, τ and
energy_excess (this sweep minus that one) and both sweeps' summed wall time.

With ``--baseline-md docs/validation.md`` first a table against the default sweep recorded there
(e, its error against the branch, stop, t), with the energy law after the transient of each
run (``energy_rise_records`` of ``energy_law_records`` in sweep.nc, the largest relative rise
per record).

With ``--runs DIR2,...`` only a table from the run files of DIR and DIR2... (for ``--cases``): stop,
steps, final and least e, energy law, drifts, final max abs(u) (for directories without a
sweep.nc, e.g. a few cases run as targets).

Usage: ``python bench/sweep_table.py DIR [--against DIR] [--baseline-md docs/validation.md]``
``python bench/sweep_table.py DIR --runs DIR2[,DIR3] [--cases CASE,...]``
"""

from __future__ import annotations

import argparse
import csv
import re
from pathlib import Path

import numpy as np
import xarray as xr

from vesiflow.grid import Grid
from vesiflow.model import stepping
from vesiflow.model.params import Params


def _bench(path: Path) -> tuple[float, float]:
    """(wall s, CPU s) of a snakemake benchmark file (NaN if absent)."""
    if not path.exists():
        return float("nan"), float("nan")
    with open(path) as f:
        row = next(csv.DictReader(f, delimiter="\t"))
    return float(row["s"]), float(row.get("cpu_time", "nan"))


def load(root: str | Path) -> dict:
    """Per case (sorted as in sweep.nc): the columns of the table."""
    root = Path(root) / "results"
    sw = xr.load_dataset(root / "sweep.nc")
    rows = {}
    for i, case in enumerate(sw.case.values):
        case = str(case)
        with xr.open_dataset(root / "cases" / case / "run.nc") as run:
            dt = run.dt.values[1:]
            steps = int(run.step.values[-1])
            n = int(run.sizes["x"])
            p = Params()
            dt_expl = p.dt_safety * stepping.time_step_limits(Grid(n), p)["bending"]
            attrs = dict(run.attrs)
        wall, cpu = _bench(root / "benchmarks" / "simulate" / f"{case}.tsv")
        rows[case] = dict(
            stop=str(sw.stop_reason.values[i]), t=float(sw.t_final.values[i]), steps=steps,
            dt=float(np.median(dt)), gain=float(np.median(dt)) / dt_expl,
            e=float(sw.energy_final.values[i]), tau=float(sw.tau_compared.values[i]),
            excess=float(sw.energy_excess.values[i]) if "energy_excess" in sw else float("nan"),
            area=float(sw.area_drift_final.values[i]), volume=float(sw.volume_drift_final.values[i]),
            cls=str(sw.shape_class.values[i]), wall=wall, cpu=cpu,
            dtr=float(attrs.get("time_dt_shape_rate", np.nan)),
            mob=float(attrs.get("time_shape_mobility", np.nan)),
            slow=float(attrs.get("time_selective_slowdown", np.nan)),
            axis=str(attrs.get("time_axis", "?")),
            law=int(sw.energy_law_records.values[i]) if "energy_law_records" in sw else -1,
            rises=int(sw.energy_rise_records.values[i]) if "energy_rise_records" in sw else -1,
            rise_max=float(sw.energy_rise_max.values[i]) if "energy_rise_max" in sw else float("nan"))
    return rows


def baseline_md(path: str | Path, section: str) -> dict:
    """{(family, τ target): {e, error, stop, t}} of the sweep table under the heading that
    contains ``section`` in a markdown file."""
    text = Path(path).read_text()
    heading = re.search(r"^#+ .*" + re.escape(section), text, re.MULTILINE)
    if heading is None:
        raise SystemExit(f"{path}: no heading contains {section!r} (--baseline-section)")
    start = heading.start()
    out = {}
    for line in text[start:].splitlines()[1:]:
        if line.startswith("#"):
            break
        m = re.match(r"\|\s*(\w+) ([0-9.]+)\s*\|\s*\w+\s*\|\s*[0-9.]+\s*\|\s*([0-9.]+)\s*\|\s*([^|]+?)\s*\|"
                     r"[^|]*\|\s*(\w+)\s*\|\s*([0-9.]+)\s*\|", line)
        if m:
            out[(m[1], round(float(m[2]), 2))] = dict(e=float(m[3]), error=m[4], stop=m[5], t=float(m[6]))
    return out


def runs_table(dirs: list[str], cases: list[str] | None) -> None:
    """From the run files alone (no sweep.nc needed): per case and directory the stop, steps,
    final and least e, the energy law after the transient (:mod:`vesiflow.analysis.energy_law`),
    the drifts and the final max abs(u)."""
    from vesiflow.analysis import energy_law

    print("| case | run | stop (t) | steps | e end | e least (t) | energy rises after the transient: records (largest) "
          "| area / volume drift | max abs(u) at the end |")
    print("|" + "---|" * 9)
    names = cases or sorted({p.name for d in dirs for p in (Path(d) / "results" / "cases").iterdir()})
    for case in names:
        for d in dirs:
            path = Path(d) / "results" / "cases" / case / "run.nc"
            if not path.exists():
                continue
            with xr.open_dataset(path) as run:
                law = energy_law.energy_law(run)
                e = run.energy.values
                i = int(np.argmin(e))
                print(f"| {case.replace('-n64', '').replace('-tau', ' ')} | {Path(d).name} | {run.attrs.get('stop_reason')} "
                      f"({float(run.time[-1]):.4f}) | {int(run.step[-1])} | {e[-1]:.4f} | {e[i]:.4f} ({float(run.time[i]):.4f}) | "
                      f"{law.rises} of {law.checked} ({law.max_rise:+.1e}) | {100 * float(run.area_drift[-1]):+.2f} / "
                      f"{100 * float(run.volume_drift[-1]):+.2f} % | {float(run.max_velocity[-1]):.3f} |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("--against", default=None)
    ap.add_argument("--label", default="other", help="name of the --against sweep in the table")
    ap.add_argument("--baseline-md", default=None, help="markdown file holding a sweep table with rows "
                    "'| family tau | class | τ | e | error | d_max / d_rms | stop | t |' (docs/validation.md, "
                    "'The default sweep at 64³, session 8'): adds its e, error, stop, t and the differences")
    ap.add_argument("--baseline-section", default="The default sweep at 64³, session 8")
    ap.add_argument("--runs", default=None, help="comma-separated directories: only the run-file table "
                    "(runs_table) of these, for --cases (comma-separated case ids; default all)")
    ap.add_argument("--cases", default=None)
    a = ap.parse_args(argv)
    if a.runs:
        runs_table([a.dir] + a.runs.split(","), a.cases.split(",") if a.cases else None)
        return
    rows = load(a.dir)
    other = load(a.against) if a.against else None
    base = baseline_md(a.baseline_md, a.baseline_section) if a.baseline_md else None
    if base is not None:
        print("| case | base: stop (t), e, excess | stop (t) | steps | dt (× expl) | e | excess | Δe | area / volume drift | "
              "energy rises after the transient: records (largest) | wall s |")
        print("|" + "---|" * 11)
        for case, r in rows.items():
            key = case.replace("-n64", "").replace("-tau", " ")
            fam, tau = key.split()
            b = base[(fam, round(float(tau), 2))]
            print(f"| {fam} {float(tau):.2f} | {b['stop']} ({b['t']:.3f}), {b['e']:.4f}, {b['error']} | {r['stop']} ({r['t']:.3f}) | "
                  f"{r['steps']} | {r['gain']:.0f} | {r['e']:.4f} | {100 * r['excess']:+.2f} % | {r['e'] - b['e']:+.4f} | "
                  f"{100 * r['area']:+.2f} / {100 * r['volume']:+.2f} % | {r['rises']} of {r['law']} ({r['rise_max']:+.1e}) | "
                  f"{r['wall']:.0f} |")
        print(f"\nmax |Δe| {max(abs(r['e'] - base[(c.split('-')[0], round(float(c.split('-tau')[1][:5]), 2))]['e']) for c, r in rows.items()):.4f}; "
              f"within 1 % of the branch: {sum(abs(r['excess']) < 0.01 for r in rows.values())} of {len(rows)} "
              f"(base: {sum(abs(float(b['error'].replace('−', '-').rstrip(' %'))) < 1 for b in base.values())} of {len(base)})\n")
    if other:
        print(f"| case | {a.label}: stop (t), steps, e, excess, rises | stop (t) | steps | dt (× expl) | e | excess | Δe | "
              f"area / volume drift | energy rises after the transient: records (largest) | wall s ({a.label}) |")
        print("|" + "---|" * 11)
        for case, r in rows.items():
            o = other[case]
            print(f"| {case.replace('-n64', '').replace('-tau', ' ')} | {o['stop']} ({o['t']:.3f}), {o['steps']}, "
                  f"{o['e']:.4f}, {100 * o['excess']:+.2f} %, {o['rises']} of {o['law']} | {r['stop']} ({r['t']:.3f}) | "
                  f"{r['steps']} | {r['gain']:.0f} | {r['e']:.4f} | {100 * r['excess']:+.2f} % | {r['e'] - o['e']:+.4f} | "
                  f"{100 * r['area']:+.2f} / {100 * r['volume']:+.2f} % | {r['rises']} of {r['law']} ({r['rise_max']:+.1e}) | "
                  f"{r['wall']:.0f} ({o['wall']:.0f}) |")
    else:
        print("| case | class | stop | t | steps | dt (× expl) | dt·rate | e | τ | excess | area drift | vol drift | "
              "energy rises | wall s | time_axis |")
        print("|" + "---|" * 15)
        for case, r in rows.items():
            if r["axis"] == "physical":
                axis = "physical"
            elif np.isfinite(r["slow"]):
                axis = f"not (slowdown {r['slow']:.2f}, fitted)"
            else:
                axis = f"not (mobility {r['mob']:.3f})"
            print(f"| {case.replace('-n64', '').replace('-tau', ' ')} | {r['cls']} | {r['stop']} | {r['t']:.4f} | "
                  f"{r['steps']} | {r['dt']:.3g} ({r['gain']:.0f}) | {r['dtr']:.3f} | {r['e']:.4f} | {r['tau']:.4f} | "
                  f"{100 * r['excess']:+.2f} % | {r['area']:+.2e} | {r['volume']:+.2e} | {r['rises']} of {r['law']} "
                  f"({r['rise_max']:+.1e}) | {r['wall']:.1f} | {axis} |")
    tot = lambda rs, k: sum(r[k] for r in rs.values())  # noqa: E731
    print(f"\nsimulate jobs: wall {tot(rows, 'wall'):.0f} s, "
          f"steps {tot(rows, 'steps')}; max |area drift| {max(abs(r['area']) for r in rows.values()):.2e}, "
          f"max |volume drift| {max(abs(r['volume']) for r in rows.values()):.2e}; "
          f"{sum(r['stop'] in ('t_end', 'max_steps') for r in rows.values())} at the cap; "
          f"{sum(abs(r['excess']) < 0.01 for r in rows.values())} of {len(rows)} within 1 % of their branch; "
          f"time_axis physical: {sum(r['axis'] == 'physical' for r in rows.values())} of {len(rows)}")
    if other:
        print(f"{a.label}: wall {tot(other, 'wall'):.0f} s, steps {tot(other, 'steps')}, "
              f"{sum(r['stop'] in ('t_end', 'max_steps') for r in other.values())} at the cap, "
              f"{sum(abs(r['excess']) < 0.01 for r in other.values())} of {len(other)} within 1 %, max |area drift| "
              f"{max(abs(r['area']) for r in other.values()):.2e}, max |volume drift| "
              f"{max(abs(r['volume']) for r in other.values()):.2e}; "
              f"max |Δe| {max(abs(r['e'] - other[c]['e']) for c, r in rows.items()):.4f}, "
              f"max |Δexcess| {100 * max(abs(r['excess'] - other[c]['excess']) for c, r in rows.items()):.2f} %")


if __name__ == "__main__":
    main()
