"""Uncertain aerodynamic tables and the spin.

``parametric``   the spin model with its table coefficients as one MX parameter vector, and the
                 linear map from node values to coefficients (padding and interpolation included).
``sensitivity``  implicit-function-theorem derivatives of each spin mode (alpha, Omega*, V, beta,
                 R_s, real part of the least-damped eigenvalue) with respect to every node value.
``model``        the uncertainty model file: smooth Gaussian random fields over (alpha, Omega*).
``propagation``  first-order sigma from the sensitivities and Monte Carlo re-trims on any executor.
"""
