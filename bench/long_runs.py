"""Long runs with and without redistancing (issue 17 targets), checkpointed, printing tables.

Cases (``--case``), each with the default sweep's model (config/config.yaml: paper Re, We, Wc,
global area constraint κ = 1e6, stabilised steps) unless ``--kappa 0``:

* ``prolate``: prolate τ = 0.9, R0 = 0.2 at ``--n`` 32, gain 100, to t = 1.0 (target 3: the
  total energy after its least value);
* ``paper-ellipsoid``: the paper's ellipsoid a = b = 0.35, c = 0.1 at ``--n`` 64, gain 1000, to
  t = 4.5 (target 1);
* ``paper-dumbbell``: the paper's dumbbell α = 0.22, w = 0.13, r = 0.18 (config/paper.yaml), likewise
  (target 1);
* ``thin``: a thin shape given as ``--phi0 FILE.npy`` at ``--n`` 48, gain 100, to t = 0.1
  (target 3: does it blow up?), e.g. the discocyte τ = 0.60, R0 = 0.3 of ``shapes.discocyte``
  (the sweep branch's family; 3.6 cells thick, curvature radius 4.4 cells at 48³);
* ``sweep``: one case of the default sweep (config/config.yaml: 64³, gain 1000, to t = 0.05
  or stationary, records every 5 steps), ``--family NAME --tau T --r0 R0`` (target 4: is the
  energy non-increasing per record after the transient?).

``--redistance-every K`` sets ``Params.redistance_every`` (0: the paper's scheme, never) and
``--redistance-tolerance X`` ``Params.redistance_tolerance`` (redistance at a check only when
the band has distorted by X since the last redistancing), ``--redistance-spread``
``Params.redistance_spread``;
``--r0-transport-force`` adds the transport of r0 to the variational elastic force
(``Params.elastic_r0_transport``; without it, the default, the gradient with r0 held fixed);
``--force-balance faces`` the balanced-force normal stresses (``Params.force_balance``).
``--no-thin-safeguard`` redistances everywhere, also in sheets thinner than ~8 cells (the
experiment behind the safeguard of :mod:`vesiflow.numerics.redistance`; it replaces
``redistance.redistance`` in this process by its ``keep_thin=False`` form).
``--stepping sweep`` takes the default sweep's time stepping from config/config.yaml (the
selective symbol and ``time_accuracy``: physical time) instead of the isotropic stabiliser at the
case's fixed gain that the long runs used so far.
``--checkpoint PATH`` resumes from / writes a checkpoint (every 300 s); ``--live PATH`` writes each
diagnostics row to a tab-separated file as it is recorded; ``--summarise PATH`` prints the table of
such a file (a run still going, or one that stopped) and exits.

Table: least total energy and the rise after it (relative: max over later records of
(E − E_min)/E_min, and the end value), max|u| after t = 0.5 (and whether it falls), the largest
area and volume drifts (regularised and marching cubes), the largest |τ − τ_mesh|, the number of
redistancings and their largest zero-set shift (cells), steps and wall time.

Usage: ``python bench/long_runs.py --case prolate --redistance-every 100``,
``python bench/long_runs.py --case paper-ellipsoid --redistance-every 100 --checkpoint ck.npz --live live.tsv``.
"""

from __future__ import annotations

import argparse
import functools
import logging
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from _paper_runs import PAPER_CASES, paper_shape  # noqa: E402
from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.numerics import redistance  # noqa: E402
from vesiflow.runs.simulate import SimulationError, simulate  # noqa: E402

CASES = {"prolate": dict(n=32, gain=100.0, t_end=1.0, every=50),
         "paper-ellipsoid": dict(n=64, gain=1000.0, t_end=4.5, every=50),
         "paper-dumbbell": dict(n=64, gain=1000.0, t_end=4.5, every=50),
         "thin": dict(n=48, gain=100.0, t_end=0.1, every=10),
         "sweep": dict(n=64, gain=1000.0, t_end=0.05, every=5)}
#: the default sweep's run keys (config/config.yaml) for ``--case sweep``
SWEEP_RUN = dict(stationary_window=0.01, stationary_velocity=0.1, stationary_rate=0.1)
#: the keys of config/config.yaml that ``--stepping sweep`` takes: the default sweep's time stepping
SWEEP_STEPPING = ("stabiliser_symbol", "stabiliser_margin", "transport_scheme", "time_accuracy", "dt_gain")
CONFIG = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "config", "config.yaml")


def sweep_stepping(path=CONFIG) -> dict:
    """The time stepping of the default sweep (``SWEEP_STEPPING`` of the ``model`` and ``run``
    sections of config/config.yaml): the selective symbol and the time-accurate step."""
    with open(path) as f:
        cfg = yaml.safe_load(f)
    merged = {**cfg.get("model", {}), **cfg.get("run", {})}
    return {k: merged[k] for k in SWEEP_STEPPING if k in merged}


def initial(case, grid, phi0=None, family=None):
    if phi0:
        phi = np.load(phi0)
        if phi.shape != grid.shape:
            raise SystemExit(f"--phi0 {phi0} has the shape {phi.shape}, the grid {grid.shape}")
        return phi
    if case == "prolate":
        return shapes.prolate(grid, 0.9, R0=0.2)
    if case in PAPER_CASES:
        return paper_shape(case, grid)
    if case == "sweep":
        if family is None:
            raise SystemExit("--case sweep needs --family NAME --tau T (and --r0 R0, default 0.2)")
        return shapes.family(family[0], grid, family[1], R0=family[2])
    raise SystemExit("--case thin needs --phi0 FILE.npy (the initial level set on the --n grid)")


def _below_from(t, u, bound) -> str:
    """The first time from which ``u`` stays below ``bound`` at every later record."""
    above = np.flatnonzero(u >= bound)
    if above.size == 0:
        return f"{t[0]:.4g}"
    return f"{t[above[-1] + 1]:.4g}" if above[-1] + 1 < t.size else "never (above at the last record)"


def summarise(df: pd.DataFrame, label: str = "") -> None:
    """Print the issue-17 table of a diagnostics frame (rows on ``time``)."""
    t = df["time"].to_numpy()
    e = df["total_energy"].to_numpy()
    k = int(np.argmin(e))
    rise_after = float(np.max((e[k:] - e[k]) / e[k]))
    rise_rec = np.diff(e) / e[:-1]
    late = t >= 0.5
    u_late = df["max_velocity"].to_numpy()[late]
    gap = np.abs(df["reduced_volume"] - df["reduced_volume_mesh"]).to_numpy()
    print(f"{label}: {len(t)} records, t = {t[0]:.4g} … {t[-1]:.4g}, step {int(df['step'].iloc[-1])}")
    print("| quantity | value |\n|---|---|")
    rows = [
        ("total energy at t = 0 / least / end", f"{e[0]:.6g} / {e[k]:.6g} (t = {t[k]:.4g}) / {e[-1]:.6g}"),
        ("rise after the least value (max, end), relative", f"{rise_after:.3e}, {(e[-1] - e[k]) / e[k]:.3e}"),
        ("records with a rise / largest rise between records", f"{int(np.sum(rise_rec > 0))} of {rise_rec.size} / "
                                                              f"{rise_rec.max() if rise_rec.size else 0:+.2e}"),
        ("max abs(u) after t = 0.5 (max, end)", f"{u_late.max():.3e}, {u_late[-1]:.3e}" if u_late.size else "n/a"),
        ("max abs(u) below 1e-2 at every record from t =", _below_from(t, df["max_velocity"].to_numpy(), 1e-2)),
    ]
    if "max_velocity_steps" in df:      # every step's flow, the steps after a redistancing included
        steps = df["max_velocity_steps"].to_numpy()
        rows += [
            ("max abs(u) of every step after t = 0.5 (max, last window)",
             f"{steps[late].max():.3e}, {steps[-1]:.3e}" if late.any() else "n/a"),
            ("max abs(u) of every step below 1e-2 from t =", _below_from(t, steps, 1e-2)),
        ]
    rows += [
        ("max abs(area drift), abs(volume drift) from t = 0.5, regularised / mesh",
         f"{np.abs(df['area_drift'][late]).max():.3e} / {np.abs(df['area_drift_mesh'][late]).max():.3e}, "
         f"{np.abs(df['volume_drift'][late]).max():.3e} / {np.abs(df['volume_drift_mesh'][late]).max():.3e}"
         if late.any() else "n/a"),
        ("max abs(area drift), regularised / mesh", f"{np.abs(df['area_drift']).max():.3e} / "
                                                f"{np.abs(df['area_drift_mesh']).max():.3e}"),
        ("max abs(volume drift), regularised / mesh", f"{np.abs(df['volume_drift']).max():.3e} / "
                                                  f"{np.abs(df['volume_drift_mesh']).max():.3e}"),
        ("max abs(tau - tau_mesh) (its t; at end)", f"{gap.max():.4f} (t = {t[int(np.argmax(gap))]:.4g}; {gap[-1]:.4f})"),
        ("tau (regularised, mesh) at the end", f"{df['reduced_volume'].iloc[-1]:.5f}, "
                                               f"{df['reduced_volume_mesh'].iloc[-1]:.5f}"),
        ("stretch range on the band at the end", f"{df['min_stretch'].iloc[-1]:.3f} … {df['max_stretch'].iloc[-1]:.3f}"),
        ("thinnest part (cells), least", f"{df['min_thickness_cells'].min():.2f}"),
    ]
    if "redistance_count" in df:
        shift = df["redistance_shift"].to_numpy()
        rows.append(("redistancings / largest zero-set shift recorded (cells)",
                     f"{int(df['redistance_count'].iloc[-1])} / "
                     f"{np.nanmax(shift):.3e}"))
    for name, value in rows:
        print(f"| {name} | {value} |")
    print("records:")
    for i in np.unique(np.linspace(0, len(t) - 1, 11).astype(int)):
        r = df.iloc[i]
        print(f"  t={r['time']:7.4f} E={r['total_energy']:.6g} e={r['energy']:.5f} tau={r['reduced_volume']:.5f} "
              f"tau_mesh={r['reduced_volume_mesh']:.5f} max|u|={r['max_velocity']:.3e} "
              f"area drift={r['area_drift']:+.2e} (mesh {r['area_drift_mesh']:+.2e})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=sorted(CASES), default="prolate")
    ap.add_argument("--n", type=int)
    ap.add_argument("--t-end", type=float)
    ap.add_argument("--gain", type=float)
    ap.add_argument("--stepping", choices=("long-run", "sweep"), default="long-run",
                    help="long-run: the isotropic stabiliser at the case's fixed gain (the setting of the "
                         "long runs so far); sweep: the default sweep's time stepping (config/config.yaml: "
                         "the selective symbol and time_accuracy, so time is physical; --gain then caps "
                         "the step as dt_gain does)")
    ap.add_argument("--kappa", type=float, default=1.0e6)
    ap.add_argument("--phi0", help="initial level set (.npy on the --n grid; --case thin needs it)")
    ap.add_argument("--redistance-every", type=int, default=0)
    ap.add_argument("--redistance-spread", action="store_true",
                    help="Params.redistance_spread: each correction applied over the next redistance_every steps")
    ap.add_argument("--redistance-tolerance", type=float,
                    help="Params.redistance_tolerance (default: none, redistance at every check)")
    ap.add_argument("--constraint-area", choices=("regularised", "corrected"), default="regularised",
                    help="Params.constraint_area: the area the constraint holds")
    ap.add_argument("--no-thin-safeguard", action="store_true")
    ap.add_argument("--r0-transport-force", action="store_true")
    ap.add_argument("--force-balance", choices=("cells", "faces"), default="cells",
                    help="Params.force_balance (faces: the balanced-force normal stresses)")
    ap.add_argument("--family", help="--case sweep: the shape family (shapes.family)")
    ap.add_argument("--tau", type=float, help="--case sweep: the reduced volume")
    ap.add_argument("--r0", type=float, default=0.2, help="--case sweep: the equivalent radius R0")
    ap.add_argument("--every", type=int, help="diagnostics_every")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoint")
    ap.add_argument("--live")
    ap.add_argument("--out", help="write the run's dataset (netCDF) here")
    ap.add_argument("--summarise", help="print the table of a live diagnostics file and exit")
    a = ap.parse_args(argv)
    if a.summarise:
        summarise(pd.read_csv(a.summarise, sep="\t"), a.summarise)
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    if a.no_thin_safeguard:
        redistance.redistance = functools.partial(redistance.redistance, keep_thin=False)
    c = CASES[a.case]
    n, t_end = a.n or c["n"], a.t_end or c["t_end"]
    grid = Grid(n)
    phi0 = initial(a.case, grid, a.phi0, (a.family, a.tau, a.r0) if a.family else None)
    stepping = sweep_stepping() if a.stepping == "sweep" else {}
    gain = a.gain or stepping.pop("dt_gain", None) or c["gain"]      # --gain, else the config's, else the case's
    stepping.pop("dt_gain", None)
    p = Params(t_end=t_end, time_stepping="stabilised", dt_gain=gain, area_constraint=a.kappa, **stepping,
               diagnostics_every=a.every or c["every"], redistance_every=a.redistance_every,
               redistance_tolerance=a.redistance_tolerance, redistance_spread=a.redistance_spread,
               constraint_area=a.constraint_area, elastic_r0_transport=a.r0_transport_force,
               force_balance=a.force_balance,
               checkpoint_every_seconds=300.0, **(SWEEP_RUN if a.case == "sweep" else {}))
    label = (f"{a.case}{' ' + a.family + ' tau=' + str(a.tau) if a.family else ''} N={n} gain={gain:g} kappa={a.kappa:g} t_end={t_end:g} "
             + (f"stepping=sweep ({', '.join(f'{k}={v}' for k, v in stepping.items())}) " if a.stepping == "sweep" else "") +
             f"redistance_every={a.redistance_every}" +
             (f" redistance_tolerance={a.redistance_tolerance:g}" if a.redistance_tolerance is not None else "") +
             (" spread" if a.redistance_spread else "") + (" no-thin-safeguard" if a.no_thin_safeguard else "") +
             (" r0-transport-force" if a.r0_transport_force else "") +
             (f" force_balance={a.force_balance}" if a.force_balance != "cells" else "") +
             (f" constraint_area={a.constraint_area}" if a.constraint_area != "regularised" else ""))
    t0 = time.perf_counter()
    try:
        ds = simulate(phi0, grid, p, threads=a.threads, checkpoint=a.checkpoint, live_diagnostics=a.live)
    except SimulationError as err:
        print(f"{label}: {err}")
        if a.live:
            summarise(pd.read_csv(a.live, sep="\t"), label + " (until the blow-up)")
        raise SystemExit(1)
    wall = time.perf_counter() - t0
    if a.out:
        ds.to_netcdf(a.out)
    df = ds[[v for v in ds.data_vars if ds[v].dims == ("time",)]].to_dataframe().reset_index()
    summarise(df, f"{label}, wall {wall:.0f} s, stop_reason {ds.attrs['stop_reason']}")


if __name__ == "__main__":
    main()
