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
    assert a == pytest.approx((8 * 0.5 * stepping.C_BENDING * p.Wc / p.alpha,
                               2 * 0.5 * stepping.C_STRETCHING * p.We / p.lam))
    assert b == pytest.approx((a[0] / 2, a[1] / 2))
    assert stepping.stabiliser_cut(Params(time_stepping="stabilised")) == (0.0, 0.0)
    assert stepping.stabiliser_cut(Params(stabiliser_symbol="selective")) == (0.0, 0.0)   # explicit


@pytest.mark.parametrize("n", [16, 32, 64, 128])
@pytest.mark.parametrize("gain", GAINS)
def test_selective_symbol_keeps_the_linearised_modes_stable(n, gain):
    """Linearised model of the derivation (stepping.stabiliser_cut): explicit rates
    r_b(k) = (2/dt_bending) (k/q_h)³ and r_s(k) = (2/dt_stretching) (k/q_h) with q_h = 2/Δx (the
    measured limits bind at the grid's largest 1-D wavenumber). Explicit Euler is stable while
    dt r/slowdown < 2; with the margin θ = 0.5 each family stays ≤ 2θ up to the cut and below
    2θ/σ' above it (σ'_b = s5 Cb = 0.6, σ'_s = s3 Cs = 3), for every k of the grid."""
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
        assert amp.max() < 2.0 * p.stabiliser_margin / 0.6 + 1e-12
        assert amp.max() < 2.0
    if dt <= p.stabiliser_margin * min(lim["bending"], lim["stretching"]) * (1 + 1e-12):
        assert np.all(slow[k <= qh] == 1.0)     # where the explicit step is stable with the margin: untouched
    else:
        assert slow[-1] > 1.0


def test_isotropic_symbol_slows_the_shape_scale_as_the_issue_says():
    """The default sweep at 32³ (dt = 2.29e-4): 1 + dt (s5 k³ + s3 k) at k = 1/R = 5 is 2.17
    (the stretching term 1.14 of it); the selective symbol leaves k = 5 alone (cuts 14.4, 26.2)."""
    grid = Grid(32)
    iso = Params(time_stepping="stabilised")
    dt = iso.dt_safety * stepping.time_step_limits(grid, iso)["stabilised"]
    assert dt == pytest.approx(2.289e-4, rel=1e-3)
    assert stepping.stabiliser_slowdown(iso, dt, 5.0) == pytest.approx(1 + dt * (125 + 5000), rel=1e-12)
    assert stepping.stabiliser_slowdown(_params(), dt, 5.0) == 1.0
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
