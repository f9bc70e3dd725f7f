"""What the near-sphere of bench/relaxation_rate.py does besides relaxing (issue 18, the 64³ drift).

Runs the case of :mod:`relaxation_rate` (semi-axes R/√1.06, R/√1.06, 1.06 R, R = 0.2; We = 1e-4,
Wc = 0.3, ``--re`` 1e-3, no area constraint, walls) and every ``--every`` steps prints:
Q (the bench's quadrupole moment along z about the centroid), the second-moment tensor of the
inside about its centroid — its eigenvalue split ``Q_axes = 2 (λ_max − (λ_mid + λ_min)/2)``
(rotation-invariant; equals Q for an axisymmetric shape aligned with z) and the angle of the
major axis from z (deg) —, the centroid's offset from the box centre (cells), max|u|, the inside's
mean velocity and rigid rotation rate (ω = I⁻¹ L about the centroid), the resultant and the
torque about the centroid of the membrane force the step used (Σ F dV, Σ (x − x_c) × F dV; after
``net_force: removed``), and E (bending/Wc + elastic/We), area and volume relative to t = 0, the elastic energy (/We),
the l = 2 projections Σ F·e_r P2(cos θ) dV of the bending and the elastic force, and of the
stretch s = |∇φ|/r0 on the membrane (s_P2: its δ-weighted P2 coefficient; s_mean: its mean − 1).

Usage: ``python bench/relaxation_drift.py --n 64 --t-end 4e-4 [--safety 0.5] [--every 20]
[--symbol explicit|selective:GAIN] [--set redistance_every=50] [--force-check 8e-4] [--npz out.npz]``

``--force-check T``: at time T, the l = 2 projection of the bending force of φ and of the signed
distance of its zero set, for eq 27 (the run's), eq 2 and ε = 2.5 Δx, and the δ-weighted P2
projections of the parts of eq 27's Δ_Γ H = ΔH − H ∂_n H − nᵀ(∇²H)n.
"""

from __future__ import annotations

import argparse
import math
import os
import time

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402

from vesiflow.grid import Grid  # noqa: E402
from vesiflow.model import shapes, stepping  # noqa: E402
from vesiflow.model.params import Params  # noqa: E402
from vesiflow.numerics import _stencils, fluid, forces, integrals, redistance, regularization  # noqa: E402

R = 0.2
STRETCH = 1.06


def moments(phi, grid, params):
    """(volume weight w, centroid, second-moment tensor about it, Q)."""
    inside = 1.0 - regularization.heaviside(phi, grid, params.eps_cells * grid.dx, params.delta_form)
    x = grid.mesh()
    w = inside / inside.sum()
    c = np.array([float(np.sum(w * xi)) for xi in x])
    d = [xi - ci for xi, ci in zip(x, c)]
    m = np.array([[float(np.sum(w * d[i] * d[j])) for j in range(3)] for i in range(3)])
    q = 3 * m[2, 2] - np.trace(m)
    return inside, d, c, m, q


def diagnostics(state, st, grid, params, e0):
    inside, d, c, m, q = moments(state.phi, grid, params)
    lam, vec = np.linalg.eigh(m)
    q_axes = 2.0 * (lam[2] - 0.5 * (lam[0] + lam[1]))
    major = vec[:, 2]
    angle = math.degrees(math.acos(min(1.0, abs(major[2]))))
    v = fluid.faces_to_centers(state.u)
    umax = float(np.sqrt((v ** 2).sum(axis=0)).max())
    wsum = inside.sum()
    mean_u = np.array([float(np.sum(inside * vi)) / wsum for vi in v])
    # rigid rotation: L = Σ w d × v, I = Σ w (|d|² 1 − d dᵀ)
    L = np.array([float(np.sum(inside * (d[(i + 1) % 3] * v[(i + 2) % 3] - d[(i + 2) % 3] * v[(i + 1) % 3])))
                  for i in range(3)]) / wsum
    inertia = np.trace(m) * np.eye(3) - m
    omega = np.linalg.solve(inertia, L)
    dv = grid.cell_volume
    f = st.last_force
    if f is not None:
        net = f.reshape(3, -1).sum(axis=1) * dv
        tq = np.array([float(np.sum(d[(i + 1) % 3] * f[(i + 2) % 3] - d[(i + 2) % 3] * f[(i + 1) % 3]))
                       for i in range(3)]) * dv
    else:
        net = tq = np.zeros(3)
    geo = st.geometry(state)
    en = geo.energies()
    e = en["bending"] / params.Wc + en["elastic"] / params.We
    # the l = 2 projections: Σ F·e_r P2(cos θ) dV of each membrane force, and of the stretch
    # s = |∇φ|/r0 on the membrane (δ-weighted mean of (s − 1) P2 over the δ-weighted mean of P2²)
    r = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
    p2 = 1.5 * (d[2] / np.maximum(r, 1e-300)) ** 2 - 0.5
    bend, elast = geo.membrane_forces()
    proj = {}
    for name, fb in (("bend_p2", bend), ("elast_p2", elast)):
        full = geo.scatter(fb) if np.ndim(fb) else np.zeros((3,) + grid.shape)
        proj[name] = float(np.sum((full[0] * d[0] + full[1] * d[1] + full[2] * d[2]) / np.maximum(r, 1e-300) * p2)) * dv
    delta = geo.scatter(geo.geometry.delta_field[None])[0]
    if state.r0 is not None:
        s = geo.scatter((geo.geometry.norm / geo.r0)[None])[0]
        proj["stretch_p2"] = float(np.sum(delta * (s - 1) * p2) / np.sum(delta * p2 * p2))
        proj["stretch_mean"] = float(np.sum(delta * (s - 1)) / np.sum(delta))
    else:
        proj["stretch_p2"] = proj["stretch_mean"] = 0.0
    area, vol = integrals.area_and_volume(state.phi, grid)
    centre = np.array([(lo + hi) / 2 for lo, hi in zip(grid.lower, grid.upper)])
    return {"t": state.t, "step": state.step, "Q": q, "Q_axes": q_axes, "angle": angle,
            "offset": (c - centre) / grid.dx, "umax": umax, "mean_u": mean_u, "omega": omega,
            "net": net, "torque": tq, "E": e, "area": area, "volume": vol, "bending": en["bending"],
            "elastic": en["elastic"] / params.We, **proj}


def bending_p2(phi, grid, params, **over):
    """Σ F_c·e_r P2(cos θ) dV (about the box centre) of the bending force of ``phi`` under
    ``params`` with ``over`` replaced."""
    p = Params(**{**params.__dict__, **over})
    bg = stepping.BandGeometry(phi, grid, p, None)
    f = bg.scatter(bg.membrane_forces()[0])
    x = [xi - 0.5 * (lo + hi) for xi, lo, hi in zip(grid.mesh(), grid.lower, grid.upper)]
    r = np.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2)
    p2 = 1.5 * (x[2] / r) ** 2 - 0.5
    return float(np.sum((f[0] * x[0] + f[1] * x[1] + f[2] * x[2]) / r * p2)) * grid.cell_volume


def laplace_beltrami_terms(phi, grid, params):
    """δ_ε-weighted P2 projections ``Σ δ_ε X P2(cos θ) dV`` of the parts of eq 27's Δ_Γ H in the
    compact form (:meth:`vesiflow.numerics.forces.MembraneGeometry.laplace_beltrami`): X = ΔH,
    H ∂_n H, nᵀ(∇²H)n and their combination Δ_Γ H (eq 27's bending density is 2α Δ_Γ H + …)."""
    geo = forces.MembraneGeometry(phi, grid, eps=params.eps_cells * grid.dx, delta=params.delta_form)
    H, n, d = geo.H, geo.n, geo.delta_field
    hess = _stencils.hessian(H, grid.spacing)
    g = _stencils.gradient(H, grid.spacing)
    lap = np.einsum("ii...->...", hess)
    h_dn = H * (g * n).sum(axis=0)
    nhn = np.einsum("i...,ij...,j...->...", n, hess, n)
    x = [xi - 0.5 * (lo + hi) for xi, lo, hi in zip(grid.mesh(), grid.lower, grid.upper)]
    p2 = 1.5 * x[2] ** 2 / (x[0] ** 2 + x[1] ** 2 + x[2] ** 2) - 0.5
    return {k: float(np.sum(d * v * p2)) * grid.cell_volume
            for k, v in (("lapH", lap), ("H dnH", h_dn), ("nT hess(H) n", nhn), ("LB H", lap - h_dn - nhn))}


def force_check(state, grid, params, out):
    """The l = 2 bending force of the state's φ against that of its zero set's signed distance
    (:func:`vesiflow.numerics.redistance.redistance`), for eq 27 (the run's), eq 2 and ε = 2.5 Δx:
    how much of the force comes from what φ carries besides its zero set."""
    rd = redistance.redistance(state.phi, grid, None)
    cells = []
    for label, over in (("eq27 (run)", {}), ("eq2", {"bending_form": "eq2"}), ("eq27, eps 2.5 cells", {"eps_cells": 2.5})):
        cells.append(f"{label}: {bending_p2(state.phi, grid, params, **over):.2f} / {bending_p2(rd.phi, grid, params, **over):.2f}")
    out(f"  t = {state.t:.3e}: bending Fb_P2 of phi / of its signed distance (zero set moved "
        f"{rd.shift_max:.2e} cells): " + "; ".join(cells), flush=True)
    a, b = laplace_beltrami_terms(state.phi, grid, params), laplace_beltrami_terms(rd.phi, grid, params)
    out("    eq 27's Laplace-Beltrami of H, delta-weighted P2 projections, phi / signed distance: "
        + "; ".join(f"{k}: {a[k]:.3f} / {b[k]:.3f}" for k in a), flush=True)


def params_of(symbol, re, safety, **over):
    base = dict(Re=re, We=1e-4, Wc=0.3, area_constraint=0.0, checkpoint_every_seconds=None, dt_safety=safety)
    base.update(over)
    if symbol == "explicit":
        return Params(**base)
    sym, _, gain = symbol.partition(":")
    return Params(time_stepping="stabilised", stabiliser_symbol=sym, dt_gain=float(gain), **base)


def run(n, symbol, re, safety, t_end, every, over=None, out=print, snapshots=(), snap_file=None, checks=()):
    grid = Grid(n)
    params = params_of(symbol, re, safety, **(over or {}))
    phi0 = shapes.ellipsoid(grid, R / math.sqrt(STRETCH), R / math.sqrt(STRETCH), STRETCH * R)
    st = stepping.Stepper(grid, params)
    state = st.initial_state(phi0)
    rows = [diagnostics(state, st, grid, params, None)]
    e0, a0, v0 = rows[0]["E"], rows[0]["area"], rows[0]["volume"]
    out(f"N = {n}, {symbol}, dt_safety {safety}, Re = {re:g}, {over or ''}")
    out(f"{'step':>6}{'t':>10}{'Q':>10}{'Q_axes':>10}{'angle':>7}{'off_x':>7}{'off_y':>7}{'off_z':>7}"
        f"{'max|u|':>9}{'|mean u|':>9}{'|omega|':>9}{'|net F|':>10}{'|torque|':>10}{'E/E0-1':>10}"
        f"{'A/A0-1':>10}{'V/V0-1':>10}{'E_el':>10}{'Fb_P2':>10}{'Fe_P2':>10}{'s_P2':>10}{'s_mean':>10}")

    def show(r):
        out(f"{r['step']:>6d}{r['t']:>10.3e}{r['Q']:>10.3e}{r['Q_axes']:>10.3e}{r['angle']:>7.2f}"
            + "".join(f"{o:>7.3f}" for o in r["offset"])
            + f"{r['umax']:>9.3e}{np.linalg.norm(r['mean_u']):>9.2e}{np.linalg.norm(r['omega']):>9.2e}"
            f"{np.linalg.norm(r['net']):>10.2e}{np.linalg.norm(r['torque']):>10.2e}{r['E'] / e0 - 1:>10.2e}"
            f"{r['area'] / a0 - 1:>10.2e}{r['volume'] / v0 - 1:>10.2e}{r['elastic']:>10.2e}{r['bend_p2']:>10.2e}"
            f"{r['elast_p2']:>10.2e}{r['stretch_p2']:>10.2e}{r['stretch_mean']:>10.2e}", flush=True)

    show(rows[0])
    snaps, pending, checks = {}, sorted(snapshots), sorted(checks)
    t0 = time.process_time()
    with np.errstate(over="raise", invalid="raise", divide="raise"):
        while state.t < t_end * (1 - 1e-12):
            dt = min(st.stable_dt(state), t_end - state.t)
            state = st.step(state, dt)
            while checks and state.t >= checks[0] * (1 - 1e-9):
                checks.pop(0)
                force_check(state, grid, params, out)
            while pending and state.t >= pending[0] * (1 - 1e-9):
                ts = pending.pop(0)
                snaps[f"phi_{ts:g}"] = state.phi.astype(np.float32)
                snaps[f"u_{ts:g}"] = fluid.faces_to_centers(state.u).astype(np.float32)
                if state.r0 is not None:
                    snaps[f"r0_{ts:g}"] = state.r0.astype(np.float32)
                if snap_file:
                    np.savez(snap_file, **snaps)
            if state.step % every == 0 or state.t >= t_end * (1 - 1e-12):
                rows.append(diagnostics(state, st, grid, params, e0))
                show(rows[-1])
    out(f"cpu {time.process_time() - t0:.1f} s, {state.step} steps")
    return rows, state, st


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--symbol", default="explicit")
    ap.add_argument("--re", type=float, default=1e-3)
    ap.add_argument("--safety", type=float, default=0.5)
    ap.add_argument("--t-end", type=float, default=4e-4)
    ap.add_argument("--every", type=int, default=20)
    ap.add_argument("--set", action="append", default=[], help="Params override KEY=VALUE (float or str)")
    ap.add_argument("--npz", default=None)
    ap.add_argument("--snapshots", default="", help="times at which phi, u (cell centres), r0 go to --snap-file")
    ap.add_argument("--snap-file", default=None)
    ap.add_argument("--force-check", default="", help="times at which to print the l = 2 bending force of phi "
                    "against that of its signed distance (eq 27, eq 2, eps 2.5 cells)")
    a = ap.parse_args(argv)
    over = {}
    for kv in a.set:
        k, _, v = kv.partition("=")
        try:
            over[k] = float(v) if "." in v or "e" in v else int(v)
        except ValueError:
            over[k] = v
    snaps = [float(x) for x in a.snapshots.split(",") if x]
    rows, _, _ = run(a.n, a.symbol, a.re, a.safety, a.t_end, a.every, over, snapshots=snaps, snap_file=a.snap_file,
                     checks=[float(x) for x in a.force_check.split(",") if x])
    if a.npz:
        np.savez(a.npz, **{k: np.array([r[k] for r in rows]) for k in rows[0]})


if __name__ == "__main__":
    main()
