"""Explicit against stabilised time stepping (stepping.py): time step, cost and the same physics.

Comparison (default): the same case run to the same end time with both schemes through
``vesiflow.runs.simulate`` (the production loop, adaptive dt), then a table of steps, median dt,
wall time, final reduced bending energy e, reduced volume τ, area and volume drift and the
largest relative rise of the total energy between diagnostics records (the energy law).

* case: a prolate spheroid τ = 0.9, R0 = 0.2, the paper's parameters with the default sweep's
  global area constraint κ = 1e6 (so that τ, the sweep's variable, is held);
* ``--quick``: N = 24 to t = 0.006 (< 1 min on the 2-core machine);
  default: N = 32 to t = 0.008.

The "equilibrium" of each run is the record of lowest total energy (after it both schemes
show a slow spurious rise of the energy; the table also gives the end values).

The last line is machine-readable:
``dt_ratio=<median stabilised dt / median explicit dt> energy_rel_diff=<|e_stab/e_expl - 1|>
tau_rel_diff=<|tau_stab/tau_expl - 1|>``.

``--paper-ellipsoid``: the paper's ellipsoid (a = b = 0.35, c = 0.1) at ``--n`` (64) with the
paper's parameters (no area constraint), stabilised with ``--gain`` (1000) to ``--t-end``
(4.5), printing progress every 10 % and the wall time — the issue's "64³ to t = 4.5 in 30 min";
``--kappa K`` adds the global area constraint and ``--area-gradient variational`` takes its
exact discrete gradient (README, "Known limits": the m = 2 rim mode at 64³ with κ = 1e6).

Usage: ``python bench/stabilised.py [--quick] [--n N] [--t-end T] [--gain G] [--symbol selective]``,
``python bench/stabilised.py --paper-ellipsoid [--n 64] [--gain 1000] [--kappa 1e6] [--area-gradient variational]``.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
import warnings

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.runs.simulate import simulate  # noqa: E402

KAPPA = 1.0e6


def run(grid, phi0, **params):
    p = Params(checkpoint_every_seconds=None, diagnostics_every=5, **params)
    t0 = time.perf_counter()
    ds = simulate(phi0, grid, p)
    wall = time.perf_counter() - t0
    e_tot = ds.total_energy.values
    rise = float(np.max(np.diff(e_tot) / e_tot[:-1])) if e_tot.size > 1 else 0.0
    k = int(np.argmin(e_tot))
    return {
        "t_min": float(ds.time.values[k]),
        "e_min": float(ds.energy.values[k]),
        "tau_min": float(ds.reduced_volume.values[k]),
        "steps": int(ds.step.values[-1]),
        "dt": float(np.median(ds.dt.values[1:])),
        "wall": wall,
        "e": float(ds.energy.values[-1]),
        "tau": float(ds.reduced_volume.values[-1]),
        "area_drift": float(ds.area_drift.values[-1]),
        "volume_drift": float(ds.volume_drift.values[-1]),
        "max_energy_rise": rise,
    }


def compare(n, t_end, gain, symbol="isotropic"):
    grid = Grid(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")        # the thin-shape warning at 24³
        phi0 = shapes.prolate(grid, 0.9, R0=0.2)
    common = dict(t_end=t_end, area_constraint=KAPPA)
    rows = {"explicit": run(grid, phi0, **common),
            "stabilised": run(grid, phi0, time_stepping="stabilised", dt_gain=gain, stabiliser_symbol=symbol,
                              **common)}
    print(f"prolate tau=0.9 R0=0.2, N={n}, t_end={t_end:g}, kappa={KAPPA:g}, paper Re/We/Wc; "
          f"stabilised dt_gain={gain:g}, stabiliser_symbol={symbol}")
    print(f"{'scheme':11s} {'steps':>6s} {'median dt':>10s} {'wall s':>7s} {'e end':>9s} {'tau end':>9s} "
          f"{'area drift':>11s} {'vol drift':>10s} {'max dE/E':>9s} | {'t(E min)':>9s} {'e':>9s} {'tau':>9s}")
    for name, r in rows.items():
        print(f"{name:11s} {r['steps']:6d} {r['dt']:10.3e} {r['wall']:7.1f} {r['e']:9.6f} {r['tau']:9.6f} "
              f"{r['area_drift']:+11.2e} {r['volume_drift']:+10.2e} {r['max_energy_rise']:+9.1e} | "
              f"{r['t_min']:9.2e} {r['e_min']:9.6f} {r['tau_min']:9.6f}")
    ex, st = rows["explicit"], rows["stabilised"]
    # the equilibrium of each run is taken where its total energy is lowest: after it, both
    # schemes show a slow spurious energy rise (see the closing note of issue 7)
    print(f"dt_ratio={st['dt'] / ex['dt']:.1f} energy_rel_diff={abs(st['e_min'] / ex['e_min'] - 1):.2e} "
          f"tau_rel_diff={abs(st['tau_min'] / ex['tau_min'] - 1):.2e}")


def paper_ellipsoid(n, t_end, gain, threads, filter_order=0, filter_time=None, every=50, kappa=0.0,
                    area_gradient="shape"):
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    grid = Grid(n)
    phi0 = shapes.ellipsoid(grid, 0.35, 0.35, 0.1)
    extra = {} if filter_time is None else {"filter_time": filter_time}
    p = Params(t_end=t_end, time_stepping="stabilised", dt_gain=gain, diagnostics_every=every,
               checkpoint_every_seconds=None, filter_order=filter_order, area_constraint=kappa,
               area_gradient=area_gradient, **extra)
    t0 = time.perf_counter()
    ds = simulate(phi0, grid, p, threads=threads)
    wall = time.perf_counter() - t0
    print(f"paper ellipsoid N={n} gain={gain:g} t_end={t_end:g} filter_order={p.filter_order} "
          f"filter_time={p.filter_time:g} kappa={p.area_constraint:g} area_gradient={p.area_gradient}: "
          f"{int(ds.step.values[-1])} steps, "
          f"wall {wall:.0f} s ({wall / 60:.1f} min), {1e3 * wall / ds.step.values[-1]:.1f} ms/step")
    for k in np.unique(np.linspace(0, ds.sizes["time"] - 1, 11).astype(int)):
        r = ds.isel(time=k)
        print(f"  t={float(r.time):7.3f} e={float(r.energy):.5f} tau={float(r.reduced_volume):.5f} "
              f"area drift={float(r.area_drift):+.3e} volume drift={float(r.volume_drift):+.3e} "
              f"max|u|={float(r.max_velocity):.3e} thinnest={float(r.min_thickness_cells):.1f} cells "
              f"tau_mesh={float(r.reduced_volume_mesh):.4f} area drift (mesh)={float(r.area_drift_mesh):+.3e}")
    rise = np.diff(ds.total_energy.values) / ds.total_energy.values[:-1]
    print(f"  stop_reason: {ds.attrs['stop_reason']}; largest rise of the total energy between records "
          f"{rise.max():+.2e}; rises in {int(np.sum(rise > 0))} of {rise.size} records")
    print(f"N={n} wall_s={wall:.0f} steps={int(ds.step.values[-1])}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 24 to t = 0.006 (under a minute)")
    ap.add_argument("--paper-ellipsoid", action="store_true")
    ap.add_argument("--n", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--gain", type=float, default=None)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--filter-order", type=int, default=0, help="Params.filter_order (0: off)")
    ap.add_argument("--filter-time", type=float, default=None, help="Params.filter_time")
    ap.add_argument("--every", type=int, default=50, help="diagnostics_every")
    ap.add_argument("--kappa", type=float, default=0.0, help="--paper-ellipsoid: Params.area_constraint")
    ap.add_argument("--area-gradient", default="shape", help="--paper-ellipsoid: Params.area_gradient")
    ap.add_argument("--symbol", default="isotropic", help="comparison: Params.stabiliser_symbol (issue 18)")
    a = ap.parse_args(argv)
    if a.paper_ellipsoid:
        paper_ellipsoid(a.n or 64, a.t_end or 4.5, a.gain or 1000.0, a.threads, a.filter_order, a.filter_time,
                        a.every, a.kappa, a.area_gradient)
        return
    n = a.n or (24 if a.quick else 32)
    t_end = a.t_end or (0.006 if a.quick else 0.008)
    compare(n, t_end, a.gain or Params().dt_gain, a.symbol)


if __name__ == "__main__":
    main()
