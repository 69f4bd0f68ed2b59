"""6-DOF equations of motion in air-path form (report sections 2 and 5), one CasADi function.

State x (13), SI and radians — the public layout, also used by the generated C code:

    0 V [m/s]   1 alpha   2 beta   3 p   4 q   5 r [rad/s]   6..9 q0 q1 q2 q3 (attitude
    quaternion, scalar first, NED -> body)   10 north [m]   11 east [m]   12 altitude [m]

Control u (4): 0 de, 1 dr, 2 da [rad] (sign conventions of the report), 3 thrust [N] along body x.

Aerodynamics (report eq. 6 and section 5): the rotary-balance coefficients are read at the
rotation rate about the flight path, Omega = p_w (report eq. 18), which depends on alpha-dot,
which depends on the lift read at Omega* = Omega b / 2V. That loop is solved by fixed-point
iteration: its gain is k = (rho S b / 4 m) |dC_L/dOmega*| |tan beta| (about 1e-3), so after n
iterations the error is at most k^n / (1 - k) times the first correction; ``SpinModel`` picks
n from a bound on k (:func:`fixed_point_iterations`) and reports the residual as an output.
Only Omega* changes between iterations, so the (Cx, Cz) tables are contracted over their other
axes once and each iteration evaluates an exact 1-D B-spline in Omega*.
The disturbance rates p0 = p - Omega cos(a)cos(b), q0 = q - Omega sin(b), r0 = r - Omega sin(a)cos(b)
produce moments only, through the damping tables.
"""

from __future__ import annotations

import math
from functools import cached_property

import casadi as ca
import numpy as np

from .atmosphere import RHO0_KGPM3, density
from .errors import ConvergenceError
from .frames import dcm_body_from_ned, euler_from_quaternion, quaternion_from_euler
from .units import DEG, G0

STATE_NAMES = ("V", "alpha", "beta", "p", "q", "r", "q0", "q1", "q2", "q3", "north", "east", "altitude")
STATE_UNITS = ("mps", "rad", "rad", "radps", "radps", "radps", "", "", "", "", "m", "m", "m")
CONTROL_NAMES = ("de", "dr", "da", "thrust")
CONTROL_UNITS = ("rad", "rad", "rad", "N")
OUTPUT_NAMES = (
    "omega_star", "Omega", "omega_residual", "alpha_dot", "beta_dot",
    "phi", "theta", "psi", "gamma", "track", "nz", "ny", "nx", "qbar",
    "p_rot", "q_rot", "r_rot", "p_dist", "q_dist", "r_dist",
    "Cx", "Cy", "Cz", "Cl", "Cm", "Cn", "CL", "CD", "quat_norm", "sink_rate",
)
IX = {n: i for i, n in enumerate(STATE_NAMES)}
IU = {n: i for i, n in enumerate(CONTROL_NAMES)}
IY = {n: i for i, n in enumerate(OUTPUT_NAMES)}
QUAT_GAIN = 1.0  #: 1/s, drives |q| back to 1 (zero effect on the unit sphere)


BETA_BOUND = 45.0 * DEG  #: |beta| up to which the iteration count guarantees the tolerance
RHO_BOUND = RHO0_KGPM3  #: kg/m^3, densest air the bound allows (sea-level ISA)
SPLINE_MARGIN = 1.25  #: covers the B-spline's overshoot of dC_L/dOmega* between grid points


def alpha_dot_gain_bound(aircraft, aero, beta_max=BETA_BOUND):
    """Bound on the alpha-dot loop gain, (rho S b / 4 m) max|dC_L/dOmega*| tan(beta_max).

    ``max_lift_rate`` comes from grid differences; ``SPLINE_MARGIN`` covers the spline between them.
    """
    g, m = aircraft.geometry, aircraft.mass.mass_kg
    return (RHO_BOUND * g.S_m2 * g.b_m / (4 * m) * SPLINE_MARGIN * aero.max_lift_rate
            * math.tan(beta_max))


def fixed_point_iterations(gain_bound, tol=1e-12):
    """Iterations n with k^n / (1 - k) <= tol, k = gain_bound: the contraction's error bound
    relative to the first correction (|Omega_1 - Omega_0| = |alpha-dot sin beta|); at least 2."""
    if not 0.0 <= gain_bound < 1.0:
        raise ConvergenceError(f"alpha-dot fixed point does not contract (gain bound {gain_bound:.3g} >= 1): "
                               "check the tables' dC_L/dOmega* (max_lift_rate) and the aircraft's mass")
    if gain_bound == 0.0:
        return 2
    return max(2, math.ceil(math.log(tol * (1.0 - gain_bound)) / math.log(gain_bound)))


def body_velocity(V, cos_a, sin_a, cos_b, sin_b):
    """Body-axis velocity (u, v, w) [m/s] from the airspeed V [m/s] and the cosines and sines of alpha, beta."""
    return ca.vertcat(V * cos_a * cos_b, V * sin_b, V * sin_a * cos_b)


def attitude_dcm(qq):
    """(C, |q|^2): the NED -> body DCM of quaternion qq, which scales with |q|^2 off the unit sphere."""
    return ca.vertcat(*[ca.horzcat(*row) for row in dcm_body_from_ned(qq[0], qq[1], qq[2], qq[3])]), ca.sumsqr(qq)


def altitude_rate(x):
    """dh/dt [m/s] of state x (MX): the kinematic part of ``f`` alone, equal to its altitude row."""
    al, be = x[1], x[2]
    C, qn2 = attitude_dcm(x[6:10])
    return -(C.T @ body_velocity(x[0], ca.cos(al), ca.sin(al), ca.cos(be), ca.sin(be)) / qn2)[2]


def make_state(V, alpha, beta=0.0, p=0.0, q=0.0, r=0.0, phi=0.0, theta=0.0, psi=0.0,
               north=0.0, east=0.0, altitude=0.0):
    """State vector (numpy, SI/rad) from named quantities and Euler angles."""
    return np.concatenate([[V, alpha, beta, p, q, r], quaternion_from_euler(phi, theta, psi),
                           [north, east, altitude]])


class SpinModel:
    """The flight dynamic spin model of one aircraft: ``f(x, u) -> xdot`` and ``outputs(x, u)``.

    ``aero`` defaults to the aircraft's table model; ``gravity`` and ``aero_on`` switch terms off
    (for invariant tests). The model is immutable once built; build another to change it.
    """

    def __init__(self, aircraft, aero=None, gravity=True, aero_on=True, iterations=None,
                 density_fn=density):
        self.aircraft = aircraft
        self.aero = aero if aero is not None else aircraft.aero
        self.gravity = gravity
        self.aero_on = aero_on
        self.density_fn = density_fn
        self.gain_bound = alpha_dot_gain_bound(aircraft, self.aero) if aero_on else 0.0
        self.iterations = iterations if iterations is not None else fixed_point_iterations(self.gain_bound)

    # ----------------------------------------------------------------------------------------
    def _terms(self, x, u, alpha_dot_override=None):
        """All intermediate expressions (dict) for state x, control u (MX column vectors)."""
        ac, aero = self.aircraft, self.aero
        S, b, c = ac.geometry.S_m2, ac.geometry.b_m, ac.geometry.cbar_m
        m, inertia = ac.mass.mass_kg, ca.DM(ac.mass.inertia)
        V, al, be = x[0], x[1], x[2]
        w_b = x[3:6]
        p, q, r = x[3], x[4], x[5]
        qq = x[6:10]
        de, dr, da, thrust = u[0], u[1], u[2], u[3]
        rho = self.density_fn(x[12])
        qbar = 0.5 * rho * V ** 2
        ca_, sa, cb, sb = ca.cos(al), ca.sin(al), ca.cos(be), ca.sin(be)
        v_b = body_velocity(V, ca_, sa, cb, sb)  # one sine and cosine each, shared with the aerodynamics
        ub, vb, wb = v_b[0], v_b[1], v_b[2]
        C, qn2 = attitude_dcm(qq)
        k_b = C[:, 2] / qn2  # NED down in body axes (C scales with |q|^2 off the unit sphere)
        grav = G0 * k_b if self.gravity else ca.DM.zeros(3)
        # alpha-dot without the aerodynamic force (gravity, thrust, kinematics)
        ax_na, az_na = grav[0] + thrust / m, grav[2]
        lift_factor = qbar * S / m if self.aero_on else 0.0

        def alpha_dot_of(cxz):
            axx, azz = ax_na + lift_factor * cxz[0], az_na + lift_factor * cxz[1]
            return q + (ub * azz - wb * axx) / (V ** 2 * cb ** 2) - ca.tan(be) * (p * ca_ + r * sa)

        proj = p * ca_ * cb + q * sb + r * sa * cb  # omega . x_w
        if not self.aero_on:
            Omega = proj
            alpha_dot_est = alpha_dot_of(ca.DM.zeros(2))
        elif alpha_dot_override is not None:
            Omega = proj - alpha_dot_override * sb
            alpha_dot_est = alpha_dot_override
        else:
            if hasattr(aero, "rotary_xz_in_omega"):  # tables: contract all axes but Omega* once
                cxz_of = aero.rotary_xz_in_omega(de, dr, da, be, al)
            else:
                def cxz_of(om):
                    return aero.rotary_xz(de, dr, da, be, al, om)
            Omega = proj
            for _ in range(self.iterations):
                alpha_dot_est = alpha_dot_of(cxz_of(Omega * b / (2 * V)))
                Omega = proj - alpha_dot_est * sb
        om_star = Omega * b / (2 * V)
        xw = ca.vertcat(ca_ * cb, sb, sa * cb)
        w_rot = Omega * xw
        w_dist = w_b - w_rot
        if self.aero_on:
            c_rb = aero.rotary(de, dr, da, be, al, om_star)
            dist_hat = ca.vertcat(w_dist[0] * b, w_dist[1] * c, w_dist[2] * b) / (2 * V)
            dmom = aero.damping(al, om_star) @ dist_hat
            coef = c_rb + ca.vertcat(0, 0, 0, dmom)
        else:
            coef = ca.DM.zeros(6)
        # the damping tables give moments only: the force reads the rotary coefficients alone,
        # so a function of the force (the load factor) does not carry the damping tables
        aero_force = qbar * S * (c_rb[0:3] if self.aero_on else coef[0:3])
        force = aero_force + ca.vertcat(thrust, 0, 0)
        moment = qbar * S * ca.vertcat(b * coef[3], c * coef[4], b * coef[5])
        accel = force / m + grav
        v_dot_b = accel - ca.cross(w_b, v_b)
        V_dot = ca.dot(v_b, v_dot_b) / V
        alpha_dot = (ub * v_dot_b[2] - wb * v_dot_b[0]) / (ub ** 2 + wb ** 2)
        beta_dot = (V * v_dot_b[1] - vb * V_dot) / (V ** 2 * cb)
        w_dot = ca.solve(inertia, moment - ca.cross(w_b, inertia @ w_b))
        Omat = ca.vertcat(ca.horzcat(0, -p, -q, -r), ca.horzcat(p, 0, r, -q),
                          ca.horzcat(q, -r, 0, p), ca.horzcat(r, q, -p, 0))
        q_dot = 0.5 * Omat @ qq + QUAT_GAIN * (1 - qn2) * qq
        v_ned = C.T @ v_b / qn2
        xdot = ca.vertcat(V_dot, alpha_dot, beta_dot, w_dot, q_dot, v_ned[0], v_ned[1], -v_ned[2])
        aero_acc = aero_force / m  # aerodynamic specific force, body
        residual = Omega - (proj - alpha_dot * sb)
        phi, theta, psi = euler_from_quaternion(qq[0], qq[1], qq[2], qq[3])
        CL = coef[0] * sa - coef[2] * ca_
        CD = -(coef[0] * ca_ * cb + coef[1] * sb + coef[2] * sa * cb)
        outputs = [om_star, Omega, residual, alpha_dot, beta_dot, phi, theta, psi,
                   ca.asin(ca.fmin(ca.fmax(-v_ned[2] / V, -1), 1)), ca.atan2(v_ned[1], v_ned[0]),
                   -aero_acc[2] / G0, aero_acc[1] / G0, (force[0]) / (m * G0), qbar,
                   w_rot[0], w_rot[1], w_rot[2], w_dist[0], w_dist[1], w_dist[2],
                   coef[0], coef[1], coef[2], coef[3], coef[4], coef[5], CL, CD, ca.sqrt(qn2), v_ned[2]]
        return {"xdot": xdot, "outputs": ca.vertcat(*outputs), "force": force, "aero_force": aero_force,
                "moment": moment,
                "coef": coef, "Omega": Omega, "alpha_dot_est": alpha_dot_est}

    # ----------------------------------------------------------------------------------------
    @cached_property
    def f(self) -> ca.Function:
        """xdot = f(x, u), a CasADi Function with inputs 'x', 'u' and output 'xdot'."""
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        return ca.Function("f", [x, u], [self._terms(x, u)["xdot"]], ["x", "u"], ["xdot"])

    @cached_property
    def f_load(self) -> ca.Function:
        """(xdot, nz) = f_load(x, u): ``f`` and the load factor (the aerodynamic specific force
        along body -z over g0; the ``nz`` of ``outputs``) from one graph, outputs 'xdot', 'nz'."""
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        t = self._terms(x, u)
        nz = -t["aero_force"][2] / (self.aircraft.mass.mass_kg * G0)
        return ca.Function("f_load", [x, u], [t["xdot"], nz], ["x", "u"], ["xdot", "nz"])

    @cached_property
    def outputs(self) -> ca.Function:
        """y = outputs(x, u): the quantities of ``OUTPUT_NAMES`` (SI, rad), output 'y'."""
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        return ca.Function("outputs", [x, u], [self._terms(x, u)["outputs"]], ["x", "u"], ["y"])

    @cached_property
    def forces_moments(self) -> ca.Function:
        """(force [N], moment [N m]) in body axes at (x, u), including thrust, excluding gravity."""
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        t = self._terms(x, u)
        return ca.Function("forces_moments", [x, u], [t["force"], t["moment"]], ["x", "u"], ["F", "M"])

    @cached_property
    def aero_force(self) -> ca.Function:
        """Aerodynamic force [N] in body axes at (x, u): no thrust, no gravity, no damping tables."""
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        return ca.Function("aero_force", [x, u], [self._terms(x, u)["aero_force"]], ["x", "u"], ["F"])

    def output_dict(self, x, u):
        """Outputs at one numeric (x, u) as a dict name -> float."""
        y = np.asarray(self.outputs(x, u), float).ravel()
        return dict(zip(OUTPUT_NAMES, y))

    def steady_f(self):
        """xdot with alpha-dot fixed to 0 in the aerodynamics (trim form): Function (x, u) -> xdot."""
        return self._steady_f

    @cached_property
    def _steady_f(self) -> ca.Function:
        x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
        return ca.Function("f_steady", [x, u], [self._terms(x, u, alpha_dot_override=0.0)["xdot"]],
                           ["x", "u"], ["xdot"])

    def mirror_state(self, x):
        """Mirror image of a state in the aircraft's plane of symmetry (numpy)."""
        x = np.array(x, float)
        phi, theta, psi = euler_from_quaternion(*x[6:10])
        y = x.copy()
        y[[2, 3, 5]] *= -1
        y[6:10] = quaternion_from_euler(-phi, theta, -psi)
        y[11] *= -1
        return y

    @staticmethod
    def mirror_control(u):
        """Mirror image of a control vector: rudder and aileron change sign."""
        u = np.array(u, float)
        u[[1, 2]] *= -1
        return u
