"""Tests of the DST-I through a real DFT of n points (vesiflow.numerics._dst1, speed issue 19).

Tolerances. The pre-processing is exact to one rounding per point and the DFT is FFTW's
(backward stable, O(ε log n)); the post-processing's running sum of up to n/2 terms adds at
most n/2 roundings of max|F|, i.e. 32 ε ≈ 4e-15 relative at n = 64. Measured against FFTW's
``RODFT00``: ≤ 1.7e-15 relative on every size below. 1e-13 keeps a margin of ~30 over the
bound and still catches any wrong weight, sign or index (an O(1) relative error).
"""

from __future__ import annotations

import numpy as np
import pyfftw
import pytest

from vesiflow.numerics import _dst1

SIZES = [2, 3, 7, 8, 9, 16, 63, 64]   # odd, even, prime, powers of two and not
TOL = 1e-13


def _buffers(face_shape, axis, lines=False):
    buf = np.ascontiguousarray(np.zeros(face_shape))
    rshape, cshape = _dst1.work_shapes(face_shape, axis, lines)
    r = pyfftw.empty_aligned(rshape, dtype=np.float64)
    c = pyfftw.empty_aligned(cshape, dtype=np.complex128)
    r2c = pyfftw.FFTW(r, c, axes=(1,), direction="FFTW_FORWARD", flags=("FFTW_ESTIMATE",), threads=1)
    return buf, r, c, r2c


def _interior(a, axis):
    index = [slice(None)] * 3
    index[axis] = slice(1, -1)
    return tuple(index)


def _rodft00(x, axis):
    """FFTW's RODFT00 of ``x`` along ``axis`` (the reference)."""
    x = x.copy()
    plan = pyfftw.FFTW(x, x, axes=(axis,), direction=["FFTW_RODFT00"], flags=("FFTW_ESTIMATE",), threads=1)
    plan.execute()
    return x


def _dst1_rfft(buf, axis, r, c, r2c, factor=2.0, lines=False):
    view = _dst1.transform_view(buf, axis, lines)
    _dst1.pre(view, r, _dst1.weights(buf.shape[axis] - 1))
    r2c.execute()
    _dst1.post(c, view, factor)


#: (axis, lines): the plane loops along each axis, the line loops along the innermost one
LAYOUTS = [(0, False), (1, False), (2, False), (2, True)]


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("axis, lines", LAYOUTS)
def test_matches_fftw_rodft00(n, axis, lines, rng):
    """Random interior faces: the result is FFTW's RODFT00 along the axis, in both layouts; the
    wall faces are neither read (garbage there changes nothing) nor written (they keep their
    values)."""
    shape = [5, 6, 4]
    shape[axis] = n + 1
    buf, r, c, r2c = _buffers(tuple(shape), axis, lines)
    buf[...] = rng.standard_normal(buf.shape)
    walls = [slice(None)] * 3
    walls[axis] = [0, n]
    walls = tuple(walls)
    wall_values = buf[walls].copy()
    ref = _rodft00(buf[_interior(buf, axis)], axis)
    _dst1_rfft(buf, axis, r, c, r2c, lines=lines)
    got = buf[_interior(buf, axis)]
    assert np.abs(got - ref).max() <= TOL * np.abs(ref).max()
    assert np.array_equal(buf[walls], wall_values)


@pytest.mark.parametrize("n", [7, 16])
def test_sine_modes(n):
    """Manufactured: the mode sin(π m j / n) on the faces j = 0 … n transforms to n δ_{km}
    (FFTW's unnormalised 2 Σ_j f_j sin(π j k / n)), for every m = 1 … n−1."""
    j = np.arange(n + 1)
    for m in range(1, n):
        buf, r, c, r2c = _buffers((1, n + 1, 1), 1)
        buf[0, :, 0] = np.sin(np.pi * m * j / n)
        _dst1_rfft(buf, 1, r, c, r2c)
        expect = np.zeros(n - 1)
        expect[m - 1] = n
        assert np.abs(buf[0, 1:-1, 0] - expect).max() <= TOL * n


@pytest.mark.parametrize("n", [9, 64])
@pytest.mark.parametrize("axis, lines", LAYOUTS)
def test_post_scale_pre_is_the_composition(n, axis, lines, rng):
    """post × multiplier, then pre, in one pass: a DST-I, a point-wise multiplier in the view's
    order and a second DST-I equal FFTW's RODFT00 · s · RODFT00 (the factor 2 of each FFTW
    transform included), in both layouts."""
    shape = [n, n, n]
    shape[axis] = n + 1
    buf, r, c, r2c = _buffers(tuple(shape), axis, lines)
    buf[...] = rng.standard_normal(buf.shape)
    inner = _interior(buf, axis)
    s = rng.uniform(0.5, 2.0, buf[inner].shape)
    ref = _rodft00(_rodft00(buf[inner], axis) * s, axis)
    view = _dst1.transform_view(buf, axis, lines)
    w = _dst1.weights(n)
    _dst1.pre(view, r, w)
    r2c.execute()
    s_view = s.reshape(-1, s.shape[-1]) if lines else np.ascontiguousarray(_dst1.transform_view(s, axis))
    _dst1.post_scale_pre(c, view, s_view, r, w, 2.0)
    r2c.execute()
    _dst1.post(c, view, 2.0)
    assert np.abs(buf[inner] - ref).max() <= TOL * np.abs(ref).max()


@pytest.mark.parametrize("n", [2, 3, 8, 9, 64])
def test_lines_are_the_planes(n, rng):
    """The line loops give the plane loops' numbers to the bit (one set of formulas, the same
    operations on the same operands; the running sum carried in a scalar instead of re-read from
    the buffer): the same lines, laid out once as lines ``(L, ·)`` and once as the plane
    ``(1, ·, L)``, through pre, post, and post × multiplier + pre, from the same r2c output.
    The wall faces are not written in either."""
    n_lines = 7
    faces = rng.standard_normal((n_lines, n + 1))
    spec = rng.standard_normal((n_lines, n // 2 + 1)) + 1j * rng.standard_normal((n_lines, n // 2 + 1))
    s = rng.uniform(0.5, 2.0, (n_lines, n - 1))
    w = _dst1.weights(n)

    def as_plane(a):
        return np.ascontiguousarray(a.T)[None]

    r_l, r_p = np.zeros((n_lines, n)), np.zeros((1, n, n_lines))
    _dst1.pre(faces, r_l, w)
    _dst1.pre(as_plane(faces), r_p, w)
    assert np.array_equal(r_l, r_p[0].T)
    for scaled in (False, True):
        b_l, b_p = faces.copy(), as_plane(faces)
        if scaled:
            _dst1.post_scale_pre(spec, b_l, s, r_l, w, 2.0)
            _dst1.post_scale_pre(as_plane(spec), b_p, as_plane(s), r_p, w, 2.0)
            assert np.array_equal(r_l, r_p[0].T)
        else:
            _dst1.post(spec, b_l, 2.0)
            _dst1.post(as_plane(spec), b_p, 2.0)
        assert np.array_equal(b_l, b_p[0].T)
        assert np.array_equal(b_l[:, [0, n]], faces[:, [0, n]])


def test_layout():
    """The plane view puts the transform axis in the middle, the line view is the buffer's lines
    along its innermost axis; both keep the buffer's memory."""
    buf = np.zeros((4, 6, 9))
    for axis in range(3):
        v = _dst1.transform_view(buf, axis)
        assert v.shape[1] == buf.shape[axis] and np.shares_memory(v, buf)
    v = _dst1.transform_view(buf, 2, lines=True)
    assert v.shape == (24, 9) and np.shares_memory(v, buf)
    v[5, 3] = 1.0
    assert buf[0, 5, 3] == 1.0
    for bad, axis in ((buf, 1), (buf[:, :, 1:], 2)):
        with pytest.raises(ValueError, match="lines"):
            _dst1.transform_view(bad, axis, lines=True)
    assert _dst1.work_shapes((4, 6, 9), 2) == ((4, 8, 6), (4, 5, 6))
    assert _dst1.work_shapes((4, 6, 9), 2, lines=True) == ((24, 8), (24, 5))
    assert np.allclose(_dst1.weights(4), [0.0, np.sqrt(0.5), 1.0, np.sqrt(0.5)], rtol=0, atol=1e-15)


def _post_reference(c, n, factor):
    """The post-processing in NumPy along the last axis of ``c`` (``(…, n//2 + 1)``): the even
    faces from ``Im c``, the odd ones by ``np.cumsum`` of ``Re c`` (a sequential sum, so the
    same additions in the same order as a running sum), ``(…, n − 1)`` faces 1 … n−1."""
    out = np.empty(c.shape[:-1] + (n - 1,))
    evens = np.arange(2, n, 2)
    out[..., evens - 1] = -factor * c[..., evens // 2].imag
    odds = np.arange(1, n, 2)
    terms = factor * c[..., : odds.size].real
    terms[..., 0] = 0.5 * factor * c[..., 0].real
    out[..., odds - 1] = np.cumsum(terms, axis=-1)
    return out


@pytest.mark.parametrize("n", [2, 3, 8, 9, 64])
def test_post_is_the_running_sum(n, rng):
    """post and post × multiplier, in both layouts, equal a NumPy evaluation of the formulas bit
    for bit (:func:`_post_reference`, the product with the multiplier taken after the sum):
    the scratch row of the plane loops and the scalar of the line loops carry the same sum."""
    n_lines, factor = 6, 2.0
    spec = rng.standard_normal((n_lines, n // 2 + 1)) + 1j * rng.standard_normal((n_lines, n // 2 + 1))
    s = rng.uniform(0.5, 2.0, (n_lines, n - 1))
    ref = _post_reference(spec, n, factor)
    w = _dst1.weights(n)
    for lines in (True, False):
        def lay(a):
            return a if lines else np.ascontiguousarray(a.T)[None]

        def back(a):
            return a if lines else a[0].T
        b = lay(np.zeros((n_lines, n + 1)))
        _dst1.post(lay(spec), b, factor)
        assert np.array_equal(back(b)[:, 1:-1], ref)
        r = lay(np.zeros((n_lines, n)))
        _dst1.post_scale_pre(lay(spec), b, lay(s), r, w, factor)
        assert np.array_equal(back(b)[:, 1:-1], ref * s)
