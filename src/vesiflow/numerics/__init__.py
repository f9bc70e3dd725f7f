"""Layer 2, numerics: pure array functions and solvers, no I/O (docs/architecture.md).

``levelset`` (∇φ, n, H, G, tangential operators; eqs 3–17), ``regularization`` (ζ, δ_ε, H_ε;
eq 21, §3.1), ``integrals`` (area, volume, τ, Willmore; eqs 21, 23, 28), ``forces`` (bending
eq 27 / eq 2, elastic; §2.3, §3.1), ``transport`` (WENO5), ``filtering`` (explicit low-pass
filter), ``fluid`` (FFTW projection and implicit diffusion), ``topology``, ``mesh`` and
``closest_point`` (diagnostics of the zero set). Private: ``_stencils`` (finite differences),
the Numba kernels ``_force_kernels``, ``_weno_kernels``, ``_filter_kernels``, and ``_r2r``
(pyfftw plans and wisdom). Imports only :mod:`vesiflow.grid` and :mod:`vesiflow._checks` above it.
"""
