"""Exact signed distances behind :mod:`vesiflow.model.shapes` (private; use the public shapes).

* :func:`ellipsoid_distance` — signed distance to the triaxial ellipsoid
  ``(x/a)² + (y/b)² + (z/c)² = 1`` (φ < 0 inside) and the closest surface point, per point,
  by D. Eberly, *Distance from a point to an ellipse, an ellipsoid, or a hyperellipsoid*
  (Geometric Tools, 2013/2020). The closest point is ``x_i = e_i² y_i / (t + e_i²)`` where
  ``t`` is the unique root of ``F(t) = Σ (e_i y_i / (t + e_i²))² − 1`` on ``(−e_min², ∞)``
  (``t < 0`` inside, ``t > 0`` outside). It is found by bisection until the bracket collapses
  to adjacent doubles, so the root is exact to round-off (no Newton tolerance to tune). Eberly
  bisects in ``s = t / e_min²``; here the unknown is ``u = s + 1 = (t + e_min²) / e_min²``,
  with the shifts ``(e_i² − e_min²)/e_min²`` precomputed, so the smallest denominator
  ``t + e_min²`` — tiny for inside points near the medial disc, or near the centre of a
  sphere — keeps full relative precision. Points on the symmetry planes and axes — where the
  closest point of an inside point may leave the plane (the medial disc of the two shortest
  axes) — take Eberly's separate branches. Axes are sorted (``e0 ≥ e1 ≥ e2``) and the
  coordinates folded into the first octant; equal semi-axes (spheroids, spheres) are handled
  by the same branches (a zero denominator only ever appears in a comparison).
* :func:`dumbbell_distance` — signed distance to the paper's dumbbell (§3.2) from its
  generating profile in the meridian half-plane (see the function).

Both are the only implementations of their kernels.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Bisection steps allowed for the root: enough to reach adjacent doubles from any bracket,
#: including brackets that shrink towards a sub-normal root (Eberly's bound, digits − min_exponent).
_MAX_BISECTIONS = 1100


@njit(cache=True, fastmath=False)
def _root_2d(r0, c0, z0, z1, g):
    """Root u = s + 1 > 0 of (r0 z0/(u + c0))² + (z1/u)² = 1, c0 = r0 − 1 ≥ 0."""
    n0 = r0 * z0
    u0 = z1
    u1 = 1.0 if g < 0.0 else math.hypot(n0, z1)
    u = 1.0
    for _ in range(_MAX_BISECTIONS):
        u = 0.5 * (u0 + u1)
        if u == u0 or u == u1:
            break
        q0 = n0 / (u + c0)
        q1 = z1 / u
        g = q0 * q0 + q1 * q1 - 1.0
        if g > 0.0:
            u0 = u
        elif g < 0.0:
            u1 = u
        else:
            break
    return u


@njit(cache=True, fastmath=False)
def _root_3d(r0, r1, c0, c1, z0, z1, z2, g):
    """Root u = s + 1 > 0 of Σ (r_i z_i/(u + c_i))² = 1, c_i = r_i − 1 ≥ 0, r_2 = 1."""
    n0 = r0 * z0
    n1 = r1 * z1
    u0 = z2
    u1 = 1.0 if g < 0.0 else math.sqrt(n0 * n0 + n1 * n1 + z2 * z2)
    u = 1.0
    for _ in range(_MAX_BISECTIONS):
        u = 0.5 * (u0 + u1)
        if u == u0 or u == u1:
            break
        q0 = n0 / (u + c0)
        q1 = n1 / (u + c1)
        q2 = z2 / u
        g = q0 * q0 + q1 * q1 + q2 * q2 - 1.0
        if g > 0.0:
            u0 = u
        elif g < 0.0:
            u1 = u
        else:
            break
    return u


@njit(cache=True, fastmath=False)
def _ellipse(e0, e1, y0, y1):
    """Distance from (y0, y1) ≥ 0 to the ellipse with e0 ≥ e1 > 0; returns (d, x0, x1)."""
    if y1 > 0.0:
        if y0 > 0.0:
            z0 = y0 / e0
            z1 = y1 / e1
            g = z0 * z0 + z1 * z1 - 1.0
            if g != 0.0:
                r0 = (e0 / e1) ** 2
                c0 = (e0 - e1) * (e0 + e1) / (e1 * e1)
                u = _root_2d(r0, c0, z0, z1, g)
                x0 = r0 * y0 / (u + c0)
                x1 = y1 / u
                return math.hypot(x0 - y0, x1 - y1), x0, x1
            return 0.0, y0, y1
        return abs(y1 - e1), 0.0, e1
    # y1 == 0: an inside point near the major axis may have its closest point off the axis
    numer0 = e0 * y0
    denom0 = e0 * e0 - e1 * e1
    if numer0 < denom0:
        xde0 = numer0 / denom0
        x0 = e0 * xde0
        x1 = e1 * math.sqrt(1.0 - xde0 * xde0)
        return math.hypot(x0 - y0, x1), x0, x1
    return abs(y0 - e0), e0, 0.0


@njit(cache=True, fastmath=False)
def _ellipsoid(e0, e1, e2, y0, y1, y2):
    """Distance from y ≥ 0 (componentwise) to the ellipsoid e0 ≥ e1 ≥ e2 > 0; (d, x0, x1, x2)."""
    if y2 > 0.0:
        if y1 > 0.0:
            if y0 > 0.0:
                z0 = y0 / e0
                z1 = y1 / e1
                z2 = y2 / e2
                g = z0 * z0 + z1 * z1 + z2 * z2 - 1.0
                if g != 0.0:
                    r0 = (e0 / e2) ** 2
                    r1 = (e1 / e2) ** 2
                    c0 = (e0 - e2) * (e0 + e2) / (e2 * e2)
                    c1 = (e1 - e2) * (e1 + e2) / (e2 * e2)
                    u = _root_3d(r0, r1, c0, c1, z0, z1, z2, g)
                    x0 = r0 * y0 / (u + c0)
                    x1 = r1 * y1 / (u + c1)
                    x2 = y2 / u
                    d = math.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2 + (x2 - y2) ** 2)
                    return d, x0, x1, x2
                return 0.0, y0, y1, y2
            d, x1, x2 = _ellipse(e1, e2, y1, y2)
            return d, 0.0, x1, x2
        if y0 > 0.0:
            d, x0, x2 = _ellipse(e0, e2, y0, y2)
            return d, x0, 0.0, x2
        return abs(y2 - e2), 0.0, 0.0, e2
    # y2 == 0: an inside point near the (e0, e1) plane may have its closest point off the plane
    denom0 = e0 * e0 - e2 * e2
    denom1 = e1 * e1 - e2 * e2
    numer0 = e0 * y0
    numer1 = e1 * y1
    if numer0 < denom0 and numer1 < denom1:
        xde0 = numer0 / denom0
        xde1 = numer1 / denom1
        discr = 1.0 - xde0 * xde0 - xde1 * xde1
        if discr > 0.0:
            x0 = e0 * xde0
            x1 = e1 * xde1
            x2 = e2 * math.sqrt(discr)
            d = math.sqrt((x0 - y0) ** 2 + (x1 - y1) ** 2 + x2 * x2)
            return d, x0, x1, x2
    d, x0, x1 = _ellipse(e0, e1, y0, y1)
    return d, x0, x1, 0.0


@njit(cache=True, fastmath=False)
def _ellipsoid_kernel(px, py, pz, axes, order, out_d, out_x):
    n = px.shape[0]
    e0 = axes[order[0]]
    e1 = axes[order[1]]
    e2 = axes[order[2]]
    p = np.empty(3)
    y = np.empty(3)
    for i in range(n):
        p[0] = px[i]
        p[1] = py[i]
        p[2] = pz[i]
        y[0] = abs(p[order[0]])
        y[1] = abs(p[order[1]])
        y[2] = abs(p[order[2]])
        d, x0, x1, x2 = _ellipsoid(e0, e1, e2, y[0], y[1], y[2])
        inside = (p[0] / axes[0]) ** 2 + (p[1] / axes[1]) ** 2 + (p[2] / axes[2]) ** 2 < 1.0
        out_d[i] = -d if inside else d
        # unfold the closest point back to the original axes and octant
        out_x[i, order[0]] = math.copysign(x0, p[order[0]])
        out_x[i, order[1]] = math.copysign(x1, p[order[1]])
        out_x[i, order[2]] = math.copysign(x2, p[order[2]])


def ellipsoid_distance(x, y, z, a: float, b: float, c: float, *, closest: bool = False):
    """Signed distance from points ``(x, y, z)`` (relative to the centre) to the ellipsoid
    with semi-axes ``a, b, c`` along x, y, z; φ < 0 inside.

    Arrays of any common shape; returns an array of that shape, and with ``closest=True``
    also the closest surface points, shape ``(*shape, 3)``.
    """
    x, y, z = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x, y, z)))
    shape = x.shape
    axes = np.array([a, b, c], dtype=np.float64)
    order = np.argsort(-axes, kind="stable").astype(np.int64)  # e0 >= e1 >= e2
    px, py, pz = (np.ascontiguousarray(v).ravel() for v in (x, y, z))
    d = np.empty(px.size)
    xs = np.empty((px.size, 3))
    _ellipsoid_kernel(px, py, pz, axes, order, d, xs)
    d = d.reshape(shape)
    if closest:
        return d, xs.reshape(*shape, 3)
    return d


def dumbbell_distance(rho, z, alpha: float, w: float, r: float):
    """Signed distance to the dumbbell ``min(φ1, φ2, φ3)`` of the paper (§3.2), axis along z.

    ``rho = sqrt(x² + y²) ≥ 0`` and ``z`` are relative to the centre. The solid is the union
    of the balls of radius ``r`` at ``z = ±alpha`` and the cylinder ``rho ≤ w, |z| ≤ alpha``;
    with ``0 < w ≤ r`` and ``alpha > s = sqrt(r² − w²)`` its boundary, in the meridian
    half-plane and for ``z ≥ 0`` (the shape is symmetric in z, and the mirrored half of the
    profile is never the closer one for a point with ``z ≥ 0``), is

    * the arc of the circle of radius ``r`` about ``(0, alpha)`` from the pole ``(0, alpha + r)``
      down to the junction ``J = (w, h)``, ``h = alpha − s``;
    * the segment ``rho = w`` from ``J`` down to the mid-plane.

    The 3-D distance to a surface of revolution is the 2-D distance of ``(rho, z)`` to its
    profile (the closest point lies in the same meridian plane), so

    * arc: ``| |p − C| − r |`` if ``p`` lies in the angular sector of the arc seen from its
      centre ``C``, else ``|p − J|``;
    * segment: ``|rho − w|`` if ``|z| ≤ h``, else ``|p − J|``;

    and the sign is the union test (inside the neck cylinder below the junction, or inside
    a ball). Exact to round-off; the distance has kinks only on the medial axes (the
    exterior bisector of the concave crease at J and the interior medial set).
    """
    rho = np.asarray(rho, dtype=np.float64)
    zz = np.abs(np.asarray(z, dtype=np.float64))
    s = math.sqrt(max(r * r - w * w, 0.0))
    h = alpha - s
    # angular coordinate about the upper centre, measured from +z towards +rho, in [0, pi]
    vz = zz - alpha
    theta = np.arctan2(rho, vz)
    theta_j = math.atan2(w, -s)
    dist_c = np.hypot(rho, vz)
    dist_j = np.hypot(rho - w, zz - h)
    d_arc = np.where(theta <= theta_j, np.abs(dist_c - r), dist_j)
    d_seg = np.where(zz <= h, np.abs(rho - w), dist_j)
    d = np.minimum(d_arc, d_seg)
    inside = ((zz <= h) & (rho < w)) | (dist_c < r)
    return np.where(inside, -d, d)
