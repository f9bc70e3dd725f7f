"""Revolved equilibrium profiles as initial shapes (private helper of :mod:`vesiflow.model.shapes`).

The ``discocyte`` and ``stomatocyte`` families of :mod:`vesiflow.model.shapes` start a run from the
axisymmetric equilibrium of the Seifert–Berndl–Lipowsky branch itself
(:func:`vesiflow.model.reference.equilibrium_shape`, area 4π at R0 = 1), scaled to R0 and
revolved about z. This module gives that shape's exact geometry from the spectral profile:

* area and volume by the profile's Gauss–Legendre quadrature (:meth:`AxisymmetricShape.area_volume`);
* the principal curvatures ``κ_m = ψ_s``, ``κ_p = sin ψ / ρ`` on a dense arclength grid, and the
  smallest curvature radius ``1 / max(|κ_m|, |κ_p|)``;
* the thinnest part as the shortest chord along the membrane normal, inwards (a wall: the
  discocyte's dimple, the stomatocyte's cup) or outwards where the normal meets the membrane
  again (a gap: the stomatocyte's mouth), in the meridian plane through the axis (the profile
  and its mirror image ρ → −ρ);
* the signed distance on a grid by :func:`vesiflow.model.reference.profile_level_set`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

#: The axisymmetric branch each revolved family takes its profile from.
BRANCH = {"discocyte": "oblate", "stomatocyte": "stomatocyte"}


@functools.lru_cache(maxsize=32)
def equilibrium(family: str, tau: float):
    """The reference branch's equilibrium shape (area 4π) of ``family`` at ``tau`` (cached)."""
    from vesiflow.model import reference

    return reference.equilibrium_shape(BRANCH[family], float(tau))


def _curvatures(shape, n: int = 4097) -> dict:
    """Dense profile (R0 = 1) with its principal curvatures (κ_p at the poles = κ_m)."""
    _, cv = shape.curve_at_arclength(n)
    lam = cv["length_scale"]
    rho, z = lam * cv["rho"], lam * cv["z"]
    km = cv["dpsi"] / (lam * cv["sigma"])
    with np.errstate(divide="ignore", invalid="ignore"):
        kp = np.where(rho > 1e-9, np.sin(cv["psi"]) / np.where(rho > 1e-9, rho, 1.0), km)
    kp[0], kp[-1] = km[0], km[-1]
    rho[0] = rho[-1] = 0.0
    return {"rho": rho, "z": z - 0.5 * (z.min() + z.max()), "psi": cv["psi"], "km": km, "kp": kp}


def _ray_hits(origins, dirs, a, b):
    """Distance along each ray ``origins + s dirs`` (s > 0) to the nearest segment ``a–b`` (inf: none)."""
    d = b - a                                               # (m, 2)
    r = a[None, :, :] - origins[:, None, :]                 # (n, m, 2)
    den = dirs[:, None, 0] * d[None, :, 1] - dirs[:, None, 1] * d[None, :, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (r[..., 0] * d[None, :, 1] - r[..., 1] * d[None, :, 0]) / den
        u = (r[..., 0] * dirs[:, None, 1] - r[..., 1] * dirs[:, None, 0]) / den
    ok = (den != 0) & (u >= 0) & (u <= 1) & (s > 1e-6)
    return np.where(ok, s, np.inf).min(axis=1)


def thinnest(rho, z, psi, samples: int = 1024) -> tuple[float, str]:
    """``(length, feature)``: the shortest chord along the normal of the revolved profile (R0 units)."""
    # the closed cross-section through the axis: the profile and its mirror image
    poly = np.concatenate([np.stack([rho, z], 1), np.stack([-rho[::-1], z[::-1]], 1)[1:]])
    a, b = poly[:-1], poly[1:]
    idx = np.unique(np.linspace(0, len(rho) - 1, samples).astype(int))
    p = np.stack([rho[idx], z[idx]], 1)
    n_out = np.stack([np.sin(psi[idx]), -np.cos(psi[idx])], 1)
    wall = _ray_hits(p, -n_out, a, b)
    gap = _ray_hits(p + 1e-9 * n_out, n_out, a, b)
    w, g = float(wall.min()), float(gap.min())
    if g < w:
        return g, "narrowest gap along the outward normal (the mouth or dimples)"
    return w, "shortest wall chord along the inward normal"


@functools.lru_cache(maxsize=32)
def geometry(family: str, tau: float) -> dict:
    """Exact geometry at R0 = 1: area, volume, extent (ρ_max, ρ_max, half the z-range),
    thickness and its feature, the smallest curvature radius, and the branch energy."""
    shape = equilibrium(family, tau)
    area, volume = shape.area_volume()
    cv = _curvatures(shape)
    kmax = float(np.max(np.maximum(np.abs(cv["km"]), np.abs(cv["kp"]))))
    thick, feature = thinnest(cv["rho"], cv["z"], cv["psi"])
    half_z = 0.5 * float(cv["z"].max() - cv["z"].min())
    rmax = float(cv["rho"].max())
    return dict(area=float(area), volume=float(volume), extent=(rmax, rmax, half_z), thickness=thick,
                thinnest_feature=feature, min_curvature_radius=1.0 / kmax, energy=float(shape.energy),
                tau_profile=float(shape.tau))


def level_set(family: str, tau: float, R0: float, grid, center, perturbation: float, mode: int,
              phase: float) -> np.ndarray:
    """Signed distance to the revolved profile (axis along z through ``center``), optionally
    displaced along its normal by ``perturbation · R0 · min(ρ/ρ_max, 1)^mode · cos(mode θ + phase)``
    (an off-axisymmetric mode; zero on the axis, so φ stays smooth there)."""
    phi = equilibrium(family, tau).level_set(grid, R0, center=center)
    if perturbation != 0.0:
        X, Y, _ = grid.mesh()
        x, y = X - center[0], Y - center[1]
        rmax = geometry(family, tau)["extent"][0] * R0
        weight = np.minimum(np.hypot(x, y) / rmax, 1.0) ** mode
        phi = phi - perturbation * R0 * weight * np.cos(mode * np.arctan2(y, x) + phase)
    return phi


def perturbation_phase(seed) -> float:
    """The phase of the off-axisymmetric mode drawn from ``numpy.random.default_rng(seed)``."""
    return float(2.0 * math.pi * np.random.default_rng(seed).random())
