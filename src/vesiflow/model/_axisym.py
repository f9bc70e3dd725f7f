"""Spectral discretisation of axisymmetric vesicle profiles (private helper of
:mod:`vesiflow.model.reference`).

Parametrisation
---------------
The generating curve (meridian) of a closed axisymmetric surface of genus 0 is written in
the half plane ``(ρ, z)``, ``ρ ≥ 0``, by its arclength ``s ∈ [0, L]`` and its tangent angle
``ψ(s)``::

    ρ'(s) = cos ψ,   z'(s) = sin ψ,   ρ(0) = z(0) = 0,   ψ(0) = 0,   ψ(L) = π,

so that the curve leaves the "bottom" pole horizontally, turns anticlockwise around the
interior and returns to the axis (closure ``ρ(L) = 0``) at the other pole. In the
arclength fraction ``t = s / L``::

    ψ(t) = π t + Σ_k b_k sin(k π t).

Every term of the sine series is odd about ``t = 0`` and, after subtracting π, about
``t = 1``: the surface is smooth at both poles by construction and the principal curvatures

    κ_m = ψ'(s)            (meridional),     κ_p = sin ψ / ρ      (parallel)

are regular there. Up-down (``z → -z``) symmetric shapes use the even modes only
(``ψ(1 - t) = π - ψ(t)``, which also closes the curve identically); the general expansion
(all ``k``), needed for stomatocytes, closes the curve through the constraint
``∫₀¹ cos ψ dt = 0``.

Parametrisation speed
---------------------
Optionally the curve is parametrised not by arclength but by ``t`` with a prescribed
speed ``ds/dt = L σ(t)``, ``σ(t) = 1 + Σ_j a_j cos(jπt)`` (``∫σ = 1``; even about both
ends, so the poles stay smooth; even ``j`` only in the symmetric class). A stomatocyte's
neck is a short stretch of arclength where ψ turns fast; with arclength the sine
spectrum decays slowly (about 280 modes for 1e-8 at τ = 0.5), with σ chosen by
equidistributing ``m = √(1 + ℓ²(κ_m² + κ_p²))`` (:func:`reparametrise`) about 2.5 times
fewer modes are needed. ``ψ(t)`` keeps its sine series;
``ρ' = σ cos ψ``, ``κ_m = ψ_t / (L σ)``.

Quadrature
----------
All integrands are analytic functions of ``t`` on ``[0, 1]``: Gauss–Legendre quadrature on
``M`` nodes is exponentially accurate. ``ρ(t) = ∫₀ᵗ cos ψ`` at the nodes comes from the
Legendre interpolant of ``cos ψ`` integrated exactly (a dense "cumulative integration"
matrix), again spectrally accurate. To keep ``ρ(1) = 0`` during the iterations of the
optimiser even while the closure constraint is violated, ``ρ`` is taken as
``∫₀ᵗ cos ψ - g β(t)`` with ``g = ∫₀¹ cos ψ`` and ``β = 3t² - 2t³`` (``β' = 0`` at both
ends, so the curve still meets the axis at right angles); at a solution ``g = 0`` to round
off and the blend has no effect.

The functional
--------------
With the length scale fixed by ``L = 1`` inside this module, the scale-invariant
quantities are computed and the physical scale (area ``4π``, i.e. equivalent-sphere radius
``R0 = 1``) is applied afterwards::

    S = 2π ∫ ρ ds,   V = π ∫ ρ² sin ψ ds,   W = ∫ H² dS = 2π ∫ (ψ_s + sin ψ / ρ)² ρ ds,
    M = ∫ H dS = 2π ∫ (ψ_s ρ + sin ψ) ds,

with ``H = κ_m + κ_p`` (``H = 2/R`` on a sphere, outward normal). The reduced energy of the
spontaneous-curvature model at area ``4π`` is ``e = ∫ (H - c0)² dS / (16π)``
``= (W - 2 c0 λ M + 4π c0²) / (16π)``, ``λ = √(4π / S)`` being the factor that scales the
``L = 1`` curve to area ``4π``; the reduced volume ``τ = 3V/(4π) λ³``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import legendre as npleg
from scipy import optimize
from scipy.special import roots_legendre

__all__ = ["Discretisation", "Solution", "solve", "fit_coefficients", "cup_angle",
           "reparametrise", "transform", "sigma_values", "parameter_of_arclength",
           "euler_lagrange_residual",
           "self_intersects"]

FOUR_PI = 4.0 * np.pi
SIXTEEN_PI = 16.0 * np.pi


def _beta(t):
    return t * t * (3.0 - 2.0 * t)


class Discretisation:
    """Modes, nodes and the dense matrices of one profile resolution.

    Parameters
    ----------
    modes : int
        Number of sine modes ``K`` (wave numbers ``1..K``, or ``2, 4, .., 2K`` when
        ``symmetric``).
    symmetric : bool
        Up-down symmetric class (even modes only, closure automatic).
    nodes : int, optional
        Gauss–Legendre nodes ``M``; default ``2 k_max + 48``. Far fewer is dangerous, not
        just inaccurate: below ``M ≈ 1.4 k_max`` the quadrature aliases the highest modes
        and the discrete functional acquires spurious minima far below the true one
        (seen: e = 0.70 < 1 at ``M = 1.3 k_max``, violating the Willmore bound).

    The speed function σ (see the module docstring) is not part of the discretisation:
    every method takes its cosine coefficients ``sigma = (a_1, …, a_J)`` (``None``:
    arclength).
    """

    def __init__(self, modes: int, symmetric: bool, nodes: int | None = None):
        modes = int(modes)
        if modes < 1:
            raise ValueError(f"need at least one mode, got {modes}")
        self.modes = modes
        self.symmetric = bool(symmetric)
        self.k = (2 * np.arange(1, modes + 1) if symmetric else np.arange(1, modes + 1)).astype(float)
        kmax = int(self.k[-1])
        self.nodes = int(nodes) if nodes is not None else 2 * kmax + 48
        M = self.nodes
        x, wx = roots_legendre(M)
        self.x = x
        self.t = 0.5 * (x + 1.0)
        self.w = 0.5 * wx
        kt = np.pi * np.outer(self.t, self.k)
        self.A = np.sin(kt)                      # ψ - πt
        self.Ad = np.pi * self.k * np.cos(kt)    # d/dt
        self.pi_t = np.pi * self.t
        self.beta = _beta(self.t)
        # values at the nodes -> Legendre coefficients (exact for degree < M) ...
        V = npleg.legvander(x, M - 1)
        self._C = (np.arange(M) + 0.5)[:, None] * (V.T * wx)
        # ... -> coefficients of the antiderivative in t from t = 0 (x = -1)
        self._I = npleg.legint(np.eye(M), lbnd=-1, scl=0.5)        # (M+1, M)
        self.Q = npleg.legvander(x, M) @ (self._I @ self._C)       # cumulative integral
        self._sig_cache = (None, None)

    # ------------------------------------------------------------ the speed σ
    def sigma_nodes(self, sigma) -> np.ndarray:
        """σ at the quadrature nodes."""
        if sigma is None or len(sigma) == 0:
            return np.ones(self.nodes)
        key, val = self._sig_cache
        if key is not None and len(key) == len(sigma) and np.array_equal(key, sigma):
            return val
        sigma = np.array(sigma, dtype=float)
        val = sigma_values(sigma, self.t)[0]
        self._sig_cache = (sigma, val)
        return val

    def n_constraints(self) -> int:
        return 1 if self.symmetric else 2

    # --------------------------------------------------------------- functional
    def evaluate(self, b, c0: float = 0.0, grad: bool = True, sigma=None):
        """Reduced energy, reduced volume and closure (with gradients) of coefficients ``b``.

        Works for complex ``b`` (complex-step differentiation of the gradients).
        Returns ``(e, tau, g, de, dtau, dg)`` (gradients ``None`` unless ``grad``).
        """
        A, Ad, Q, w = self.A, self.Ad, self.Q, self.w
        sig = self.sigma_nodes(sigma)
        psi = self.pi_t + A @ b
        dpsi = np.pi + Ad @ b
        c, s = np.cos(psi), np.sin(psi)
        g = w @ (sig * c)
        rho = Q @ (sig * c) - g * self.beta
        kp = s / rho
        H = dpsi / sig + kp
        ws = w * sig
        S = 2 * np.pi * (ws @ rho)
        V = np.pi * (ws @ (rho * rho * s))
        W = 2 * np.pi * (ws @ (H * H * rho))
        Mh = 2 * np.pi * (w @ (dpsi * rho + sig * s))
        lam = np.sqrt(FOUR_PI / S)
        e = (W - 2 * c0 * lam * Mh + FOUR_PI * c0 * c0) / SIXTEEN_PI
        tau = 3 * V / FOUR_PI * lam ** 3
        if not grad:
            return e, tau, g, None, None, None
        dsc = -(sig * s)[:, None] * A
        dg = w @ dsc
        drho = Q @ dsc - np.outer(self.beta, dg)
        dkp = (c[:, None] * A - kp[:, None] * drho) / rho[:, None]
        dH = Ad / sig[:, None] + dkp
        dS = 2 * np.pi * (ws @ drho)
        dV = np.pi * ((2 * ws * rho * s) @ drho + (ws * rho * rho * c) @ A)
        dW = 2 * np.pi * ((ws * H * H) @ drho + (2 * ws * rho * H) @ dH)
        dM = 2 * np.pi * ((w * dpsi) @ drho + (w * rho) @ Ad + (ws * c) @ A)
        dlam = -0.5 * lam / S * dS
        de = (dW - 2 * c0 * (dlam * Mh + lam * dM)) / SIXTEEN_PI
        dtau = 3 / FOUR_PI * (dV * lam ** 3 + 3 * V * lam ** 2 * dlam)
        return e, tau, g, de, dtau, dg

    def hessians_complex_step(self, b, c0: float = 0.0, sigma=None):
        """Hessians of ``e``, ``τ`` and ``g`` by complex-step differentiation of the exact
        gradients (accurate to round-off, ``K`` times the cost of :meth:`hessians`; kept
        as an independent check of the analytic second derivatives)."""
        K = b.size
        h = 1e-20
        out = np.empty((3, K, K))
        for j in range(K):
            bj = b.astype(complex)
            bj[j] += 1j * h
            _, _, _, de, dtau, dg = self.evaluate(bj, c0, sigma=sigma)
            out[:, :, j] = np.array([de.imag, dtau.imag, dg.imag]) / h
        out = 0.5 * (out + out.transpose(0, 2, 1))
        return out[0], out[1], out[2]

    def hessians(self, b, c0: float = 0.0, sigma=None):
        """Exact Hessians of ``e``, ``τ`` and ``g`` (analytic second derivatives).

        Every integral is ``Σ_n w_n f(ρ_n, ψ_n, ψ_t,n)``; ψ and ψ_t are linear in ``b`` and
        ``ρ_n`` depends on ``b`` through ``σ cos ψ``, so ``Φ_ij = Σ_{αβ} D_αᵀ diag(w f_αβ) D_β
        + Σ_n w_n f_ρ,n ρ_n,ij`` with ``D_ρ = ∂ρ/∂b``, ``D_ψ = A``, ``D_ψt = A'``; the last term
        contracts to ``Aᵀ diag(-σ cos ψ ⊙ (Qᵀa - (a·β) w)) A`` with ``a = w f_ρ``.
        Cost ``O(M K² + M² K)``.
        """
        A, Ad, Q, w, beta = self.A, self.Ad, self.Q, self.w, self.beta
        sig = self.sigma_nodes(sigma)
        psi = self.pi_t + A @ b
        dpsi = np.pi + Ad @ b
        c, s = np.cos(psi), np.sin(psi)
        g = w @ (sig * c)
        rho = Q @ (sig * c) - g * beta
        kp = s / rho
        dsc = -(sig * s)[:, None] * A
        dg = w @ dsc
        D = {"r": Q @ dsc - np.outer(beta, dg), "p": A, "d": Ad}

        def quad_form(second, f_rho):
            """Σ_{αβ} D_αᵀ diag(w f_αβ) D_β + contraction of ρ_ij with w f_ρ."""
            out = np.zeros((b.size, b.size))
            for (al, be), f in second.items():
                term = D[al].T @ ((w * f)[:, None] * D[be])
                out += term if al == be else term + term.T
            a = w * f_rho
            coef = -sig * c * (Q.T @ a - (a @ beta) * w)
            out += A.T @ (coef[:, None] * A)
            return out

        tp = 2 * np.pi
        ws = w * sig
        S = tp * (ws @ rho)
        V = np.pi * (ws @ (rho * rho * s))
        Mh = tp * (w @ (dpsi * rho + sig * s))
        dS = tp * (ws @ D["r"])
        dV = np.pi * ((2 * ws * rho * s) @ D["r"] + (ws * rho * rho * c) @ A)
        dM = tp * ((w * dpsi) @ D["r"] + (w * rho) @ Ad + (ws * c) @ A)
        # f = 2πσρ
        HS = quad_form({}, tp * sig)
        # f = πσρ² sin ψ
        HV = quad_form({("r", "r"): tp * sig * s, ("r", "p"): tp * sig * rho * c,
                        ("p", "p"): -np.pi * sig * rho * rho * s}, tp * sig * rho * s)
        # f = 2π (ψ_t² ρ/σ + 2 ψ_t sin ψ + σ sin²ψ / ρ)
        HW = quad_form({("r", "r"): tp * 2 * sig * s * s / rho ** 3,
                        ("r", "p"): -tp * 2 * sig * s * c / rho ** 2,
                        ("r", "d"): tp * 2 * dpsi / sig,
                        ("p", "p"): tp * (-2 * dpsi * s + 2 * sig * (c * c - s * s) / rho),
                        ("p", "d"): tp * 2 * c,
                        ("d", "d"): tp * 2 * rho / sig},
                       tp * (dpsi ** 2 / sig - sig * kp ** 2))
        # f = 2π (ψ_t ρ + σ sin ψ)
        HM = quad_form({("r", "d"): tp * np.ones_like(rho), ("p", "p"): -tp * sig * s},
                       tp * dpsi)
        Hg = A.T @ ((-w * sig * c)[:, None] * A)
        lam = np.sqrt(FOUR_PI / S)
        dlam = -0.5 * lam / S * dS
        Hlam = 0.75 * lam * np.outer(dS, dS) / S ** 2 - 0.5 * lam * HS / S
        HlamM = Hlam * Mh + np.outer(dlam, dM) + np.outer(dM, dlam) + lam * HM
        He = (HW - 2 * c0 * HlamM) / SIXTEEN_PI
        Ht = 3 / FOUR_PI * (HV * lam ** 3
                            + 3 * lam ** 2 * (np.outer(dV, dlam) + np.outer(dlam, dV))
                            + V * (3 * lam ** 2 * Hlam + 6 * lam * np.outer(dlam, dlam)))
        return He, Ht, Hg

    # ------------------------------------------------------------ the curve
    def curve(self, b, t, sigma=None):
        """Profile at parameter values ``t`` in the ``L = 1`` scale.

        Returns a dict with ``psi, dpsi, d2psi, d3psi`` (derivatives in ``t``), ``sigma,
        dsigma, d2sigma`` (the speed and its derivatives), ``s`` (arclength fraction),
        ``rho``, ``z``, and the scalars ``length_scale`` (``λ``: multiply lengths by it
        to get area ``4π``; it is then the meridian length) and ``closure`` (``g``).
        """
        t = np.asarray(t, dtype=float)
        kt = np.pi * np.multiply.outer(t, self.k)
        pk = np.pi * self.k
        sn, cs = np.sin(kt), np.cos(kt)
        psi = np.pi * t + sn @ b
        dpsi = np.pi + cs @ (pk * b)
        d2psi = -(sn @ (pk ** 2 * b))
        d3psi = -(cs @ (pk ** 3 * b))
        sg, dsg, d2sg, sfrac = sigma_values(sigma, t)
        sig_n = self.sigma_nodes(sigma)
        psi_n = self.pi_t + self.A @ b
        cn, sn_ = sig_n * np.cos(psi_n), sig_n * np.sin(psi_n)
        g = self.w @ cn
        xe = 2.0 * t - 1.0
        rho = npleg.legval(xe, self._I @ (self._C @ cn)) - g * _beta(t)
        z = npleg.legval(xe, self._I @ (self._C @ sn_))
        # exact poles: ρ vanishes there (t = 0 by construction, t = 1 by the blend)
        rho = np.where((t == 0.0) | (t == 1.0), 0.0, rho)
        rho_n = self.Q @ cn - g * self.beta
        S = 2 * np.pi * ((self.w * sig_n) @ rho_n)
        return {"psi": psi, "dpsi": dpsi, "d2psi": d2psi, "d3psi": d3psi, "sigma": sg,
                "dsigma": dsg, "d2sigma": d2sg, "s": sfrac, "rho": rho, "z": z,
                "length_scale": float(np.sqrt(FOUR_PI / S)), "closure": float(g)}

    def psi(self, b, t):
        """ψ at parameter values ``t``."""
        t = np.asarray(t, dtype=float)
        return np.pi * t + np.sin(np.pi * np.multiply.outer(t, self.k)) @ b


def sigma_values(sigma, t):
    """``σ(t), σ'(t), σ''(t)`` and the arclength fraction ``s(t) = ∫₀ᵗ σ`` of the speed
    ``σ = 1 + Σ_j a_j cos(jπt)`` (``sigma = (a_1, …, a_J)``; ``None``: σ ≡ 1)."""
    t = np.asarray(t, dtype=float)
    if sigma is None or len(sigma) == 0:
        one = np.ones_like(t)
        return one, 0.0 * t, 0.0 * t, t.copy()
    a = np.asarray(sigma, dtype=float)
    pj = np.pi * np.arange(1, a.size + 1)
    jt = np.multiply.outer(t, pj)
    cj, sj = np.cos(jt), np.sin(jt)
    return 1.0 + cj @ a, -(sj @ (pj * a)), -(cj @ (pj ** 2 * a)), t + sj @ (a / pj)


def parameter_of_arclength(sigma, s, tol: float = 1e-15):
    """Invert the arclength fraction ``s(t)`` (monotone; Newton from ``t = s``)."""
    s = np.asarray(s, dtype=float)
    if sigma is None or len(sigma) == 0:
        return s.copy()
    t = s.copy()
    for _ in range(60):
        sg, _, _, st = sigma_values(sigma, t)
        dt = (st - s) / sg
        t = np.clip(t - dt, 0.0, 1.0)
        if np.max(np.abs(dt)) < tol:
            break
    return t


# ---------------------------------------------------------------------- solving
@dataclass
class Solution:
    b: np.ndarray
    energy: float
    tau: float
    multipliers: np.ndarray        # KKT multipliers of (τ - τ0[, g]): ∇e = Σ μ ∇c
    kkt_residual: float            # ‖∇e - Jᵀμ‖∞ + ‖c‖∞ at the returned point
    min_reduced_eig: float         # smallest eigenvalue of the reduced Hessian (> 0: local min)
    spectral_tail: float           # max |b_k| over the top quarter of the modes / max(1, max|b|)
    iterations: int
    success: bool
    message: str
    sigma: np.ndarray | None = None  # the speed function used


def _null_space(J):
    """Orthonormal basis of the null space of the ``m × K`` Jacobian (complete QR of Jᵀ)."""
    q, _ = np.linalg.qr(J.T, mode="complete")
    return q[:, J.shape[0]:]


class _Invalid(Exception):
    """The coefficients describe no admissible curve (ρ ≤ 0 at a node, overflow...)."""


def _state(disc, b, tau0, c0, sigma, grad=True):
    try:
        with np.errstate(all="raise"):
            psi = disc.pi_t + disc.A @ b
            c = disc.sigma_nodes(sigma) * np.cos(psi)
            rho = disc.Q @ c - (disc.w @ c) * disc.beta
            if not np.all(rho > 0.0):
                raise _Invalid("rho <= 0 at a quadrature node")
            e, tau, g, de, dtau, dg = disc.evaluate(b, c0, grad=grad, sigma=sigma)
    except FloatingPointError as exc:
        raise _Invalid(str(exc)) from exc
    cval = np.array([tau - tau0]) if disc.symmetric else np.array([tau - tau0, g])
    J = None if not grad else (np.atleast_2d(dtau) if disc.symmetric else np.vstack([dtau, dg]))
    return float(e), cval, de, J


def _restore(disc, b, tau0, c0, sigma, tol=1e-14, maxiter=20):
    """Project onto the constraint set {τ = τ0, g = 0} by minimum-norm Gauss–Newton steps."""
    for _ in range(maxiter):
        e, cval, de, J = _state(disc, b, tau0, c0, sigma)
        if np.max(np.abs(cval)) < tol:
            return b, e, cval, de, J
        step = np.linalg.lstsq(J, -cval, rcond=None)[0]
        scale = 1.0
        for _ in range(8):  # halve the step while it leaves the admissible set
            try:
                _state(disc, b + scale * step, tau0, c0, sigma, grad=False)
                break
            except _Invalid:
                scale *= 0.5
        else:
            raise _Invalid("restoration step leaves the admissible set")
        b = b + scale * step
    e, cval, de, J = _state(disc, b, tau0, c0, sigma)
    if np.max(np.abs(cval)) > 1e3 * tol:
        raise _Invalid(f"restoration did not converge (|c| = {np.max(np.abs(cval)):.1e})")
    return b, e, cval, de, J


def _trust_step(eig, gr, radius):
    """Exact solution of min gᵀp + ½pᵀHp, ‖p‖ ≤ radius, from the eigendecomposition
    ``eig = (λ, U)`` of H."""
    lam, U = eig
    gp = U.T @ gr
    if lam[0] > 0:
        p = -gp / lam
        if np.linalg.norm(p) <= radius:
            return U @ p
    lo = max(0.0, -lam[0]) + 1e-14 * max(1.0, abs(lam[-1]))

    def excess(shift):
        return np.linalg.norm(gp / (lam + shift)) - radius

    if excess(lo) <= 0:  # "hard case": move along the lowest eigenvector
        p = -gp / (lam + lo)
        extra = np.sqrt(max(radius ** 2 - p @ p, 0.0))
        return U @ p + extra * U[:, 0]
    hi = lo + np.linalg.norm(gp) / radius + abs(lam[-1])
    shift = optimize.brentq(excess, lo, hi, xtol=1e-14, rtol=1e-12)
    return U @ (-gp / (lam + shift))


def solve(disc: Discretisation, tau0: float, b0, c0: float = 0.0, sigma=None,
          maxiter: int = 200, gtol: float = 1e-12, radius: float = 0.2) -> Solution:
    """Minimise ``e`` at reduced volume ``tau0`` from the guess ``b0``.

    A feasible trust-region SQP: every iterate is projected back onto the constraints
    (Gauss–Newton restoration); the step solves the trust-region subproblem of the
    quadratic model with the *reduced Hessian of the Lagrangian* (exact, analytic),
    so the method is globally robust far from the solution and converges quadratically
    near it. The multipliers are the least-squares solution of ``∇e = Jᵀμ``.
    """
    b = np.asarray(b0, dtype=float).copy()
    message = "maximum number of iterations reached"
    success = False
    mu = np.full(disc.n_constraints(), np.nan)
    kkt = np.nan
    min_eig = np.nan
    it = 0
    try:
        b, e, cval, de, J = _restore(disc, b, tau0, c0, sigma)
        for it in range(1, maxiter + 1):
            mu = np.linalg.lstsq(J.T, de, rcond=None)[0]
            kkt = float(np.max(np.abs(de - J.T @ mu)) + np.max(np.abs(cval)))
            He, Ht, Hg = disc.hessians(b, c0, sigma)
            HL = He - mu[0] * Ht - (mu[1] * Hg if not disc.symmetric else 0.0)
            Z = _null_space(J)
            Hr = Z.T @ HL @ Z
            gr = Z.T @ de
            eig = np.linalg.eigh(0.5 * (Hr + Hr.T))
            min_eig = float(eig[0][0])
            if np.max(np.abs(gr)) < gtol and min_eig > 0:
                success = True
                message = "converged"
                break
            while True:
                pr = _trust_step(eig, gr, radius)
                predicted = -(gr @ pr + 0.5 * pr @ Hr @ pr)
                try:
                    b_new, e_new, c_new, de_new, J_new = _restore(disc, b + Z @ pr, tau0, c0, sigma)
                    actual = e - e_new
                except _Invalid:
                    actual = -np.inf
                if predicted <= 4e-16 * max(1.0, abs(e)):
                    # the model predicts no decrease above round-off: accept a
                    # non-increasing step (the final Newton step), else stop
                    ok = actual > -4e-16 * max(1.0, abs(e))
                    ratio = 1.0 if ok else 0.0
                else:
                    ratio = actual / predicted
                if ratio > 0.1:
                    if ratio > 0.75 and np.linalg.norm(pr) > 0.8 * radius:
                        radius *= 2.0
                    b, e, cval, de, J = b_new, e_new, c_new, de_new, J_new
                    break
                radius *= 0.25
                if radius < 1e-14:
                    raise _Invalid("trust region collapsed")
        if not success and np.max(np.abs(gr)) < 1e3 * gtol:
            message = f"stalled at reduced gradient {np.max(np.abs(gr)):.1e}"
    except _Invalid as exc:
        message = f"failed: {exc}"
        success = False
    if success or np.isfinite(kkt):
        e, tau, g, *_ = disc.evaluate(b, c0, grad=False, sigma=sigma)
    else:
        e = tau = np.nan
    ntail = max(1, b.size // 4)
    scale = max(1.0, float(np.max(np.abs(b))))
    return Solution(b=b, energy=float(e), tau=float(tau), multipliers=np.asarray(mu),
                    kkt_residual=float(kkt), min_reduced_eig=min_eig,
                    spectral_tail=float(np.max(np.abs(b[-ntail:])) / scale), iterations=it,
                    success=success, message=message,
                    sigma=None if sigma is None else np.array(sigma, dtype=float))


# ------------------------------------------------------------- initial guesses
def fit_coefficients(disc: Discretisation, psi_of_t, samples: int = 20000) -> np.ndarray:
    """Sine coefficients ``b_k = 2 ∫₀¹ (ψ(t) - πt) sin(kπt) dt`` of a tangent-angle
    function (midpoint rule on ``samples`` points: second order for the piecewise-smooth
    guesses it is meant for, whose own coefficients decay only like ``1/k²``)."""
    t = (np.arange(samples) + 0.5) / samples
    f = psi_of_t(t) - np.pi * t
    return 2.0 / samples * (np.sin(np.pi * np.outer(disc.k, t)) @ f)


def cup_angle(inner_radius: float, rim_angle: float):
    """Tangent angle ``ψ(t)`` of a "cup" (thick-walled bowl) made of circular arcs.

    Outer sphere of radius 1 from the bottom pole up to the polar angle ``rim_angle``
    (measured from the equator), a half-torus rim of radius ``(1 - r_i)/2``, and the
    concentric inner sphere of radius ``r_i`` back down to the inner pole. ψ is piecewise
    linear in arclength; a stomatocyte-like starting guess.
    """
    r_i, th = float(inner_radius), float(rim_angle)
    a = 0.5 * (1.0 - r_i)
    l1, l2, l3 = th + np.pi / 2, np.pi * a, r_i * (th + np.pi / 2)
    L = l1 + l2 + l3

    def psi(t):
        s = np.asarray(t) * L
        return np.where(s < l1, s,
                        np.where(s < l1 + l2, l1 + (s - l1) / a,
                                 l1 + np.pi - (s - l1 - l2) / r_i))
    return psi


# ------------------------------------------------------------------ geometry
def self_intersects(rho, z) -> bool:
    """True when the open polyline ``(ρ, z)`` crosses itself or leaves ``ρ > 0`` inside.

    Candidate pairs of segments come from a k-d tree of the segment midpoints (two
    segments can only meet if their midpoints are closer than the longest segment), the
    exact test (proper crossing or touching) is applied to those: ``O(n log n)``.
    """
    from scipy.spatial import cKDTree

    rho = np.asarray(rho, float)
    z = np.asarray(z, float)
    if np.any(rho[1:-1] <= 0.0):
        return True
    p = np.stack([rho, z], axis=1)
    a, d = p[:-1], p[1:] - p[:-1]
    lengths = np.hypot(d[:, 0], d[:, 1])
    pairs = cKDTree(a + 0.5 * d).query_pairs(float(lengths.max()) * (1 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return False
    pairs = pairs[np.abs(pairs[:, 0] - pairs[:, 1]) > 1]
    i, j = pairs[:, 0], pairs[:, 1]
    r = a[j] - a[i]
    den = d[i, 0] * d[j, 1] - d[i, 1] * d[j, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = (r[:, 0] * d[j, 1] - r[:, 1] * d[j, 0]) / den
        v = (r[:, 0] * d[i, 1] - r[:, 1] * d[i, 0]) / den
    hit = (den != 0) & (u >= 0) & (u <= 1) & (v >= 0) & (v <= 1)
    return bool(np.any(hit))


# ------------------------------------------------------- Euler–Lagrange residual
def euler_lagrange_residual(disc: Discretisation, b, mu_tau: float, c0: float = 0.0,
                            sigma=None, s=None) -> dict:
    """Residuals of the continuous shape equations at a discrete solution.

    The multipliers are *not* fitted: the pressure follows from the solver's multiplier
    of the volume constraint, ``p = ∂W/∂V|_S = 12 de/dτ`` (area ``4π``), and the tension
    from the scaling identity ``-2σS + 3pV = dW/dλ = -2c0 M + 2c0² S`` (``W = ∫(H-c0)² dS``,
    ``M = ∫H dS``), so the residuals test the solution and the multipliers together.

    ``full``: the Ou-Yang–Helfrich equation for ``F = W + σS - pV``,
        ``2ΔH + (H - c0)(H² + c0 H - 4K) - σH + p = 0``;
    ``first_integral``: its axisymmetric first integral (Hamiltonian ``= 0`` for a free
    profile length, with the conjugate of ρ eliminated; second order in ψ),
        ``[(H - c0)(κ_p - κ_m - c0) + σ] sin ψ - 2 H' cos ψ - p ρ / 2 = 0``.

    Evaluated at arclength fractions ``s`` (default 400 points in ``[0.02, 0.98]``: at the
    poles the formulae are 0/0 and lose digits, the residual is continuous there) in units
    of ``R0 = 1``. Returned as max-norms relative to the largest term (``*_relative``) and
    absolute, with ``pressure`` and ``tension``.
    """
    if s is None:
        s = np.linspace(0.02, 0.98, 400)
    t = parameter_of_arclength(sigma, s)
    cv = disc.curve(b, t, sigma)
    lam = cv["length_scale"]
    sg, sg1, sg2 = cv["sigma"], cv["dsigma"], cv["d2sigma"]
    p1, p2, p3 = cv["dpsi"], cv["d2psi"], cv["d3psi"]
    F = p2 * sg - p1 * sg1
    Ft = p3 * sg - p1 * sg2
    psi = cv["psi"]
    ps = p1 / (lam * sg)
    pss = F / (lam ** 2 * sg ** 3)
    psss = (Ft * sg - 3 * F * sg1) / (lam ** 3 * sg ** 5)
    rho = lam * cv["rho"]
    c, sn = np.cos(psi), np.sin(psi)
    e, tau, *_ = disc.evaluate(b, c0, grad=False, sigma=sigma)
    sig_n = disc.sigma_nodes(sigma)
    psi_n = disc.pi_t + disc.A @ b
    cn = sig_n * np.cos(psi_n)
    rho_n = disc.Q @ cn - (disc.w @ cn) * disc.beta
    Mh = lam * 2 * np.pi * (disc.w @ ((np.pi + disc.Ad @ b) * rho_n + sig_n * np.sin(psi_n)))
    S, V = FOUR_PI, FOUR_PI / 3 * tau
    p = 12.0 * mu_tau
    tension = (3 * p * V + 2 * c0 * Mh - 2 * c0 * c0 * S) / (2 * S)
    km, kp = ps, sn / rho
    H, K = km + kp, km * kp
    dk = km - kp
    Hs = pss + c * dk / rho
    kps = c * dk / rho
    Hss = psss + (-sn * km * dk + c * (pss - kps)) / rho - c * c * dk / rho ** 2
    lap = Hss + c * Hs / rho
    terms3 = [2 * lap, (H - c0) * (H * H + c0 * H - 4 * K), -tension * H, p * np.ones_like(H)]
    terms1 = [((H - c0) * (kp - km - c0) + tension) * sn, -2 * Hs * c, -0.5 * p * rho]
    r3, r1 = sum(terms3), sum(terms1)
    n3 = np.max(sum(np.abs(x) for x in terms3))
    n1 = np.max(sum(np.abs(x) for x in terms1))
    return {"full": float(np.max(np.abs(r3))), "full_relative": float(np.max(np.abs(r3)) / n3),
            "first_integral": float(np.max(np.abs(r1))),
            "first_integral_relative": float(np.max(np.abs(r1)) / n1),
            "pressure": float(p), "tension": float(tension), "s": s, "r_full": r3,
            "r_first_integral": r1}


# ------------------------------------------------------------- reparametrisation
def transform(disc_old: Discretisation, b, sigma_old, disc_new: Discretisation, sigma_new):
    """Coefficients of the same curve in another speed function (and resolution):
    ``ψ_new(u) = ψ_old(t(u))`` with ``s_old(t) = s_new(u)``, projected on the new sine
    modes by Gauss–Legendre quadrature (``ψ_new`` is analytic: exponentially accurate)."""
    n = 4 * int(max(disc_old.k[-1], disc_new.k[-1])) + 64
    x, wx = roots_legendre(n)
    u = 0.5 * (x + 1.0)
    s_new = sigma_values(sigma_new, u)[3]
    t_old = parameter_of_arclength(sigma_old, s_new)
    f = disc_old.psi(b, t_old) - np.pi * u
    return np.sin(np.pi * np.outer(disc_new.k, u)) @ (wx * f)   # 2 ∫ = Σ wx (x-weights)


def reparametrise(disc: Discretisation, b, sigma=None, n_sigma: int = 32, ell: float = 0.5):
    """A speed function adapted to the curve, and the curve's coefficients in it.

    The new parameter equidistributes ``m = √(1 + ℓ²(κ_m² + κ_p²))`` (``ℓ`` in units of
    ``R0``): regions of high curvature (a neck) get proportionally more of ``[0, 1]``.
    ``σ = ds/du / L`` is fitted by ``n_sigma`` cosine modes (even ones only in the
    symmetric class); any smooth positive σ is a valid parametrisation, so the fit need
    not be accurate. Returns ``(b_new, sigma_new)``; ``ValueError`` if σ would not stay
    positive.
    """
    n = 8193
    t = parameter_of_arclength(sigma, np.linspace(0.0, 1.0, n))
    cv = disc.curve(b, t, sigma)
    lam = cv["length_scale"]
    km = cv["dpsi"] / (lam * cv["sigma"])
    rho = lam * cv["rho"]
    with np.errstate(divide="ignore", invalid="ignore"):
        kp = np.where(rho > 1e-12, np.sin(cv["psi"]) / rho, km)
    kp[0], kp[-1] = km[0], km[-1]
    m = np.sqrt(1.0 + ell ** 2 * (km ** 2 + kp ** 2))
    sf = np.linspace(0.0, 1.0, n)                      # arclength fraction
    U = np.concatenate([[0.0], np.cumsum(0.5 * (m[1:] + m[:-1]) * np.diff(sf))])
    total = U[-1]
    U /= total
    u = np.linspace(0.0, 1.0, n)
    sig_target = total / np.interp(u, U, m)            # ds/du / L  (mean 1)
    j = np.arange(1, n_sigma + 1)
    a = 2.0 * np.trapezoid(np.cos(np.pi * np.outer(j, u)) * sig_target, u, axis=1)
    if disc.symmetric:
        a[j % 2 == 1] = 0.0
    check = sigma_values(a, np.linspace(0, 1, 2001))[0]
    if not np.min(check) > 0.05:
        raise ValueError("the adapted speed function is not positive")
    return transform(disc, b, sigma, disc, a), a
