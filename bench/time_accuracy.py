"""Energy and e(t) curves of default-sweep cases: explicit reference against stabilised steps
(issue 18), and the stability of the stabilised variants over the sweep's run.

For each ``--cases`` (``family:tau``, default sweep families, R0 = 0.2, ``--n`` 32) and the
default sweep's model (config/config.yaml: Re = 0.01, We = 1e-4, Wc = 0.3, κ = 1e6,
``diagnostics_every`` 5) the case runs through ``vesiflow.runs.simulate`` (the production loop)
to ``--t-end``: once with the explicit scheme (unless ``--no-explicit``) and once per
``--variants`` (``symbol:gain[:accuracy[:margin[:redistance[:spread]]]]``, e.g. ``isotropic:100``,
``selective:100:0.1``, ``selective:100:none:0.25``, ``selective:1000:0.05::50`` (redistance_every 50
for that variant, overriding ``--redistance``; a sixth field ``spread``: redistance_spread; a seventh
the transport_scheme, e.g. ``selective:1000:0.05::25:spread:ab2``); symbols ``isotropic``, ``selective`` and ``semi/B/S`` (the
semi-implicit bending force): :func:`symbol_params`).
Printed per variant: steps, median dt and its ratio to the explicit run's, the largest relative
difference of the total energy and of the reduced bending energy e from the explicit run's at
the explicit run's record times (the variant's records interpolated linearly in time; e
relative to e − e_final of the explicit run would exaggerate near equilibrium, so relative to
e itself and, in ``de_rel``, to the explicit run's change e(0) − e(t_end)), the final e and τ,
the ``time_axis``/``time_shape_slowdown`` run attributes and the wall time. A variant that
blows up prints its error.

Usage: ``python bench/time_accuracy.py [--n 32] [--t-end 0.004] [--cases prolate:0.9,oblate:0.8]
[--variants isotropic:100,selective:100,selective:20] [--no-explicit] [--explicit-redistance 50]
[--redistance 0] [--at 0.001,0.002]``
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.runs.simulate import SimulationError, simulate  # noqa: E402

SWEEP_MODEL = dict(Re=0.01, We=1e-4, Wc=0.3, area_constraint=1e6, diagnostics_every=5,
                   checkpoint_every_seconds=None)


def run(phi0, grid, threads, **kw):
    t0 = time.perf_counter()
    ds = simulate(phi0, grid, Params(**SWEEP_MODEL, **kw), threads=threads)
    return ds, time.perf_counter() - t0


def symbol_params(sym):
    """Params of a variant's symbol: ``isotropic``/``selective`` (the volume stabiliser);
    ``semi[/B[/S]][+isotropic|+selective]``: the semi-implicit bending force
    (vesiflow.numerics.semi_implicit) with semi_implicit_bending B (default 1) and
    semi_implicit_stretching S (default 0: the stretch not predicted), without or with the
    volume stabiliser's stretching term of that symbol."""
    if not sym.startswith("semi"):
        return {"stabiliser_symbol": sym}
    head, _, stretch = sym.partition("+")
    parts = head.split("/")[1:]
    return {"semi_implicit": True,
            "semi_implicit_bending": float(parts[0]) if parts else 1.0,
            "semi_implicit_stretching": float(parts[1]) if len(parts) > 1 else 0.0,
            "stabiliser_symbol": stretch or "isotropic",
            "stabiliser_stretching": Params().stabiliser_stretching if stretch else 0.0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--t-end", type=float, default=0.004)
    ap.add_argument("--cases", default="prolate:0.9,oblate:0.8")
    ap.add_argument("--variants", default="isotropic:100,selective:100,selective:20")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--no-explicit", action="store_true")
    ap.add_argument("--explicit-redistance", type=int, default=0,
                    help="redistance_every of the explicit reference (0: never, the paper's scheme; at 64³ the "
                         "explicit run drifts without it, bench/relaxation_drift.py)")
    ap.add_argument("--at", default="", help="comma-separated times: also print e and the total energy of every "
                                             "run there (linear interpolation between records)")
    ap.add_argument("--redistance", type=int, default=0, help="redistance_every of the variants (0: as in production)")
    a = ap.parse_args(argv)
    grid = Grid(a.n)
    at = [float(x) for x in a.at.split(",") if x]

    def at_line(ds, label):
        if at:
            e = np.interp(at, ds.time.values, ds.energy.values)
            E = np.interp(at, ds.time.values, ds.total_energy.values)
            print(f"    {label} at t = {', '.join(f'{x:g}' for x in at)}: e {' '.join(f'{v:.4f}' for v in e)}; "
                  f"E {' '.join(f'{v:.2f}' for v in E)}", flush=True)

    print(f"N = {a.n}, t_end = {a.t_end:g}, default sweep model; de/e: max |e - e_expl| / e_expl, "
          f"de_rel: max |e - e_expl| / (e_expl(0) - e_expl(t_end)), dE/E: the same for the total energy")
    print(f"{'case':<14}{'variant':<22}{'steps':>6}{'dt':>10}{'dt/expl':>8}{'dE/E':>9}{'de/e':>9}{'de_rel':>8}"
          f"{'e_end':>8}{'tau_end':>8}{'slowdown':>9}{'wall_s':>8}  time_axis")
    for case in a.cases.split(","):
        fam, tau = case.split(":")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            phi0 = shapes.family(fam, grid, float(tau), R0=0.2)
        ref = None
        if not a.no_explicit:
            ref, wall = run(phi0, grid, a.threads, t_end=a.t_end, redistance_every=a.explicit_redistance)
            print(f"{fam + ' ' + tau:<14}{'explicit':<22}{int(ref.step.values[-1]):>6}"
                  f"{float(np.median(ref.dt.values[1:])):>10.3e}{1.0:>8.1f}{0.0:>9.4f}{0.0:>9.4f}{0.0:>8.4f}"
                  f"{float(ref.energy.values[-1]):>8.4f}{float(ref.reduced_volume.values[-1]):>8.4f}"
                  f"{ref.attrs['time_shape_slowdown']:>9.3f}{wall:>8.1f}  {ref.attrs['time_axis']}", flush=True)
            at_line(ref, "explicit")
        for var in a.variants.split(","):
            parts = var.split(":")
            kw = dict(time_stepping="stabilised", dt_gain=float(parts[1]), redistance_every=a.redistance,
                      **symbol_params(parts[0]))
            if len(parts) > 2 and parts[2] not in ("", "none"):
                kw["time_accuracy"] = float(parts[2])
            if len(parts) > 3 and parts[3] not in ("", "none"):
                kw["stabiliser_margin"] = float(parts[3])
            if len(parts) > 4 and parts[4] != "":
                kw["redistance_every"] = int(parts[4])
            if len(parts) > 5 and parts[5] == "spread":
                kw["redistance_spread"] = True
            if len(parts) > 6 and parts[6] != "":
                kw["transport_scheme"] = parts[6]
            try:
                ds, wall = run(phi0, grid, a.threads, t_end=a.t_end, **kw)
            except SimulationError as err:
                print(f"{fam + ' ' + tau:<14}{var:<22}  blew up: {err}", flush=True)
                continue
            dt = float(np.median(ds.dt.values[1:]))
            if ref is not None:
                t_r = ref.time.values
                e_i = np.interp(t_r, ds.time.values, ds.energy.values)
                E_i = np.interp(t_r, ds.time.values, ds.total_energy.values)
                e_r, E_r = ref.energy.values, ref.total_energy.values
                de = float(np.max(np.abs(e_i - e_r) / e_r))
                de_rel = float(np.max(np.abs(e_i - e_r)) / abs(e_r[0] - e_r[-1]))
                dE = float(np.max(np.abs(E_i - E_r) / E_r))
                ratio = dt / float(np.median(ref.dt.values[1:]))
            else:
                de = de_rel = dE = ratio = float("nan")
            print(f"{fam + ' ' + tau:<14}{var:<22}{int(ds.step.values[-1]):>6}{dt:>10.3e}{ratio:>8.1f}{dE:>9.4f}"
                  f"{de:>9.4f}{de_rel:>8.4f}{float(ds.energy.values[-1]):>8.4f}"
                  f"{float(ds.reduced_volume.values[-1]):>8.4f}{ds.attrs['time_shape_slowdown']:>9.3f}{wall:>8.1f}"
                  f"  {ds.attrs['time_axis']}", flush=True)
            at_line(ds, var)


if __name__ == "__main__":
    main()
