"""The Numba kernels behind the band box (vesiflow.model._band_kernels) against NumPy."""

import numpy as np
import pytest

from vesiflow.model import _band_kernels


def _numpy_sign_changes(phi):
    """1 where φ < 0 differs from a face neighbour's (no wrap at the walls)."""
    ins = phi < 0.0
    change = np.zeros(phi.shape, dtype=bool)
    for axis in range(3):
        lower = [slice(None)] * 3
        upper = [slice(None)] * 3
        lower[axis], upper[axis] = slice(0, -1), slice(1, None)
        d = ins[tuple(lower)] ^ ins[tuple(upper)]
        change[tuple(lower)] |= d
        change[tuple(upper)] |= d
    return change


@pytest.mark.parametrize("shape", [(3, 3, 3), (2, 5, 3), (7, 6, 2), (9, 11, 13), (16, 16, 16)])
def test_sign_changes_are_numpys(shape, rng):
    """The sign-change cells of the kernel (its rows along z with the end cells apart, the
    walls by the cell's own index) equal the NumPy mask cell for cell, walls and the ends of
    every row included, and its box is the mask's bounding box; none: lo = shape, hi = 0."""
    for level in (-0.5, 0.0, 0.7, 2.0):
        phi = rng.standard_normal(shape) + level
        change = np.empty(shape, dtype=np.uint8)
        lo, hi = _band_kernels._sign_changes(phi, change)
        ref = _numpy_sign_changes(phi)
        np.testing.assert_array_equal(change.view(bool), ref)
        if ref.any():
            idx = np.nonzero(ref)
            assert list(lo) == [int(i.min()) for i in idx]
            assert list(hi) == [int(i.max()) + 1 for i in idx]
        else:
            assert list(lo) == list(shape) and list(hi) == [0, 0, 0]
    change = np.empty(shape, dtype=np.uint8)
    lo, hi = _band_kernels._sign_changes(np.ones(shape), change)
    assert not change.any() and list(lo) == list(shape) and list(hi) == [0, 0, 0]
