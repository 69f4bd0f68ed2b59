"""Attitude and axes helpers (numpy- and CasADi-compatible where noted).

Quaternion q = (q0, q1, q2, q3), scalar first, rotating NED (north, east, down) axes into body
axes: ``C_BN(q)`` maps NED components to body components. Euler angles are the 3-2-1
sequence (psi, theta, phi): heading, pitch, bank.
"""

from __future__ import annotations

import numpy as np


def _lib(x):
    try:
        import casadi as ca

        if isinstance(x, (ca.SX, ca.MX, ca.DM)):
            return ca
    except ImportError:  # pragma: no cover
        pass
    return np


def dcm_body_from_ned(q0, q1, q2, q3):
    """Rows of C_BN (3x3 nested lists of expressions): body components = C_BN @ NED components."""
    return [
        [q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2)],
        [2 * (q1 * q2 - q0 * q3), q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3, 2 * (q2 * q3 + q0 * q1)],
        [2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3],
    ]


def euler_from_quaternion(q0, q1, q2, q3):
    """(phi, theta, psi), rad, from a unit quaternion (numpy or CasADi)."""
    lib = _lib(q0)
    phi = lib.arctan2(2 * (q0 * q1 + q2 * q3), 1 - 2 * (q1 * q1 + q2 * q2))
    s = 2 * (q0 * q2 - q3 * q1)
    theta = lib.arcsin(lib.fmin(lib.fmax(s, -1.0), 1.0))
    psi = lib.arctan2(2 * (q0 * q3 + q1 * q2), 1 - 2 * (q2 * q2 + q3 * q3))
    return phi, theta, psi


def quaternion_from_euler(phi, theta, psi):
    """Unit quaternion (q0, q1, q2, q3) from Euler angles (rad), numpy or CasADi.

    Numpy/float input gives a numpy array of 4; if any angle is a CasADi SX/MX/DM the result
    is a CasADi column ``vertcat`` of 4.
    """
    lib = next((_lib(a) for a in (phi, theta, psi) if _lib(a) is not np), np)
    cp, sp = lib.cos(phi / 2), lib.sin(phi / 2)
    ct, st = lib.cos(theta / 2), lib.sin(theta / 2)
    cs, ss = lib.cos(psi / 2), lib.sin(psi / 2)
    q = (cp * ct * cs + sp * st * ss, sp * ct * cs - cp * st * ss,
         cp * st * cs + sp * ct * ss, cp * ct * ss - sp * st * cs)
    return lib.vertcat(*q) if lib is not np else np.array(q)


def gravity_direction_body(phi, theta, lib=np):
    """k_B: the NED down unit vector in body axes, from bank and pitch."""
    return (-lib.sin(theta), lib.sin(phi) * lib.cos(theta), lib.cos(phi) * lib.cos(theta))
