"""Steady spin modes: where does the aircraft spin for given controls, and is it stable?

``phase1``        the report's approximate prediction (Bihrle-Barnhart, report eqs 7-17):
                  pitch balance -> Omega*(alpha), roll -> beta, yaw intersections + slope rule.
``trim``          the full 6-DOF steady-spin trim, the well-posed 6x6 form
                  (V, alpha, beta, Omega, theta, phi), solved by Ipopt with exact derivatives,
                  polished by Newton; ``spin_residual_function`` is the exported residual.
``modes``         every spin mode for a control setting (multi-start, deduplication) and its
                  stability from the eigenvalues of the exact Jacobian of the full dynamics.
``continuation``  pseudo-arclength continuation of the spin trim in one control, with
                  stability and bifurcation markers along the branch.
``atlas``         spin-mode atlas over a grid of control settings, through any
                  ``concurrent.futures`` executor (process pool or a Dask cluster).

Everything is SI and radians; degrees appear only in JSON keys and printed tables.
"""
