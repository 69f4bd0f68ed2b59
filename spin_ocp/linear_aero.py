"""A simple analytic aerodynamic model, exactly expressible in JSBSim (for the cross-check).

Body-axis coefficients (forces positive forward, starboard, down; REFERENCE.md section 2),
functions of alpha, beta, the controls and the BODY rates only:

    Cx = Cx0 + Cx_a a + Cx_a2 a^2
    Cy = Cy_b b + Cy_dr dr
    Cz = Cz0 + Cz_sc sin(a) cos(a) + Cz_s2 sin(a)^2
    Cl = Cl_b b + Cl_da da          + Clp p^        p^ = p b/2V
    Cm = Cm0 + Cm_a a + Cm_de de    + Cmq q^        q^ = q cbar/2V
    Cn = Cn_b b + Cn_dr dr          + Cnr r^        r^ = r b/2V

(here a = alpha, b = beta). The forces do not depend on the rates.

How this fits spin_ocp's rotary / disturbance split
---------------------------------------------------
:class:`~spin_ocp.dynamics.SpinModel` splits the body rate into a rotary part Omega x_w
(x_w = (cos a cos b, sin b, sin a cos b), the velocity direction in body axes) and a
disturbance part w0 = w - Omega x_w, and forms

    C = rotary(de, dr, da, b, a, Omega*) + [0, 0, 0, D(a, Omega*) @ w0^]

with w0^ = (p0 b/2V, q0 cbar/2V, r0 b/2V) and Omega* = Omega b/2V. Choose D = diag(Clp, Cmq, Cnr)
and let ``rotary`` contain the static terms plus D applied to the scaled rotary rate,

    p^_rot = Omega cos a cos b  b/2V = Omega* cos a cos b
    q^_rot = Omega sin b     cbar/2V = Omega* sin b (cbar / b)
    r^_rot = Omega sin a cos b  b/2V = Omega* sin a cos b

Then, since the scaling diag(b, cbar, b)/2V is linear,

    D @ w0^ + D @ w_rot^ = D @ (w - Omega x_w)^ + D @ (Omega x_w)^ = D @ w^

for ANY Omega: the total is exactly "damping x body rates", whatever value the alpha-dot
fixed point gives for Omega. Because the forces (in particular Cx, Cz, hence C_L) do not
depend on Omega*, ``max_lift_rate`` is 0 and the fixed point is exact after its first pass.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import casadi as ca

# Default coefficients: plausible orders of magnitude for a light trainer (not fitted to anything).
DEFAULTS = dict(
    Cx0=-0.03, Cx_a=0.30, Cx_a2=-0.90,
    Cy_b=-0.50, Cy_dr=-0.12,
    Cz0=-0.25, Cz_sc=-4.6, Cz_s2=-0.6,
    Cl_b=-0.08, Cl_da=-0.15, Clp=-0.45,
    Cm0=0.04, Cm_a=-0.70, Cm_de=-1.1, Cmq=-12.0,
    Cn_b=0.07, Cn_dr=-0.07, Cnr=-0.15,
)


@dataclass(frozen=True)
class LinearCoefficients:
    """The coefficients of :class:`LinearAero` (per rad; no unit)."""

    Cx0: float = DEFAULTS["Cx0"]
    Cx_a: float = DEFAULTS["Cx_a"]
    Cx_a2: float = DEFAULTS["Cx_a2"]
    Cy_b: float = DEFAULTS["Cy_b"]
    Cy_dr: float = DEFAULTS["Cy_dr"]
    Cz0: float = DEFAULTS["Cz0"]
    Cz_sc: float = DEFAULTS["Cz_sc"]
    Cz_s2: float = DEFAULTS["Cz_s2"]
    Cl_b: float = DEFAULTS["Cl_b"]
    Cl_da: float = DEFAULTS["Cl_da"]
    Clp: float = DEFAULTS["Clp"]
    Cm0: float = DEFAULTS["Cm0"]
    Cm_a: float = DEFAULTS["Cm_a"]
    Cm_de: float = DEFAULTS["Cm_de"]
    Cmq: float = DEFAULTS["Cmq"]
    Cn_b: float = DEFAULTS["Cn_b"]
    Cn_dr: float = DEFAULTS["Cn_dr"]
    Cnr: float = DEFAULTS["Cnr"]


class LinearAero:
    """Analytic aero model with the :class:`~spin_ocp.aero.TableAero` interface (CasADi expressions).

    ``b`` and ``cbar`` (m) are the reference span and chord (needed for the rotary part of the
    damping, see the module docstring); ``coefficients`` a :class:`LinearCoefficients` or a dict.
    """

    def __init__(self, b, cbar, coefficients=None, **overrides):
        if coefficients is None:
            coefficients = LinearCoefficients()
        elif isinstance(coefficients, dict):
            coefficients = LinearCoefficients(**coefficients)
        if overrides:
            coefficients = LinearCoefficients(**{**asdict(coefficients), **overrides})
        self.k = coefficients
        self.b = float(b)
        self.cbar = float(cbar)

    @classmethod
    def for_aircraft(cls, aircraft, coefficients=None, **overrides):
        """LinearAero with the reference geometry of ``aircraft``."""
        g = aircraft.geometry
        return cls(g.b_m, g.cbar_m, coefficients, **overrides)

    @property
    def max_lift_rate(self):
        """|dC_L/dOmega*| of this model: 0 (the forces do not depend on the rates)."""
        return 0.0

    # -- static (rate-free) parts ---------------------------------------------------------
    def forces(self, de, dr, da, beta, alpha):
        """(Cx, Cy, Cz), 3x1."""
        k = self.k
        sa, ca_ = ca.sin(alpha), ca.cos(alpha)
        Cx = k.Cx0 + k.Cx_a * alpha + k.Cx_a2 * alpha ** 2
        Cy = k.Cy_b * beta + k.Cy_dr * dr
        Cz = k.Cz0 + k.Cz_sc * sa * ca_ + k.Cz_s2 * sa ** 2
        return ca.vertcat(Cx, Cy, Cz)

    def static_moments(self, de, dr, da, beta, alpha):
        """(Cl, Cm, Cn) without the rate terms, 3x1."""
        k = self.k
        return ca.vertcat(k.Cl_b * beta + k.Cl_da * da,
                          k.Cm0 + k.Cm_a * alpha + k.Cm_de * de,
                          k.Cn_b * beta + k.Cn_dr * dr)

    # -- the interface used by SpinModel ----------------------------------------------------
    def rotary(self, de, dr, da, beta, alpha, omega_star):
        """(Cx, Cy, Cz, Cl, Cm, Cn) at rotation Omega* about the velocity, 6x1 (see module doc)."""
        k = self.k
        ca_, sa, cb, sb = ca.cos(alpha), ca.sin(alpha), ca.cos(beta), ca.sin(beta)
        rot_hat = ca.vertcat(omega_star * ca_ * cb, omega_star * sb * self.cbar / self.b,
                             omega_star * sa * cb)
        mom = self.static_moments(de, dr, da, beta, alpha) + ca.vertcat(k.Clp, k.Cmq, k.Cnr) * rot_hat
        return ca.vertcat(self.forces(de, dr, da, beta, alpha), mom)

    def rotary_xz(self, de, dr, da, beta, alpha, omega_star):
        """(Cx, Cz) of :meth:`rotary`, 2x1 (independent of Omega*)."""
        f = self.forces(de, dr, da, beta, alpha)
        return ca.vertcat(f[0], f[2])

    def damping(self, alpha, omega_star):
        """diag(Clp, Cmq, Cnr), 3x3 (constant)."""
        k = self.k
        return ca.DM(ca.diag(ca.DM([k.Clp, k.Cmq, k.Cnr])))

    # -- reference form, for tests ---------------------------------------------------------
    def body_rate_coefficients(self, de, dr, da, beta, alpha, p_hat, q_hat, r_hat):
        """The same six coefficients written directly with body rates (p^, q^, r^), 6x1."""
        k = self.k
        mom = self.static_moments(de, dr, da, beta, alpha) + ca.vertcat(k.Clp * p_hat, k.Cmq * q_hat,
                                                                         k.Cnr * r_hat)
        return ca.vertcat(self.forces(de, dr, da, beta, alpha), mom)
