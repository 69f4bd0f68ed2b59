"""Uncertain aerodynamic tables and the spin: exact sensitivities to every table node value.

``parametric``   the spin model with its table coefficients as one MX parameter vector, and the
                 linear map from node values to coefficients (padding and interpolation included).
``sensitivity``  implicit-function-theorem derivatives of each spin mode (alpha, Omega*, V, beta,
                 R_s, real part of the least-damped eigenvalue) with respect to every node value.
"""
