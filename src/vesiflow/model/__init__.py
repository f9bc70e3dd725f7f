"""Layer 3, model: ``shapes`` (initial level sets, families at a target τ; private ``_distance``),
``params`` (typed parameters with the paper's defaults), ``stepping`` (explicit and stabilised
steps, dt control; private ``_band_kernels``), ``reference`` (axisymmetric branches; private
``_axisym``). Imports the grid and numerics layers (docs/architecture.md).
"""
