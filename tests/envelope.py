"""Random states across the envelope and controls within the aircraft's limits (for agreement tests)."""

import math

import numpy as np


def random_points(aircraft, n=2000, seed=6):
    """States across the envelope and controls within limits, as (13, n) and (4, n) arrays."""
    rng = np.random.default_rng(seed)
    deg = math.pi / 180
    X = np.zeros((13, n))
    X[0] = rng.uniform(25, 140, n)
    X[1] = rng.uniform(-30 * deg, 120 * deg, n)
    X[2] = rng.uniform(-40 * deg, 40 * deg, n)
    X[3:6] = rng.uniform(-4, 4, (3, n))  # |Omega*| up to ~0.9 at 25 m/s
    qq = rng.normal(size=(4, n))
    X[6:10] = qq / np.linalg.norm(qq, axis=0)
    X[10:12] = rng.uniform(-5000, 5000, (2, n))
    X[12] = rng.uniform(0, 6000, n)
    lim = aircraft.controls.limits
    U = np.vstack([rng.uniform(*lim["de"], n), rng.uniform(*lim["dr"], n), rng.uniform(*lim["da"], n),
                   rng.uniform(0, aircraft.thrust.max_N, n)])
    return X, U
