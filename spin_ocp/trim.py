"""Steady rectilinear trim (report section 4.2) as an Ipopt NLP with exact derivatives.

Given the TRUE airspeed V, the altitude and the thrust, with wings level (phi = 0, psi = 0) and
p = q = r = 0, the six unknowns z = (alpha, beta, theta, de, dr, da) solve the six equations

    V_dot = alpha_dot = beta_dot = p_dot = q_dot = r_dot = 0

of the steady form of the model (:meth:`SpinModel.steady_f`, alpha-dot set to 0 inside the
aerodynamics, which is exact at a trim). The flight-path angle is an output of the model
(at phi = 0, sin(gamma) = cos(beta) sin(theta - alpha)).

Method: a square NLP, feasibility problem ``min 0 s.t. residual(z) = 0`` inside bounds (the
aircraft's control limits; alpha in ALPHA_BOUNDS, |beta| <= BETA_MAX, |theta| <= THETA_MAX),
solved by Ipopt with the exact Hessian (CasADi algorithmic differentiation through the
B-spline tables). Ipopt then takes Newton steps and reaches residuals near machine precision.
If it fails, a second NLP ``min ||residual / scale||^2`` inside the same bounds gives the
closest point found, and :class:`~spin_ocp.errors.TrimError` carries it (``.closest``), with
its residuals and the controls or angles sitting on a bound. The solution is never clamped
silently: the only clipping is of the *initial guess*, which is moved into the bounds before
Ipopt starts (harmless: Ipopt needs a starting point inside them, and the answer is judged by its
residuals alone).

The altitude must be at or below the top of the atmosphere model
(:data:`spin_ocp.atmosphere.H_MAX_M`, 11 000 m); above it :class:`~spin_ocp.errors.InputError` is raised.

The residual norm reported is the 2-norm of (V_dot [m/s^2], alpha_dot, beta_dot [rad/s],
p_dot, q_dot, r_dot [rad/s^2]) in SI units; a trim is accepted when it is <= RESIDUAL_TOL.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .compiled import build_nlpsol, compile_mode
from .errors import TrimError
from .units import DEG, FT, G0, KT

RESIDUAL_TOL = 1e-9  #: accepted 2-norm of the six trim residuals (SI)
ALPHA_BOUNDS = (-10 * DEG, 45 * DEG)  #: searched angle of attack, rad
BETA_MAX = 20 * DEG  #: searched |sideslip|, rad
THETA_MAX = 80 * DEG  #: searched |pitch attitude|, rad
UNKNOWNS = ("alpha", "beta", "theta", "de", "dr", "da")
RESIDUAL_NAMES = ("V_dot", "alpha_dot", "beta_dot", "p_dot", "q_dot", "r_dot")


@dataclass(frozen=True)
class RectilinearTrim:
    """A steady rectilinear trim: state, control, angles (rad) and how it was found."""

    x: np.ndarray  #: 13-state (north = east = 0, psi = 0)
    u: np.ndarray  #: (de, dr, da, thrust)
    V: float
    altitude: float
    thrust: float
    alpha: float
    beta: float
    theta: float
    gamma: float
    de: float
    dr: float
    da: float
    residual_norm: float
    residuals: tuple
    solver_status: str
    success: bool
    iterations: int
    solve_time_s: float
    aircraft_label: str = ""
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        """JSON-friendly summary with unit-suffixed keys (degrees, knots, feet at the edge)."""
        return {
            "alpha_deg": self.alpha / DEG, "gamma_deg": self.gamma / DEG,
            "de_deg": self.de / DEG, "dr_deg": self.dr / DEG, "da_deg": self.da / DEG,
            "beta_deg": self.beta / DEG, "theta_deg": self.theta / DEG,
            "V_mps": self.V, "speed_kt": self.V / KT, "speed_is": "true airspeed",
            "altitude_m": self.altitude, "altitude_ft": self.altitude / FT,
            "thrust_N": self.thrust, "residual_norm": self.residual_norm,
            "residuals_SI": dict(zip(RESIDUAL_NAMES, self.residuals)),
            "solver_status": self.solver_status, "success": self.success,
            "iterations": self.iterations, "solve_time_s": self.solve_time_s,
            "on_bounds": list(self.extra.get("on_bounds", [])),
            "aircraft": self.aircraft_label,
        }


def _trim_functions(model):
    """(residual, state, control) Functions of (z, p), p = (V, altitude, thrust): one set per model."""
    z, p = ca.MX.sym("z", 6), ca.MX.sym("p", 3)
    al, be, th, de, dr, da = (z[i] for i in range(6))
    quat = ca.vertcat(ca.cos(th / 2), 0, ca.sin(th / 2), 0)  # phi = psi = 0
    x = ca.vertcat(p[0], al, be, 0, 0, 0, quat, 0, 0, p[1])
    u = ca.vertcat(de, dr, da, p[2])
    res = model.steady_f()(x, u)[0:6]
    return (ca.Function("trim_residual", [z, p], [res]), ca.Function("trim_x", [z, p], [x]),
            ca.Function("trim_u", [z, p], [u]))


class RectilinearTrimmer:
    """CasADi objects of the rectilinear trim of one model, built once and reused for every
    (V, altitude, thrust), which are NLP parameters: one (compiled) solver serves all trims."""

    def __init__(self, model, print_level=0, compile=None):
        self.model, self.compile = model, compile
        self.residual, self.x_f, self.u_f = _trim_functions(model)
        self.z, self.p = ca.MX.sym("z", 6), ca.MX.sym("p", 3)
        self.opts = {"print_time": False, "ipopt": {"print_level": print_level, "sb": "yes", "tol": 1e-14,
                                                     "constr_viol_tol": 1e-13, "max_iter": 200,
                                                     "hessian_approximation": "exact"}}
        self.build = build_nlpsol("rect_trim", {"x": self.z, "p": self.p, "f": 0,
                                                "g": self.residual(self.z, self.p)}, self.opts, compile=compile,
                                  auto_compiles=False)
        self.solver = self.build.solver
        self._ls = None

    @property
    def least_squares(self):
        """min ||residual / scale||^2 inside the bounds (built on first failure only)."""
        if self._ls is None:
            scale = ca.vertcat(1.0 / self.p[0], 1, 1, 1, 1, 1)
            self._ls = build_nlpsol("rect_trim_ls", {"x": self.z, "p": self.p,
                                                     "f": ca.sumsqr(scale * self.residual(self.z, self.p))},
                                    self.opts, compile=self.compile, auto_compiles=False).solver
        return self._ls


def rectilinear_trimmer(model, print_level=0, compile=None) -> RectilinearTrimmer:
    """The model's :class:`RectilinearTrimmer` for these settings (built on first use, kept on the model)."""
    store = model.__dict__.setdefault("_rectilinear_trimmers", {})
    key = (int(print_level), compile_mode(compile))
    if key not in store:
        store[key] = RectilinearTrimmer(model, print_level, key[1])
    return store[key]


def _bounds(aircraft):
    lim = aircraft.controls.limits
    lo = [ALPHA_BOUNDS[0], -BETA_MAX, -THETA_MAX, lim["de"][0], lim["dr"][0], lim["da"][0]]
    hi = [ALPHA_BOUNDS[1], BETA_MAX, THETA_MAX, lim["de"][1], lim["dr"][1], lim["da"][1]]
    return np.array(lo), np.array(hi)


def _alpha_guess(model, V, altitude):
    """Smallest alpha (zero controls, level) whose C_L holds the weight; else that of max C_L."""
    from .atmosphere import density

    ac = model.aircraft
    need = ac.mass.mass_kg * G0 / (0.5 * density(altitude) * V ** 2 * ac.geometry.S_m2)
    alphas = np.linspace(-5, 30, 71) * DEG
    a = ca.MX.sym("a")
    c = model.aero.rotary(0, 0, 0, 0, a, 0)
    cl = ca.Function("cl", [a], [c[0] * ca.sin(a) - c[2] * ca.cos(a)]).map(len(alphas))
    CL = np.asarray(cl(alphas.reshape(1, -1)), float).ravel()
    above = np.nonzero(CL >= need)[0]
    return float(alphas[above[0]] if above.size else alphas[int(np.argmax(CL))])


def rectilinear_trim(model, V, altitude, thrust=0.0, guess=None, print_level=0, compile=None) -> RectilinearTrim:
    """Trim ``model`` (a :class:`~spin_ocp.dynamics.SpinModel`) in steady rectilinear flight.

    V [m/s] TRUE airspeed, altitude [m], thrust [N] (in [0, aircraft max]). ``guess`` is an
    optional 6-vector (alpha, beta, theta, de, dr, da) in rad; it (or the default guess) is
    clipped into the bounds before the solve -- only the starting point, never the answer.
    Raises :class:`TrimError` with ``.closest`` (a :class:`RectilinearTrim` with success False)
    when no trim exists inside the bounds (below the stall speed, or controls saturated), and
    :class:`~spin_ocp.errors.InputError` for a speed, altitude or thrust outside its range
    (:mod:`spin_ocp.validation`), before anything is built.
    ``compile``: "auto", True or False, see :func:`spin_ocp.compiled.build_nlpsol` (the solver is
    built once per model and setting, with V, altitude and thrust as its parameters).
    """
    from . import validation as check

    ac = model.aircraft
    V = check.airspeed("V", V)
    altitude = check.altitude("altitude", altitude)
    thrust = check.thrust(ac, "thrust", thrust)
    trimmer = rectilinear_trimmer(model, print_level, compile)
    pv = np.array([V, altitude, thrust], float)

    def res_f(zz):
        return trimmer.residual(zz, pv)

    def x_f(zz):
        return trimmer.x_f(zz, pv)

    def u_f(zz):
        return trimmer.u_f(zz, pv)
    lbz, ubz = _bounds(ac)
    if guess is None:
        a0 = _alpha_guess(model, V, altitude)
        guess = np.array([a0, 0, a0 - 0.05, 0, 0, 0])
    z0 = np.clip(np.asarray(guess, float), lbz, ubz)  # starting point only (see the module notes)

    t0 = time.perf_counter()
    solver = trimmer.solver
    sol = solver(x0=z0, p=pv, lbx=lbz, ubx=ubz, lbg=0, ubg=0)
    stats = solver.stats()
    zs = np.asarray(sol["x"], float).ravel()
    res = np.asarray(res_f(zs), float).ravel()
    norm = float(np.linalg.norm(res))
    status, iters = str(stats["return_status"]), int(stats["iter_count"])
    ok = norm <= RESIDUAL_TOL and all(np.isfinite(res))
    if not ok:
        # closest point: least squares on scaled residuals inside the same bounds
        ls = trimmer.least_squares
        sol2 = ls(x0=z0, p=pv, lbx=lbz, ubx=ubz)
        z2 = np.asarray(sol2["x"], float).ravel()
        res2 = np.asarray(res_f(z2), float).ravel()
        if np.linalg.norm(res2) < norm or not np.isfinite(norm):
            zs, res, norm = z2, res2, float(np.linalg.norm(res2))
            status, iters = f"{status}; least squares: {ls.stats()['return_status']}", \
                iters + int(ls.stats()["iter_count"])
    wall = time.perf_counter() - t0
    result = _make_result(model, V, altitude, thrust, zs, res, norm, status, norm <= RESIDUAL_TOL,
                          iters, wall, x_f, u_f, lbz, ubz)
    if norm > RESIDUAL_TOL:
        sat = result.extra["on_bounds"]
        raise TrimError(
            f"no rectilinear trim of {ac.name} at V = {V:.4g} m/s ({V / KT:.4g} kt TAS), altitude "
            f"{altitude:.5g} m, thrust {thrust:.4g} N: residual norm {norm:.3g} > {RESIDUAL_TOL:g} "
            f"(Ipopt: {status}); closest point alpha {result.alpha / DEG:.3g} deg, de "
            f"{result.de / DEG:.3g} deg, on bounds: {sat or 'none'}, residuals "
            f"{ {n: float(f'{r:.3g}') for n, r in zip(RESIDUAL_NAMES, res)} }. The speed may be below the stall speed "
            "or the controls saturated: try a higher speed, more thrust, or a different guess",
            closest=result)
    return result


def _make_result(model, V, altitude, thrust, zs, res, norm, status, success, iters, wall, x_f, u_f,
                 lbz, ubz):
    x = np.asarray(x_f(zs), float).ravel()
    u = np.asarray(u_f(zs), float).ravel()
    y = model.output_dict(x, u)
    tol = 1e-6 * np.maximum(1.0, np.abs(ubz - lbz))
    on_bounds = [f"{n} at {'lower' if abs(v - lo) <= t else 'upper'} bound {(lo if abs(v - lo) <= t else hi) / DEG:.3g} deg"
                 for n, v, lo, hi, t in zip(UNKNOWNS, zs, lbz, ubz, tol)
                 if abs(v - lo) <= t or abs(v - hi) <= t]
    gamma = float(y["gamma"])
    # consistency of the model's output with the phi = 0 formula of the report
    gamma_formula = math.asin(math.cos(zs[1]) * math.sin(zs[2] - zs[0]))
    return RectilinearTrim(
        x=x, u=u, V=float(V), altitude=float(altitude), thrust=float(thrust),
        alpha=float(zs[0]), beta=float(zs[1]), theta=float(zs[2]), gamma=gamma,
        de=float(zs[3]), dr=float(zs[4]), da=float(zs[5]), residual_norm=float(norm),
        residuals=tuple(float(r) for r in res), solver_status=status, success=bool(success),
        iterations=int(iters), solve_time_s=float(wall), aircraft_label=model.aircraft.label,
        extra={"on_bounds": on_bounds, "gamma_formula_rad": gamma_formula,
               "CL": float(y["CL"]), "CD": float(y["CD"])})
