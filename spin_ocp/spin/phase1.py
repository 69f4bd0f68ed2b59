"""Approximate steady-spin prediction (report section 4.1, Bihrle & Barnhart 1983).

Assumptions (REFERENCE.md section 4): vertical spin axis, constant body rates, side force
neglected, helix angle small. Omega is the rate about the vertical axis and
Omega* = Omega b / (2V). The rotary-balance tables are read at Omega* itself (the
rotary-balance rate about the velocity is Omega cos(sigma); cos(sigma) > 0.995 here, and the
report reads them the same way). Only the rotary-balance coefficients enter (no damping:
the Cmq q0 term acts in the full trim, not in eqs 9-11).

The moments the spin *requires* are computed as omega x (I omega) with the body rates of eqs
13-15, which is eqs 9-11 including the Ixz brackets, exactly:

    C_req = 8 Omega*^2 / (rho S b^2 L) * (w x I w),    w = (cos a cos(s+b), sin(s+b), sin a cos(s+b))

with L = b for roll and yaw, cbar for pitch; sigma = atan(rho S b C_L / (4 m Omega*)) (eq 12).
Procedure: (1) pitch at beta = 0 -> Omega*(alpha); (2) roll along it -> beta(alpha);
(3) yaw: intersections of Cn_aero and Cn_req along the curve, each classified by the slope
rule (a starboard spin, Omega > 0, can be stable only where d(Cn_aero - Cn_req)/d alpha < 0;
reversed for a port spin). Then V from eq 7, R_s from eq 8.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from ..atmosphere import density
from ..units import DEG, G0, deg2rad, rad2deg
from .trim import BufferedFunction, pro_spin_sign

ALPHA_RANGE = (2.0 * DEG, 88.0 * DEG)  #: alpha searched (inside the tested 0-90 deg)
OMEGA_STAR_MAX = 0.6  #: |Omega*| searched (the tested range)
BETA_RANGE = (-25.0 * DEG, 25.0 * DEG)  #: beta searched in the roll balance


class CoefficientEvaluator:
    """Numpy evaluation of the rotary-balance coefficients at fixed controls, batched with ``map``.

    ``coef(beta, alpha, omega_star)`` with arrays of equal shape returns an array (..., 6) of
    (Cx, Cy, Cz, Cl, Cm, Cn). Mapped functions are built per batch size and kept on the instance;
    single points (:meth:`scalar`) go through bound buffers (``trim.BufferedFunction``).
    """

    def __init__(self, aero, de, dr, da):
        self.controls = (float(de), float(dr), float(da))
        b, a, w = ca.MX.sym("beta"), ca.MX.sym("alpha"), ca.MX.sym("om")
        at_controls = getattr(aero, "rotary_at_controls", None)  # tables: control axes contracted once
        c = at_controls(de, dr, da)(b, a, w) if at_controls else aero.rotary(de, dr, da, b, a, w)
        self.fun = ca.Function("rotary_at_controls", [b, a, w], [c])
        self._maps = {}
        self._one = BufferedFunction(self.fun)

    def __call__(self, beta, alpha, omega_star):
        beta, alpha, omega_star = np.broadcast_arrays(*(np.asarray(v, float) for v in (beta, alpha, omega_star)))
        shape, n = beta.shape, beta.size
        if n == 1:
            out = np.asarray(self.fun(float(beta.ravel()[0]), float(alpha.ravel()[0]),
                                      float(omega_star.ravel()[0])), float).reshape(1, 6)
            return out.reshape(shape + (6,))
        if n not in self._maps:
            self._maps[n] = self.fun.map(n)
        out = np.asarray(self._maps[n](beta.ravel()[None, :], alpha.ravel()[None, :],
                                       omega_star.ravel()[None, :]), float)
        return out.T.reshape(shape + (6,))

    def scalar(self, beta, alpha, omega_star):
        """One point, as a float array of 6 (a copy)."""
        return self._one(beta, alpha, omega_star)[0].copy()


def lift_drag(C, alpha, beta):
    """C_L, C_D from body-axis (Cx, Cy, Cz) (REFERENCE.md section 2); C has last axis >= 3."""
    Cx, Cy, Cz = C[..., 0], C[..., 1], C[..., 2]
    CL = Cx * np.sin(alpha) - Cz * np.cos(alpha)
    CD = -(Cx * np.cos(alpha) * np.cos(beta) + Cy * np.sin(beta) + Cz * np.sin(alpha) * np.cos(beta))
    return CL, CD


@dataclass(frozen=True)
class SpinConstants:
    """Aircraft and air constants of the phase-1 balance (SI)."""

    rho: float
    S: float
    b: float
    c: float
    m: float
    inertia: np.ndarray

    @classmethod
    def of(cls, aircraft, altitude_m):
        g, mp = aircraft.geometry, aircraft.mass
        return cls(float(density(altitude_m)), g.S_m2, g.b_m, g.cbar_m, mp.mass_kg, mp.inertia)

    def sigma(self, CL, omega_star):
        """Helix angle, eq 12 (sign of Omega*)."""
        return np.arctan(self.rho * self.S * self.b * CL / (4 * self.m * omega_star))

    def required(self, alpha, beta, omega_star, sigma):
        """(Cl, Cm, Cn) the spin requires (eqs 9-11 with Ixz), arrays (..., 3)."""
        alpha, beta, omega_star, sigma = np.broadcast_arrays(alpha, beta, omega_star, sigma)
        e = beta + sigma
        w = np.stack([np.cos(alpha) * np.cos(e), np.sin(e), np.sin(alpha) * np.cos(e)], -1)
        Iw = w @ self.inertia.T
        h = np.cross(w, Iw)
        k = 8 * omega_star ** 2 / (self.rho * self.S * self.b ** 2)
        return np.stack([k * h[..., 0] / self.b, k * h[..., 1] / self.c, k * h[..., 2] / self.b], -1)

    def required_one(self, alpha, beta, omega_star, sigma):
        """:meth:`required` at one point (floats, no array overhead): (Cl, Cm, Cn)."""
        e = beta + sigma
        w = (math.cos(alpha) * math.cos(e), math.sin(e), math.sin(alpha) * math.cos(e))
        Iw = [sum(row[j] * w[j] for j in range(3)) for row in self.inertia.tolist()]
        h = (w[1] * Iw[2] - w[2] * Iw[1], w[2] * Iw[0] - w[0] * Iw[2], w[0] * Iw[1] - w[1] * Iw[0])
        k = 8 * omega_star ** 2 / (self.rho * self.S * self.b ** 2)
        return k * h[0] / self.b, k * h[1] / self.c, k * h[2] / self.b

    def sigma_one(self, CL, omega_star):
        """:meth:`sigma` at one point (floats)."""
        return math.atan(self.rho * self.S * self.b * CL / (4 * self.m * omega_star))


@dataclass
class Phase1Point:
    """One phase-1 equilibrium (a yaw intersection), SI/rad."""

    alpha: float
    omega_star: float
    beta: float
    sigma: float
    V: float
    Rs: float
    Omega: float
    theta: float
    phi: float
    p: float
    q: float
    r: float
    yaw_slope: float  #: d(Cn_aero - Cn_req)/d alpha, per rad
    stable_candidate: bool
    CL: float
    CD: float

    def to_json(self):
        d = rad2deg
        return {"alpha_deg": d(self.alpha), "omega_star": self.omega_star, "beta_deg": d(self.beta),
                "sigma_deg": d(self.sigma), "V_mps": self.V, "Rs_m": self.Rs, "Omega_radps": self.Omega,
                "theta_deg": d(self.theta), "phi_deg": d(self.phi), "p_radps": self.p, "q_radps": self.q,
                "r_radps": self.r, "yaw_slope_per_rad": self.yaw_slope,
                "stable_candidate": self.stable_candidate, "CL": self.CL, "CD": self.CD}

    def guess(self):
        """Start (V, alpha, beta, Omega, theta, phi) of the full trim."""
        return np.array([self.V, self.alpha, self.beta, self.Omega, self.theta, self.phi])


@dataclass
class Phase1Result:
    """Curves and intersections of the phase-1 prediction (arrays over ``alpha``; NaN where no root)."""

    controls: tuple
    altitude_m: float
    sign: float
    alpha: np.ndarray
    omega_star: np.ndarray     #: pitch balance at beta = 0 (figure 7)
    beta: np.ndarray           #: roll balance along it (figure 8)
    sigma: np.ndarray
    Cn_aero: np.ndarray        #: along the curve (figure 9)
    Cn_req: np.ndarray
    points: list = field(default_factory=list)
    constants: SpinConstants | None = None

    def to_json(self):
        return [p.to_json() for p in self.points]


def _all_roots(fun_grid, xs, fun_scalar):
    """Roots of a scalar function: sign changes on a grid (values ``fun_grid``), refined by brentq."""
    roots = []
    v = fun_grid
    for i in range(len(xs) - 1):
        if not (np.isfinite(v[i]) and np.isfinite(v[i + 1])):
            continue
        if v[i] == 0.0:
            roots.append(xs[i])
        elif v[i] * v[i + 1] < 0:
            roots.append(brentq(fun_scalar, xs[i], xs[i + 1], xtol=1e-12, rtol=1e-12))
    return roots


def phase1(model_or_aircraft, u, altitude_m, sign=None, n_alpha=173, n_omega=61):
    """Phase-1 spin prediction at controls ``u`` = (de, dr, da[, thrust]) rad, altitude (m).

    ``sign`` of Omega (+1 starboard, -1 port) defaults to the rudder's pro-spin direction
    (:func:`~spin_ocp.spin.trim.pro_spin_sign`: -sign(dr); +1 at dr = 0). Returns a
    :class:`Phase1Result`; its ``points`` are the yaw intersections, each with V (eq 7), R_s
    (eq 8) and the slope-rule stability candidate. Intersections where C_D <= 0 (no real
    airspeed from eq 7, so V and Omega would be NaN) are dropped: every returned point has a
    finite V and Omega and is a usable start (``Phase1Point.guess``) of the full trim.
    """
    aircraft = getattr(model_or_aircraft, "aircraft", model_or_aircraft)
    aero = getattr(model_or_aircraft, "aero", None) or aircraft.aero
    de, dr, da = (float(v) for v in u[:3])
    if sign is None:
        sign = pro_spin_sign(dr)
    sign = float(np.sign(sign))
    k = SpinConstants.of(aircraft, altitude_m)
    ev = CoefficientEvaluator(aero, de, dr, da)
    alphas = np.linspace(*ALPHA_RANGE, n_alpha)
    oms = sign * np.linspace(0.01, OMEGA_STAR_MAX, n_omega)

    def pitch_excess(C, al, om, be=0.0):
        CL, _ = lift_drag(C, al, be)
        sig = k.sigma(CL, om)
        return C[..., 4] - k.required(al, be, om, sig)[..., 1]

    def pitch_excess_one(al, om):  # pitch_excess at one point, beta = 0 (floats)
        C = ev.scalar(0.0, al, om)
        CL = float(lift_drag(C, al, 0.0)[0])
        return C[4] - k.required_one(al, 0.0, om, k.sigma_one(CL, om))[1]

    A, W = np.meshgrid(alphas, oms, indexing="ij")
    G = pitch_excess(ev(0.0 * A, A, W), A, W)

    def om_of_alpha(al, g_row=None):
        if g_row is None:
            g_row = pitch_excess(ev(np.zeros_like(oms), np.full_like(oms, al), oms), al, oms)
        roots = _all_roots(g_row, oms, lambda w: pitch_excess_one(al, w))
        return min(roots, key=abs) if roots else np.nan

    def roll_excess(be, al, om):
        if np.ndim(be) == 0:  # one point (floats)
            C = ev.scalar(be, al, om)
            CL = float(lift_drag(C, al, be)[0])
            return C[3] - k.required_one(al, be, om, k.sigma_one(CL, om))[0]
        C = ev(be, np.full_like(be, al), np.full_like(be, om))
        CL, _ = lift_drag(C, al, be)
        sig = k.sigma(CL, om)
        return C[..., 3] - k.required(al, be, om, sig)[..., 0]

    betas = np.linspace(*BETA_RANGE, 51)

    def beta_of(al, om):
        if not np.isfinite(om):
            return np.nan
        roots = _all_roots(roll_excess(betas, al, om), betas, lambda b: roll_excess(b, al, om))
        return min(roots, key=abs) if roots else np.nan

    def yaw_terms(al, om, be):
        C = ev.scalar(be, al, om)
        CL, CD = lift_drag(C, al, be)
        sig = float(k.sigma(CL, om))
        return C, CL, CD, sig, C[5], float(k.required(al, be, om, sig)[2])

    om_curve = np.array([om_of_alpha(al, G[i]) for i, al in enumerate(alphas)])
    beta_curve = np.array([beta_of(al, om) for al, om in zip(alphas, om_curve)])
    sig_curve = np.full_like(alphas, np.nan)
    cn_a = np.full_like(alphas, np.nan)
    cn_r = np.full_like(alphas, np.nan)
    for i, (al, om, be) in enumerate(zip(alphas, om_curve, beta_curve)):
        if np.isfinite(om) and np.isfinite(be):
            _, _, _, sig_curve[i], cn_a[i], cn_r[i] = yaw_terms(al, om, be)

    def yaw_excess(al):
        om = om_of_alpha(al)
        be = beta_of(al, om)
        if not (np.isfinite(om) and np.isfinite(be)):
            return np.nan
        t = yaw_terms(al, om, be)
        return t[4] - t[5]

    diff = cn_a - cn_r
    points = []
    for i in range(len(alphas) - 1):
        if not (np.isfinite(diff[i]) and np.isfinite(diff[i + 1])) or diff[i] * diff[i + 1] > 0:
            continue
        # the curve must be continuous across the cell (no jump between pitch-root branches)
        if abs(om_curve[i + 1] - om_curve[i]) > 0.05 or abs(beta_curve[i + 1] - beta_curve[i]) > 0.1:
            continue
        try:
            al = brentq(yaw_excess, alphas[i], alphas[i + 1], xtol=1e-10)
        except ValueError:
            continue
        om = om_of_alpha(al)
        be = beta_of(al, om)
        C, CL, CD, sig, _, _ = yaw_terms(al, om, be)
        h = 1e-4
        slope = (yaw_excess(al + h) - yaw_excess(al - h)) / (2 * h)
        if not CD > 0:
            continue  # eq 7 has no real V (V, Omega would be NaN): not a spin, not a trim seed
        V = math.sqrt(2 * k.m * G0 / (k.rho * k.S * CD))
        Rs = k.rho * k.S * k.b ** 2 * CL / (8 * k.m * om ** 2)
        Om = 2 * V * om / k.b
        e = be + sig
        theta = -math.asin(math.cos(al) * math.cos(e))
        phi = math.atan2(math.sin(e), math.sin(al) * math.cos(e))
        points.append(Phase1Point(al, om, be, sig, V, Rs, Om, theta, phi,
                                  Om * math.cos(al) * math.cos(e), Om * math.sin(e),
                                  Om * math.sin(al) * math.cos(e), slope,
                                  bool(sign * slope < 0), float(CL), float(CD)))
    return Phase1Result((de, dr, da), float(altitude_m), sign, alphas, om_curve, beta_curve, sig_curve,
                        cn_a, cn_r, points, k)


def pitch_balance_curves(model_or_aircraft, u, altitude_m, alphas_deg=(30, 40, 50, 60, 70), sign=1.0,
                         n_omega=61):
    """Figure-7 data: aerodynamic Cm and the required Cm (eq 9, = -inertial term) over Omega* at several alpha (beta = 0)."""
    aircraft = getattr(model_or_aircraft, "aircraft", model_or_aircraft)
    aero = getattr(model_or_aircraft, "aero", None) or aircraft.aero
    k = SpinConstants.of(aircraft, altitude_m)
    ev = CoefficientEvaluator(aero, *u[:3])
    oms = sign * np.linspace(0.01, OMEGA_STAR_MAX, n_omega)
    out = {"omega_star": oms, "alpha_deg": list(alphas_deg), "Cm_aero": [], "Cm_required": []}
    for a in alphas_deg:
        al = deg2rad(float(a))
        C = ev(np.zeros_like(oms), np.full_like(oms, al), oms)
        CL, _ = lift_drag(C, al, 0.0)
        out["Cm_aero"].append(C[:, 4])
        out["Cm_required"].append(k.required(al, 0.0, oms, k.sigma(CL, oms))[:, 1])
    return out


def roll_balance_curves(model_or_aircraft, result: Phase1Result, alphas_deg=(30, 40, 50, 60, 70)):
    """Figure-8 data: aerodynamic Cl and the required Cl (eq 10, = -inertial term) over beta along the pitch curve."""
    aircraft = getattr(model_or_aircraft, "aircraft", model_or_aircraft)
    aero = getattr(model_or_aircraft, "aero", None) or aircraft.aero
    k = result.constants
    ev = CoefficientEvaluator(aero, *result.controls)
    betas = np.linspace(*BETA_RANGE, 51)
    out = {"beta": betas, "alpha_deg": [], "Cl_aero": [], "Cl_required": [], "omega_star": []}
    for a in alphas_deg:
        al = deg2rad(float(a))
        om = float(np.interp(al, result.alpha, result.omega_star))
        if not np.isfinite(om):
            continue
        C = ev(betas, np.full_like(betas, al), np.full_like(betas, om))
        CL, _ = lift_drag(C, al, betas)
        out["alpha_deg"].append(a)
        out["omega_star"].append(om)
        out["Cl_aero"].append(C[:, 3])
        out["Cl_required"].append(k.required(al, betas, om, k.sigma(CL, om))[:, 0])
    return out
