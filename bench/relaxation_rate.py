"""Relaxation rate of a near-sphere: explicit reference against stabilised steps (issue 18).

Case (the issue's): a prolate spheroid with semi-axes R/√1.06, R/√1.06, 1.06 R (R = 0.2, the
volume of the sphere of radius R) at ``--n`` (32), the default sweep's model parameters
(We = 1e-4, Wc = 0.3, α = λ = 1) but ``--re`` (1e-3), no area constraint, walls, u = 0 at t = 0.
Observable: the quadrupole moment of the inside about its centroid,
``Q = ∫ (1 − H_ε) (3 (z − z_c)² − |x − x_c|²) dx / ∫ (1 − H_ε) dx`` (H_ε the run's regularised
Heaviside), sampled every step, fitted with ``A e^(−r t) + c`` on ``t ≥ --t-skip`` up to
``--t-end``. Each run takes its own adaptive step (``Stepper.stable_dt``, as in production).

Rows: the reference (``--reference explicit``: the explicit scheme, rate r_explicit;
``lowpass:TAU``: the explicit scheme with the order-16 grid-scale filter of φ at filter_time
TAU, i.e. without the under-resolved content that drives the explicit Q(t) after t ≈ 4e-4;
``redistance:K``: the explicit scheme with φ redistanced every K steps, ``Params.redistance_every``
(``redistance:K:spread``: each correction spread over the K steps, ``Params.redistance_spread``),
which removes the non-distance content that the band's own shear writes into φ and that drives
the explicit 64³ Q(t) through zero at a constant rate, bench/relaxation_drift.py;
cached in ``--cache`` so that a second call does not redo it), then the stabilised scheme at each ``--gains`` for each
``--symbols`` (``isotropic``: today's ``dt (s5 k⁵ + s3 k³)``; ``selective``: the scale-selective
symbol of :func:`vesiflow.model.stepping.stabiliser_cut`; ``semi``, ``semi+isotropic``,
``semi+selective``: the semi-implicit bending force of :mod:`vesiflow.numerics.semi_implicit`
without / with the volume stabiliser's stretching term of that symbol, model-rate factor
``--si-bending``) and each ``--accuracy`` (the
``time_accuracy`` tolerance; ``none`` = the gain alone sets dt); ``--redistance K`` gives the
stabilised runs ``redistance_every`` K too (default 0), ``--transport`` their ``transport_scheme``. Columns: the median dt, its
ratio to the explicit step (dt_safety · the bending limit, the explicit run's own dt), the
steps, the fitted rate and its ratio to r_explicit, the fit's rms residual relative to |A|, the
symbol's slowdown factor at the shape scale k = 1/R (``shape_slowdown``) and the wall time.

Usage: ``python bench/relaxation_rate.py [--n 32] [--re 1e-3] [--gains 20,100]
[--symbols isotropic,selective] [--accuracy none,0.05] [--margin 0.25] [--t-end 4e-3]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
from scipy.optimize import curve_fit  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes, stepping  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.numerics import regularization  # noqa: E402

R = 0.2
STRETCH = 1.06


def quadrupole(phi, grid, params):
    inside = 1.0 - regularization.heaviside(phi, grid, params.eps_cells * grid.dx, params.delta_form)
    x, y, z = grid.mesh()
    w = inside / inside.sum()
    xc, yc, zc = (float(np.sum(w * c)) for c in (x, y, z))
    dx, dy, dz = x - xc, y - yc, z - zc
    return float(np.sum(w * (3 * dz * dz - (dx * dx + dy * dy + dz * dz))))


def relax(grid, params, t_end, threads=None, radius=R):
    """Run the near-sphere of ``radius`` to ``t_end``; returns the time and Q samples, the dts,
    the wall time."""
    phi0 = shapes.ellipsoid(grid, radius / math.sqrt(STRETCH), radius / math.sqrt(STRETCH), STRETCH * radius)
    st = stepping.Stepper(grid, params, threads=threads)
    state = st.initial_state(phi0)
    ts, qs, dts = [0.0], [quadrupole(state.phi, grid, params)], []
    t0 = time.perf_counter()
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        while state.t < t_end * (1 - 1e-12):
            dt = min(st.stable_dt(state), t_end - state.t)
            new = st.step(state, dt)
            dts.append(new.t - state.t)
            state = new
            ts.append(state.t)
            qs.append(quadrupole(state.phi, grid, params))
    return np.array(ts), np.array(qs), np.array(dts), time.perf_counter() - t0


def fit_rate(t, q, t_skip, t_fit_end, r_guess):
    m = (t >= t_skip) & (t <= t_fit_end * (1 + 1e-9))
    t, q = t[m], q[m]
    if t.size < 4:
        return math.nan, math.nan

    def model(tt, a, r, c):
        return a * np.exp(-r * (tt - t[0])) + c

    p0 = (q[0] - q[-1], r_guess, q[-1])
    (a, r, c), _ = curve_fit(model, t, q, p0=p0, maxfev=20000)
    resid = float(np.sqrt(np.mean((model(t, a, r, c) - q) ** 2)) / abs(a))
    return float(r), resid


def crossing_time(t, q, level):
    """First time at which Q falls to ``level`` (linear interpolation between samples)."""
    i = int(np.argmax(q <= level))
    if q[i] > level:
        return math.nan
    return float(t[i - 1] + (t[i] - t[i - 1]) * (q[i - 1] - level) / (q[i - 1] - q[i]))


def curve_error(t, q, te, qe):
    """max over the run's samples of |Q − Q_explicit(t)| / Q_explicit(0)."""
    return float(np.max(np.abs(q - np.interp(t, te, qe))) / abs(qe[0]))


def shape_slowdown(params, dt, radius=R):
    """``1 + dt (s5 k (k³ − k_b³)₊ + s3 k (k − k_s)₊) / k`` … the symbol's factor on the viscous
    resistance k² at k = 1/R: ``1 + dt s5 (k³ − k_b³)₊ + dt s3 (k − k_s)₊``."""
    s5, s3 = stepping.stabiliser_coefficients(params)
    cb, cs = stepping.stabiliser_cut(params)
    k = 1.0 / radius
    return 1.0 + dt * (s5 * max(k ** 3 - cb / dt, 0.0) + s3 * max(k - cs / dt, 0.0))


def variant(sym, a):
    """Params of a ``--symbols`` entry: ``isotropic`` / ``selective`` (the volume stabiliser);
    ``semi`` (the semi-implicit bending force, :mod:`vesiflow.numerics.semi_implicit`, no
    stretching term), ``semi+isotropic`` / ``semi+selective`` (with the volume stabiliser's
    stretching term s3 of that symbol)."""
    if not sym.startswith("semi"):
        return {"stabiliser_symbol": sym}
    stretch = sym.partition("+")[2]
    return {"semi_implicit": True, "semi_implicit_bending": a.si_bending,
            "semi_implicit_stretching": a.si_stretching,
            "stabiliser_symbol": stretch or "isotropic",
            "stabiliser_stretching": Params().stabiliser_stretching if stretch else 0.0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=32)
    ap.add_argument("--re", type=float, default=1e-3)
    ap.add_argument("--gains", default="20,100")
    ap.add_argument("--symbols", default="isotropic,selective")
    ap.add_argument("--accuracy", default="none")
    ap.add_argument("--margin", type=float, default=Params().stabiliser_margin)
    ap.add_argument("--radius", type=float, default=R,
                    help="R of the near-sphere (0.2, the issue's); the time defaults scale with (R/0.2)^3, as the rate")
    ap.add_argument("--t-end", type=float, default=None, help="default 4e-3 (R/0.2)^3")
    ap.add_argument("--t-skip", type=float, default=None, help="default 2e-4 (R/0.2)^3")
    ap.add_argument("--t-fit-end", type=float, default=None,
                    help="end of the fit window, default 1.2e-3 (R/0.2)^3 (the explicit Q of R = 0.2 overshoots "
                         "zero at t ~ 1.6e-3 and turns at 3e-3)")
    ap.add_argument("--si-bending", type=float, default=Params().semi_implicit_bending,
                    help="semi_implicit_bending of the semi* symbols (the filter's model-rate factor)")
    ap.add_argument("--si-stretching", type=float, default=Params().semi_implicit_stretching,
                    help="semi_implicit_stretching of the semi* symbols (0: the stretch is not predicted)")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--explicit-safety", type=float, default=0.5,
                    help="dt_safety of the explicit reference (0.5: the production step)")
    ap.add_argument("--reference", default="explicit",
                    help="explicit (the paper's scheme), lowpass:TAU (explicit with the order-16 grid-scale "
                         "filter of phi, filter_time TAU: the explicit run without its under-resolved content) or "
                         "redistance:K[:spread] (explicit, redistanced every K steps, at once or spread)")
    ap.add_argument("--redistance", type=int, default=0,
                    help="redistance_every of the stabilised runs (0: never)")
    ap.add_argument("--spread", action="store_true",
                    help="redistance_spread of the stabilised runs (with --redistance)")
    ap.add_argument("--transport", default=Params().transport_scheme,
                    help="transport_scheme of the stabilised runs (euler, ab2, ssp-rk3)")
    ap.add_argument("--cache", default=None, help="JSON file for the explicit reference (default: none)")
    ap.add_argument("--dump", default=None, help="npz file for every run's (t, Q) series")
    a = ap.parse_args(argv)
    scale = (a.radius / R) ** 3
    a.t_end = 4e-3 * scale if a.t_end is None else a.t_end
    a.t_skip = 2e-4 * scale if a.t_skip is None else a.t_skip
    a.t_fit_end = 1.2e-3 * scale if a.t_fit_end is None else a.t_fit_end
    grid = Grid(a.n)
    base = dict(Re=a.re, We=1e-4, Wc=0.3, area_constraint=0.0, checkpoint_every_seconds=None)
    key = (f"n{a.n}-re{a.re:g}-t{a.t_end:g}" + ("" if a.explicit_safety == 0.5 else f"-s{a.explicit_safety:g}")
           + ("" if a.radius == R else f"-R{a.radius:g}"))
    ref_params = dict(dt_safety=a.explicit_safety, **base)
    kind, _, value = a.reference.partition(":")
    if kind == "lowpass":
        tau_f = float(value)
        key += f"-lowpass{tau_f:g}"
        ref_params.update(filter_order=16, filter_time=tau_f)
    elif kind == "redistance":
        every, _, how = value.partition(":")
        if how not in ("", "spread"):
            raise SystemExit(f"--reference redistance:K takes :spread or nothing after K, got {a.reference!r}")
        key += f"-redistance{int(every)}" + ("-spread" if how else "")
        ref_params.update(redistance_every=int(every), redistance_spread=bool(how))
    elif kind != "explicit":
        raise SystemExit(f"--reference must be explicit, lowpass:TAU or redistance:K[:spread], got {a.reference!r}")
    cache = json.loads(Path(a.cache).read_text()) if a.cache and Path(a.cache).exists() else {}
    if key in cache:
        ref = cache[key]
        t, q = np.array(ref["t"]), np.array(ref["q"])
        dt_e, wall_e = ref["dt"], ref["wall"]
    else:
        t, q, dts, wall_e = relax(grid, Params(**ref_params), a.t_end, a.threads, a.radius)
        dt_e = float(np.median(dts))
        if a.cache:
            cache[key] = {"t": t.tolist(), "q": q.tolist(), "dt": dt_e, "wall": wall_e}
            Path(a.cache).write_text(json.dumps(cache))
    r_e, res_e = fit_rate(t, q, a.t_skip, a.t_fit_end, 1e3 / scale)
    level = q[0] / math.e
    tc_e = crossing_time(t, q, level)
    early = q[0] / math.sqrt(math.e)
    te_e = crossing_time(t, q, early)
    series = {"explicit_t": t, "explicit_q": q}
    print(f"N = {a.n}, R = {a.radius:g}, Re = {a.re:g}, t_end = {a.t_end:g}, fit on {a.t_skip:g} <= t <= {a.t_fit_end:g}, "
          f"margin {a.margin}, reference {a.reference}, stabilised redistance_every {a.redistance}{' spread' if a.spread else ''}, transport {a.transport}; t_1/e (t_.6): Q falls to Q(0)/e (Q(0)/sqrt(e)); "
          f"curve_err: max |Q - Q_reference| / Q_reference(0)")
    head = (f"{'scheme':<11}{'symbol':<11}{'accuracy':>9}{'gain':>7}{'dt':>10}{'dt/dt_expl':>11}{'steps':>7}"
            f"{'rate':>9}{'rate/expl':>10}{'fit_rms':>9}{'t1e/t1e':>9}{'t.6/t.6':>9}{'curve_err':>10}{'slowdown':>9}{'wall_s':>8}")
    print(head)
    print(f"{'explicit':<11}{'-':<11}{'-':>9}{'-':>7}{dt_e:>10.3e}{1.0:>11.1f}{len(t) - 1:>7d}"
          f"{r_e:>9.1f}{1.0:>10.4f}{res_e:>9.1e}{1.0:>9.4f}{1.0:>9.4f}{0.0:>10.4f}{1.0:>9.3f}{wall_e:>8.1f}", flush=True)
    for sym in a.symbols.split(","):
        for acc in a.accuracy.split(","):
            for g in (float(x) for x in a.gains.split(",")):
                p = Params(time_stepping="stabilised", dt_gain=g, time_accuracy=None if acc == "none" else float(acc),
                           stabiliser_margin=a.margin, redistance_every=a.redistance,
                           redistance_spread=a.spread, transport_scheme=a.transport, **variant(sym, a), **base)
                try:
                    ts, qs, dts, wall = relax(grid, p, a.t_end, a.threads, a.radius)
                except FloatingPointError as err:
                    print(f"{'stabilised':<11}{sym:<11}{acc:>9}{g:>7g}  blew up ({err})", flush=True)
                    continue
                dt = float(np.median(dts))
                series[f"{sym}_{acc}_{g:g}_t"], series[f"{sym}_{acc}_{g:g}_q"] = ts, qs
                if a.dump:
                    np.savez(a.dump, **series)
                r, res = fit_rate(ts, qs, a.t_skip, a.t_fit_end, r_e)
                tc = tc_e / crossing_time(ts, qs, level)
                t6 = te_e / crossing_time(ts, qs, early)
                err = curve_error(ts, qs, t, q)
                print(f"{'stabilised':<11}{sym:<11}{acc:>9}{g:>7g}{dt:>10.3e}{dt / dt_e:>11.1f}{len(ts) - 1:>7d}"
                      f"{r:>9.1f}{r / r_e:>10.4f}{res:>9.1e}{tc:>9.4f}{t6:>9.4f}{err:>10.4f}{shape_slowdown(p, dt, a.radius):>9.3f}"
                      f"{wall:>8.1f}", flush=True)


if __name__ == "__main__":
    main()
