"""Time accuracy of the stabilised scheme (issue 18): the scale-selective stabiliser symbol,
the accuracy-driven step and the run attributes that say what the stepping does to time."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vesiflow.grid import Grid
from vesiflow.model import stepping
from vesiflow.model.params import Params

np.seterr(all="raise")

GAINS = (1.0, 2.0, 10.0, 100.0, 1000.0, 1e4)


def _params(**kw):
    return Params(time_stepping="stabilised", stabiliser_symbol="selective", **kw)


@pytest.mark.parametrize("gain", GAINS)
def test_selective_symbol_is_zero_below_the_cuts_and_isotropic_minus_a_constant_above(gain):
    p = _params()
    iso = Params(time_stepping="stabilised")
    grid = Grid(32)
    dt = gain * stepping.C_BENDING * grid.dx ** 3 * p.Wc / p.alpha
    cb, cs = stepping.stabiliser_cut(p)
    kb, ks = (cb / dt) ** (1 / 3), cs / dt
    below = np.linspace(0.0, min(kb, ks), 50)[:-1]
    assert np.all(stepping.stabiliser_slowdown(p, dt, below) == 1.0)
    above = np.geomspace(max(kb, ks), 1e4 * max(kb, ks), 50)[1:]
    s5, s3 = stepping.stabiliser_coefficients(p)
    # above both cuts: the isotropic symbol less the constant dt (s5 k_b³ + s3 k_s)
    np.testing.assert_allclose(stepping.stabiliser_slowdown(p, dt, above),
                               stepping.stabiliser_slowdown(iso, dt, above) - dt * (s5 * kb ** 3 + s3 * ks),
                               rtol=1e-12)


def test_selective_cut_does_not_depend_on_the_grid_and_scales_with_the_margin():
    a, b = stepping.stabiliser_cut(_params()), stepping.stabiliser_cut(_params(stabiliser_margin=0.25))
    p = _params()
    assert a == pytest.approx((8 * 0.25 * stepping.C_BENDING * p.Wc / p.alpha,
                               2 * 0.25 * stepping.C_STRETCHING * p.We / p.lam))
    assert b == pytest.approx(a)
    c = stepping.stabiliser_cut(_params(stabiliser_margin=0.5))
    assert c == pytest.approx((2 * a[0], 2 * a[1]))
    assert stepping.stabiliser_cut(Params(time_stepping="stabilised")) == (0.0, 0.0)
    assert stepping.stabiliser_cut(Params(stabiliser_symbol="selective")) == (0.0, 0.0)   # explicit


@pytest.mark.parametrize("n", [16, 32, 64, 128])
@pytest.mark.parametrize("gain", GAINS)
def test_selective_symbol_keeps_the_linearised_modes_stable(n, gain):
    """Linearised model of the derivation (stepping.stabiliser_cut): explicit rates
    r_b(k) = (2/dt_bending) (k/q_h)³ and r_s(k) = (2/dt_stretching) (k/q_h) with q_h = 2/Δx (the
    measured limits bind at the grid's largest 1-D wavenumber). Explicit Euler is stable while
    dt r/slowdown < 2; with the margin θ each family stays ≤ 2θ up to the cut and below 2θ/σ'
    above it (σ'_b = s5 Cb = 1.2 θ, σ'_s = s3 Cs = 6 θ: 2θ/σ'_b = 1.67), for every k of the grid."""
    p = _params()
    grid = Grid(n)
    h = grid.dx
    lim = stepping.time_step_limits(grid, Params())
    dt = p.dt_safety * gain * lim["bending"]
    k = np.linspace(1e-3, math.sqrt(12.0) / h, 4000)
    slow = stepping.stabiliser_slowdown(p, dt, k)
    qh = 2.0 / h
    for limit, power in ((lim["bending"], 3), (lim["stretching"], 1)):
        amp = dt * (2.0 / limit) * (k / qh) ** power / slow
        assert amp.max() < 2.0 / 1.2 + 1e-12
        assert amp.max() < 2.0
    if dt <= p.stabiliser_margin * min(lim["bending"], lim["stretching"]) * (1 + 1e-12):
        assert np.all(slow[k <= qh] == 1.0)     # where the explicit step is stable with the margin: untouched
    else:
        assert slow[-1] > 1.0


def test_isotropic_symbol_slows_the_shape_scale_as_the_issue_says():
    """The default sweep at 32³ (dt = 2.29e-4): 1 + dt (s5 k³ + s3 k) at k = 1/R = 5 is 2.17
    (the stretching term 1.14 of it); the selective symbol leaves k = 5 alone (cuts k_b = 10.9,
    k_s = 6.55 at the default margin 0.25)."""
    grid = Grid(32)
    iso = Params(time_stepping="stabilised")
    dt = iso.dt_safety * stepping.time_step_limits(grid, iso)["stabilised"]
    assert dt == pytest.approx(2.289e-4, rel=1e-3)
    assert stepping.stabiliser_slowdown(iso, dt, 5.0) == pytest.approx(1 + dt * (125 + 5000), rel=1e-12)
    assert stepping.stabiliser_slowdown(_params(), dt, 5.0) == 1.0
    cb, cs = stepping.stabiliser_cut(_params())
    assert ((cb / dt) ** (1 / 3), cs / dt) == pytest.approx((10.94, 6.554), rel=1e-3)
    assert stepping.stabiliser_slowdown(Params(), dt, 5.0) == 1.0


def test_shape_rate_and_the_accuracy_limit():
    p = _params(time_accuracy=0.05)
    area = 4 * math.pi * 0.2 ** 2
    rate = stepping.shape_rate(p, area)
    assert rate == pytest.approx(24 / (55 / 6) * (1 / 0.3) / 0.2 ** 3)
    lim = stepping.time_step_limits(Grid(32), p, area=area)
    assert p.dt_safety * lim["accuracy"] * rate == pytest.approx(0.05)
    assert "accuracy" not in stepping.time_step_limits(Grid(32), p)          # no area: no limit
    assert "accuracy" not in stepping.time_step_limits(Grid(32), _params(), area=area)


@pytest.mark.parametrize("field, value", [("stabiliser_symbol", "sharp"), ("stabiliser_margin", 0.0),
                                          ("stabiliser_margin", 1.5), ("time_accuracy", -0.1),
                                          ("time_accuracy", 0.0)])
def test_bad_time_accuracy_params_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        Params(**{field: value})


# ----------------------------------------------------------------------------- transients
def _quadrupole(phi, grid, params):
    """Q = ⟨3 (z − z_c)² − |x − x_c|²⟩ over the inside (weight 1 − H_ε), as bench/relaxation_rate.py."""
    from vesiflow.numerics import regularization

    inside = 1.0 - regularization.heaviside(phi, grid, params.eps_cells * grid.dx, params.delta_form)
    x, y, z = grid.mesh()
    w = inside / inside.sum()
    xc, yc, zc = (float(np.sum(w * c)) for c in (x, y, z))
    return float(np.sum(w * (3 * (z - zc) ** 2 - ((x - xc) ** 2 + (y - yc) ** 2 + (z - zc) ** 2))))


def _relax(n, params, t_end):
    """Q(t) of the issue's near-sphere (semi-axes R/√1.06, R/√1.06, 1.06 R, R = 0.2)."""
    from vesiflow.model import shapes

    grid = Grid(n)
    r, s = 0.2, 1.06
    st = stepping.Stepper(grid, params, threads=1)
    state = st.initial_state(shapes.ellipsoid(grid, r / math.sqrt(s), r / math.sqrt(s), s * r))
    ts, qs = [0.0], [_quadrupole(state.phi, grid, params)]
    while state.t < t_end * (1 - 1e-12):
        state = st.step(state, min(st.stable_dt(state), t_end - state.t))
        ts.append(state.t)
        qs.append(_quadrupole(state.phi, grid, params))
    return np.array(ts), np.array(qs)


def _t_over_e(t, q):
    """The time at which Q falls to Q(0)/e (nan if it never does)."""
    i = int(np.argmax(q <= q[0] / math.e))
    if q[i] > q[0] / math.e:
        return math.nan
    return t[i - 1] + (t[i] - t[i - 1]) * (q[i - 1] - q[0] / math.e) / (q[i - 1] - q[i])


def _compare(n, t_end, gains):
    model = dict(Re=1e-3, We=1e-4, Wc=0.3, area_constraint=0.0)
    te, qe = _relax(n, Params(**model), t_end)
    out = {}
    for sym in ("isotropic", "selective"):
        for g in gains:
            t, q = _relax(n, Params(time_stepping="stabilised", stabiliser_symbol=sym, dt_gain=g, **model), t_end)
            err = float(np.max(np.abs(q - np.interp(t, te, qe))) / qe[0])
            out[sym, g] = (_t_over_e(te, qe) / _t_over_e(t, q), err)
    return out


def test_selective_transient_follows_the_explicit_one_n24():
    """The issue's near-sphere at 24³, Re = 1e-3, to t = 1.5e-3 (Q falls to Q(0)/e at t ≈ 6e-4),
    dt 20× the explicit step (14 steps against 277). Measured (bench/relaxation_rate.py --n 24
    --t-end 1.5e-3): max |Q − Q_explicit| / Q(0) 0.068 selective against 0.31 isotropic; the
    selective rate (1/t_1/e) 0.967 of the explicit one."""
    (rate_s, err_s), (_, err_i) = (_compare(24, 1.5e-3, (20.0,))[k] for k in (("selective", 20.0),
                                                                              ("isotropic", 20.0)))
    assert err_s < 0.08
    assert err_i > 3 * err_s
    assert abs(rate_s - 1.0) < 0.05


@pytest.mark.slow
def test_selective_transient_follows_the_explicit_one_n32():
    """32³ to t = 4e-3 (1748 explicit steps): measured 1/t_1/e ratios 0.929 (gain 5) and 0.918
    (gain 20) selective against 0.784 and 0.542 isotropic (bench/relaxation_rate.py --margin
    0.25); curve errors 0.124, 0.189 against 0.172, 0.303."""
    res = _compare(32, 4e-3, (5.0, 20.0))
    for g in (5.0, 20.0):
        rate_s, err_s = res["selective", g]
        rate_i, err_i = res["isotropic", g]
        assert 0.9 < rate_s < 1.0
        assert abs(1 - rate_i) > 2.5 * abs(1 - rate_s)
        assert err_s < err_i


def test_run_attributes_say_what_the_stepping_does_to_time(tmp_path):
    from vesiflow.model import shapes
    from vesiflow.runs.simulate import simulate

    grid = Grid(16)
    with pytest.warns(UserWarning, match="thinnest part"):      # 5.4 cells across at 16³
        phi = shapes.family("prolate", grid, 0.95, R0=0.2)
    base = dict(max_steps=3, checkpoint_every_seconds=None, diagnostics_every=1)
    iso = simulate(phi, grid, Params(time_stepping="stabilised", **base), threads=1)
    sel = simulate(phi, grid, Params(time_stepping="stabilised", stabiliser_symbol="selective",
                                     time_accuracy=0.05, **base), threads=1)
    exp = simulate(phi, grid, Params(**base), threads=1)
    r = iso.attrs["time_shape_radius"]
    assert r == pytest.approx(0.2, rel=0.05)
    dt = iso.attrs["time_dt_median"]
    assert iso.attrs["time_shape_slowdown"] == pytest.approx(
        stepping.stabiliser_slowdown(Params(time_stepping="stabilised"), dt, 1 / r))
    assert iso.attrs["time_shape_slowdown"] > 1.05 and iso.attrs["time_axis"].startswith("not physical")
    assert sel.attrs["time_dt_shape_rate"] == pytest.approx(0.05, rel=1e-6)      # the accuracy limit chose dt
    assert sel.attrs["time_accuracy"] == 0.05 and sel.attrs["time_axis"] == "physical"
    assert exp.attrs["time_shape_slowdown"] == 1.0 and exp.attrs["time_axis"] == "physical"
    assert exp.attrs["time_shape_mobility"] == 1.0
    assert iso.attrs["time_shape_mobility"] < sel.attrs["time_shape_mobility"] < 1.0


def test_shape_mobility_model():
    """The sheet model of stepping.shape_mobility: 1 for the explicit scheme and at dt → 0,
    decreasing with dt, the selective symbol's above the isotropic one's, and both closer to 1
    on a finer grid at the same gain (the cuts move out with q_h = 2/Δx)."""
    iso, sel = Params(time_stepping="stabilised"), _params()
    prev = {}
    for n in (32, 64):
        g = Grid(n)
        dt_e = 0.5 * stepping.time_step_limits(g, Params())["bending"]
        assert stepping.shape_mobility(Params(), g, 100 * dt_e, 0.2) == 1.0
        assert stepping.shape_mobility(iso, g, 1e-12, 0.2) == pytest.approx(1.0, abs=1e-6)
        m_i = [stepping.shape_mobility(iso, g, gain * dt_e, 0.2) for gain in (1, 5, 20, 100)]
        m_s = [stepping.shape_mobility(sel, g, gain * dt_e, 0.2) for gain in (1, 5, 20, 100)]
        assert np.all(np.diff(m_i) < 0) and np.all(np.diff(m_s) < 0)
        assert np.all(np.array(m_s) > np.array(m_i))
        if prev:
            assert np.all(np.array(m_i) > prev["iso"]) and np.all(np.array(m_s) > prev["sel"])
        prev = {"iso": np.array(m_i), "sel": np.array(m_s)}


def test_time_axis_of_the_selective_symbol_follows_the_measured_slowdown():
    """The selective symbol's slowdown of the near-sphere, measured at 64³ against the
    redistanced explicit scheme (docs/validation.md, "Time accuracy", sessions 9 and 14), and
    what the runs' time_axis makes of it:

    - the model 1 + SELECTIVE_SLOWDOWN dt² R³ reproduces the measured rates from 0.63 to 0.97
      within 0.04 (R = 0.2 at 161× and 500× the explicit step; R = 0.35 at 160×, 200×, 300×);
    - at the step of time_accuracy 0.05, R = 0.2 (161×, measured 0.970) is physical and R = 0.35
      (860×, measured 0.286) is not, though the cut k_b·R is 3.74 at both (session 13's
      criterion, which called both physical);
    - R = 0.35 at 84× (the model's 5 %) would be physical; R = 0.2 at 500× is not;
    - the isotropic symbol at the same step is not physical (sheet model; measured 0.565)."""
    import math

    g = Grid(64)
    sel = Params(time_stepping="stabilised", stabiliser_symbol="selective", time_accuracy=0.05, dt_gain=1000)
    iso = Params(time_stepping="stabilised", time_accuracy=0.05, dt_gain=1000)
    dt_e = stepping.Stepper(g, Params()).dt_bound()
    for radius, gain, measured in ((0.2, 161, 0.970), (0.2, 500, 0.750), (0.35, 160, 0.832),
                                   (0.35, 200, 0.771), (0.35, 300, 0.629)):
        assert 1 / stepping.selective_slowdown(sel, gain * dt_e, radius) == pytest.approx(measured, abs=0.04)
    axes = {}
    for radius in (0.2, 0.35):
        area = 4 * math.pi * radius ** 2
        lim = stepping.time_step_limits(g, sel, area=area)
        dt = sel.dt_safety * min(lim["accuracy"], lim["stabilised"])    # dt * rate = 0.05 alone
        assert dt * stepping.shape_rate(sel, area) == pytest.approx(0.05)
        assert stepping.shape_cut(sel, dt, radius) == pytest.approx(3.74, abs=0.01)
        a = stepping.time_scale_attrs(sel, g, area, dt)
        axes[radius] = (dt / dt_e, a["time_axis"], a["time_selective_slowdown"])
        assert stepping.time_scale_attrs(iso, g, area, dt)["time_axis"].startswith("not physical")
    assert axes[0.2][0] == pytest.approx(161, abs=1) and axes[0.2][1] == "physical" and axes[0.2][2] < 1.05
    assert axes[0.35][0] == pytest.approx(860, abs=2) and axes[0.35][1].startswith("not physical")
    assert axes[0.35][2] > 3 and "fitted model" in axes[0.35][1]
    area35 = 4 * math.pi * 0.35 ** 2
    assert stepping.time_scale_attrs(sel, g, area35, 84 * dt_e)["time_axis"] == "physical"
    assert stepping.time_scale_attrs(sel, g, 4 * math.pi * 0.04, 500 * dt_e)["time_axis"].startswith("not physical")
    assert stepping.selective_slowdown(Params(), 1e-5, 0.2) == 1.0
    assert math.isnan(stepping.selective_slowdown(iso, 1e-5, 0.2))
    assert stepping.shape_cut(Params(), 1e-6, 0.2) == math.inf
    assert stepping.shape_cut(iso, 1e-5, 0.2) == 0.0


def test_the_slowdown_limit_keeps_resolved_large_shapes_in_physical_time():
    """With the selective symbol, ``time_accuracy`` also bounds the fitted slowdown of the shape
    (:func:`selective_step`): at 64³ the step of R = 0.35 (the discocytes) falls from 860× to
    84× the explicit one and that of R = 0.48 (the stomatocytes) to 53×, both then physical; R =
    0.2 keeps its accuracy step (161×). A shape thinner than 4 ε (the 64³ discocyte τ = 0.58, 4.4
    cells) keeps the accuracy step, and its time_axis says why; one of 6.8 cells (τ = 0.62) gets
    the limit. The isotropic symbol and runs without ``time_accuracy`` are not limited."""
    import math

    g = Grid(64)
    sel = Params(time_stepping="stabilised", stabiliser_symbol="selective", time_accuracy=0.05, dt_gain=1000)
    dt_e = stepping.Stepper(g, Params()).dt_bound()
    gains = {}
    for radius in (0.2, 0.35, 0.48):
        area = 4 * math.pi * radius ** 2
        lim = stepping.time_step_limits(g, sel, area=area)
        dt = sel.dt_safety * min(lim.values())
        gains[radius] = dt / dt_e
        slowdown = stepping.selective_slowdown(sel, dt, radius)
        assert slowdown <= 1.05 * (1 + 1e-12)
        assert stepping.time_scale_attrs(sel, g, area, dt)["time_axis"] == "physical"
        if radius > 0.3:
            assert slowdown == pytest.approx(1.05) and min(lim, key=lim.get) == "slowdown"
    assert gains[0.2] == pytest.approx(161, abs=1)
    assert gains[0.35] == pytest.approx(84, abs=1) and gains[0.48] == pytest.approx(53, abs=1)
    area = 4 * math.pi * 0.35 ** 2
    assert "slowdown" in stepping.time_step_limits(g, sel, area=area, thin_cells=6.78)
    thin = stepping.time_step_limits(g, sel, area=area, thin_cells=4.44)
    assert "slowdown" not in thin
    dt = sel.dt_safety * min(thin.values())
    assert dt / dt_e == pytest.approx(860, abs=2)
    axis = stepping.time_scale_attrs(sel, g, area, dt, thin_cells=4.44)["time_axis"]
    assert axis.startswith("not physical") and "thinnest part, 4.44 cells" in axis
    assert "thinnest" not in stepping.time_scale_attrs(sel, g, area, dt, thin_cells=6.78)["time_axis"]
    iso = Params(time_stepping="stabilised", time_accuracy=0.05, dt_gain=1000)
    assert "slowdown" not in stepping.time_step_limits(g, iso, area=area)
    assert "slowdown" not in stepping.time_step_limits(g, Params(time_stepping="stabilised",
                                                                  stabiliser_symbol="selective"), area=area)
    assert stepping.resolved_for_time(sel, None) and stepping.resolved_for_time(sel, math.nan)
    assert stepping.resolved_for_time(sel, 6.0) and not stepping.resolved_for_time(sel, 5.99)


def test_the_fitted_slowdown_grows_on_grids_finer_than_64():
    """stepping.SELECTIVE_SLOWDOWN_EPS: the 64³ fit scaled by ε_fit/ε on finer grids, kept on
    coarser ones (where the measured slowdowns fall below it). Measured (bench/relaxation_rate.py,
    docs/validation.md session 17) for the near-sphere R = 0.2 at the default's step
    dt = 4.594e-5: 1/t_1/e ratios 0.993 (48³), 0.970 (64³), 0.949 (96³); the model gives
    0.967, 0.967, 0.952 (bound 0.01 at 64³ and 96³; at 48³ it must not promise more than was
    measured)."""
    p = _params(time_accuracy=0.05)
    dt, radius = 4.594e-5, 0.2
    model = {n: 1.0 / stepping.selective_slowdown(p, dt, radius, Grid(n).dx) for n in (32, 48, 64, 96, 128)}
    assert model[32] == model[48] == model[64] == 1.0 / stepping.selective_slowdown(p, dt, radius)
    assert model[64] == pytest.approx(0.970, abs=0.01)
    assert model[96] == pytest.approx(0.949, abs=0.01)
    assert model[48] <= 0.993
    s64 = stepping.selective_slowdown(p, dt, radius, Grid(64).dx) - 1.0
    assert stepping.selective_slowdown(p, dt, radius, Grid(128).dx) - 1.0 == pytest.approx(2.0 * s64, rel=1e-12)
    # the step bound keeps the fitted slowdown at 1 + time_accuracy on every grid
    area = 4.0 * math.pi * radius ** 2
    for n in (64, 96, 128):
        step = stepping.selective_step(p, area, Grid(n).dx)
        assert stepping.selective_slowdown(p, step, radius, Grid(n).dx) == pytest.approx(1.05, rel=1e-12)
    assert stepping.selective_step(p, area, Grid(96).dx) < stepping.selective_step(p, area, Grid(64).dx)
    assert stepping.selective_step(p, area, Grid(48).dx) == stepping.selective_step(p, area, Grid(64).dx)


def test_ab2_follows_the_explicit_transient_where_euler_runs_fast_n24():
    """The issue's near-sphere at 24³ to t = 1.5e-3, both schemes redistanced (the explicit
    reference every 10 steps, 277 steps; the stabilised runs every 25, spread, 14 steps at 20×
    the explicit step). Measured 1/t_1/e ratios: Euler 1.079 (its +dt·r/2), ab2 0.987; curve
    errors max |Q − Q_explicit| / Q(0) 0.025 and 0.0065 (docs/validation.md, session 17; at 32³
    bench/relaxation_rate.py gives 1.046 and 1.014)."""
    model = dict(Re=1e-3, We=1e-4, Wc=0.3, area_constraint=0.0)
    te, qe = _relax(24, Params(redistance_every=10, **model), 1.5e-3)
    out = {}
    for scheme in ("euler", "ab2"):
        t, q = _relax(24, _params(dt_gain=20.0, transport_scheme=scheme, redistance_every=25,
                                  redistance_spread=True, **model), 1.5e-3)
        out[scheme] = (_t_over_e(te, qe) / _t_over_e(t, q), float(np.max(np.abs(q - np.interp(t, te, qe))) / qe[0]))
    assert abs(out["ab2"][0] - 1.0) < 0.03 and out["ab2"][1] < 0.012, out
    assert out["euler"][0] > 1.05, out                      # forward Euler: the decay runs fast
    assert out["ab2"][1] < 0.5 * out["euler"][1], out
