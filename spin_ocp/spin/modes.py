"""Every steady spin mode of a control setting, and its stability.

Search: multi-start of the full trim (``trim.SpinTrimmer``) from every phase-1 intersection and
from a grid of guesses over alpha (``START_ALPHA_DEG``: every degree from 15 to 30 deg, every 5 deg
to 85 deg) with the sign of Omega given by the
rudder's pro-spin direction (``trim.pro_spin_sign``: -sign(dr); +1 at dr = 0), optionally also the opposite sign.
Converged points (scaled residual <= 1e-9, inside the physical box) are deduplicated.

Stability: eigenvalues of the exact (CasADi) Jacobian of the *full* dynamics ``SpinModel.f``
(alpha-dot loop active, not the trim form) reduced to the 8 states (V, alpha, beta, p, q, r,
theta, phi). Why 8 and not 13: heading psi and the horizontal position are ignorable (the
equations do not depend on them), so they add only zero eigenvalues; altitude enters only
through the density, which changes over tens of seconds while the spin modes act over a
second — the trim is quasi-steady in altitude by construction (it descends), so altitude
is frozen; and the quaternion carries one redundant direction (its norm), which the
Euler angles theta, phi remove without a constraint. The Euler form is singular only at
theta = +-90 deg, which a spin with alpha < 90 deg never reaches (theta ~ alpha - 90 deg).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..frames import quaternion_from_euler
from ..units import DEG, G0, deg2rad, ft2m, rad2deg
from .phase1 import CoefficientEvaluator, SpinConstants, lift_drag, phase1
from .trim import (
    RESIDUAL_TOL,
    SpinTrimmer,
    pro_spin_sign,
    spin_axis_body,
    spin_mode_from_z,
)

DEFAULT_ALTITUDE_M = ft2m(10000.0)  #: 10 000 ft, the report's spin altitude

REDUCED_STATES = ("V", "alpha", "beta", "p", "q", "r", "theta", "phi")
#: deg: alpha of the multi-start guesses. Every degree from 15 to 30 deg: the steep post-stall modes
#: there lie close together and each is reached only from starts within about a degree of it (at
#: de = dr = -25 deg on the v2 synthetic tables, modes at 17.1 and 17.6 deg; on the v5 tables the
#: 21.0 deg mode, found from the 21 deg start alone); every 5 deg above, where the flat modes'
#: basins are wide
START_ALPHA_DEG = tuple(range(15, 30)) + tuple(range(30, 86, 5))


def reduced_dynamics(model) -> ca.Function:
    """``f8(y[8], u[4], altitude) -> ydot[8]`` and its exact Jacobian, from the full ``model.f``."""
    y, u, h = ca.MX.sym("y", 8), ca.MX.sym("u", 4), ca.MX.sym("h", 1)
    th, ph = y[6], y[7]
    x = ca.vertcat(y[0:6], quaternion_from_euler(ph, th, 0.0), 0.0, 0.0, h)
    xd = model.f(x, u)
    p, q, r = y[3], y[4], y[5]
    ydot = ca.vertcat(xd[0:6], q * ca.cos(ph) - r * ca.sin(ph),
                      p + ca.tan(th) * (q * ca.sin(ph) + r * ca.cos(ph)))
    return ca.Function("f8", [y, u, h], [ydot, ca.jacobian(ydot, y)], ["y", "u", "altitude"], ["ydot", "A"])


def eigen_summary(ev):
    """Per eigenvalue (one of each complex pair): natural frequency, damping ratio, oscillatory flag."""
    out = []
    for e in sorted(ev, key=lambda e: (e.real, -abs(e.imag))):
        if e.imag < -1e-9:
            continue
        mag = abs(e)
        osc = abs(e.imag) > 1e-9
        out.append({"re": float(e.real), "im": float(abs(e.imag)), "oscillatory": bool(osc),
                    "natural_frequency_radps": float(mag) if osc else None,
                    "damped_frequency_radps": float(abs(e.imag)) if osc else None,
                    "damping_ratio": float(-e.real / mag) if (osc and mag > 0) else None,
                    "time_constant_s": float(-1 / e.real) if (not osc and e.real != 0) else None,
                    "period_s": float(2 * math.pi / abs(e.imag)) if osc else None})
    return out


class ModeFinder:
    """CasADi objects for mode search and stability of one model (build once per process);
    ``say(message)`` hears the compile's progress when the library is compiled (default: standard error)."""

    def __init__(self, model, ipopt_options=None, compile=None, say=None):
        self.model = model
        # the exact Hessian: the multi-start search must not miss a mode near a fold (spin.trim notes)
        self.trimmer = SpinTrimmer(model, ipopt_options, compile=compile, extra=[reduced_dynamics(model)],
                                   hessian="exact", say=say)
        self.f8 = self.trimmer.functions["f8"]  # compiled with the trim's library when it is

    def _sorted_eigenvalues(self, y, u, altitude_m):
        _, A = self.f8(y, u, altitude_m)
        ev = np.linalg.eigvals(np.asarray(A, float))
        return np.array(sorted(ev, key=lambda e: (-e.real, e.imag)))

    def eigenvalues(self, z, u, altitude_m):
        """Eigenvalues of the 8-state dynamics at the spin trim z = (V, alpha, beta, Omega, theta, phi),
        sorted by decreasing real part."""
        V, al, be, Om, th, ph = (float(v) for v in z)
        w = Om * np.array(spin_axis_body(th, ph, np))
        return self._sorted_eigenvalues(np.array([V, al, be, *w, th, ph]), u, altitude_m)

    def stability(self, mode):
        """Fill ``mode.eigenvalues``, ``mode.stable``, ``mode.modes_info`` (returns the mode)."""
        y = np.array([mode.V, mode.alpha, mode.beta, mode.p, mode.q, mode.r, mode.theta, mode.phi])
        ev = mode.eigenvalues = self._sorted_eigenvalues(y, mode.u, mode.altitude_m)
        mode.stable = bool(np.max(ev.real) < 0.0)
        mode.modes_info = eigen_summary(ev)
        return mode


def _guess(consts, ev, p1, alpha, sign):
    """A start (V, alpha, beta, Omega, theta, phi) at ``alpha`` from the phase-1 curves, or generic."""
    om = float(np.interp(alpha, p1.alpha, p1.omega_star)) if p1 is not None else np.nan
    be = float(np.interp(alpha, p1.alpha, p1.beta)) if p1 is not None else np.nan
    if not np.isfinite(om) or p1.sign != sign:
        om = sign * 0.3
    if not np.isfinite(be) or p1.sign != sign:
        be = -sign * 5.0 * DEG
    C = ev.scalar(be, alpha, om)
    CL, CD = lift_drag(C, alpha, be)
    CD = max(float(CD), 0.05)
    V = math.sqrt(2 * consts.m * G0 / (consts.rho * consts.S * CD))
    V = min(max(V, 20.0), 200.0)
    Om = 2 * V * om / consts.b
    sig = float(consts.sigma(max(float(CL), 0.1), om))
    e = be + sig
    theta = -math.asin(math.cos(alpha) * math.cos(e))
    phi = math.atan2(math.sin(e), math.sin(alpha) * math.cos(e))
    return np.array([V, alpha, be, Om, theta, phi])


#: scale of z = (V, alpha, beta, Omega, theta, phi) when comparing trim points (V in 50 m/s)
Z_SCALE = np.array([50.0, 1, 1, 1, 1, 1])


def _distance(z1, z2):
    """Scaled distance(s) between trim points; ``z2`` may be an array (n, 6) of points."""
    return np.linalg.norm((np.asarray(z2) - np.asarray(z1)) / Z_SCALE, axis=-1)


def _same(z1, z2, tol=1e-5):
    """True if two trim points (or ``z1`` and any row of ``z2``) agree within ``tol`` (scaled)."""
    return bool(np.min(_distance(z1, z2)) < tol)


def find_spin_modes(model, u, altitude_m, alpha_grid_deg=None, both_signs=False, finder=None,
                    include_phase1=True, return_phase1=False, allow_outside_travel=False):
    """All spin modes at controls ``u`` = (de, dr, da[, thrust]) (rad, N) and altitude (m).

    Returns a list of :class:`~spin_ocp.spin.trim.SpinMode`, sorted by sign of Omega and alpha,
    each with residual <= 1e-9 and its eigenvalues (``stable``); with ``return_phase1`` also the
    :class:`~spin_ocp.spin.phase1.Phase1Result` of each sign searched, as ``(modes, phase1s)``.
    Controls outside the aircraft's travel, non-finite inputs and altitudes outside the
    atmosphere model raise :class:`~spin_ocp.errors.InputError` before anything is built
    (``allow_outside_travel`` admits deflections beyond the travel: :mod:`spin_ocp.validation`).
    """
    from .. import validation as check

    u, _ = check.controls(model.aircraft, u, allow_outside_travel=allow_outside_travel)
    altitude_m = check.altitude("altitude_m", altitude_m)
    finder = finder or ModeFinder(model)
    alpha_grid = deg2rad(np.asarray(START_ALPHA_DEG if alpha_grid_deg is None else alpha_grid_deg, float))
    pro = pro_spin_sign(u[1])
    signs = (pro, -pro) if both_signs else (pro,)
    consts = SpinConstants.of(model.aircraft, altitude_m)
    ev = CoefficientEvaluator(model.aero, *u[:3])
    modes, p1s = [], []
    for sign in signs:
        p1 = phase1(model, u, altitude_m, sign=sign) if include_phase1 else None
        p1s.append(p1)
        starts = [("phase1", pt.guess()) for pt in (p1.points if p1 is not None else [])]
        starts += [("grid", _guess(consts, ev, p1, a, sign)) for a in alpha_grid]
        for src, g in starts:
            z, res, iters, dt, status, inside = finder.trimmer.solve(u, altitude_m, g, sign)
            if not (res <= RESIDUAL_TOL and inside and np.all(np.isfinite(z))):
                continue
            if any(_same(z, m.z) for m in modes):
                continue
            mode = spin_mode_from_z(model, z, u, altitude_m, res, iters, dt, status)
            mode.source = src
            modes.append(finder.stability(mode))
    modes.sort(key=lambda m: (-np.sign(m.Omega), m.alpha))
    return (modes, p1s) if return_phase1 else modes


def format_modes(modes):
    """A printable table of modes."""
    head = (f"{'alpha':>7} {'Om*':>6} {'V':>6} {'beta':>6} {'Rs':>6} {'theta':>7} {'phi':>6} "
            f"{'period':>6} {'stable':>6} {'max Re':>8} {'resid':>8}")
    units = f"{'deg':>7} {'':>6} {'m/s':>6} {'deg':>6} {'m':>6} {'deg':>7} {'deg':>6} {'s':>6}"
    lines = [head, units]
    for m in modes:
        mr = max(e.real for e in m.eigenvalues) if len(m.eigenvalues) else float("nan")
        lines.append(f"{rad2deg(m.alpha):7.2f} {m.omega_star:6.3f} {m.V:6.1f} {rad2deg(m.beta):6.2f} "
                     f"{m.Rs:6.2f} {rad2deg(m.theta):7.2f} {rad2deg(m.phi):6.2f} {m.period:6.2f} "
                     f"{m.stable!s:>6} {mr:8.3f} {m.residual_norm:8.1e}")
    return "\n".join(lines)


#: Hill & Martin (1990) Table 1, de = dr = -25 deg, da = 0
TABLE1 = [
    {"source": "Ref. 5 (tunnel)", "alpha_deg": 48.0, "omega_star": 0.28, "V_mps": 46.0, "beta_deg": -4.0, "Rs_m": 1.4},
    {"source": "FDSM(1) approximate (eqs 7-17)", "alpha_deg": 47.5, "omega_star": 0.276, "V_mps": 46.0,
     "beta_deg": -3.58, "Rs_m": 1.48},
    {"source": "FDSM(2) full 6-DOF trim", "alpha_deg": 49.6, "omega_star": 0.341, "V_mps": 44.3,
     "beta_deg": -5.14, "Rs_m": 1.00},
]
TABLE1_U = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])  #: the report's Table-1 controls (de, dr, da rad, thrust N)


def is_table1_setting(aircraft, u) -> bool:
    """True when ``aircraft`` declares the report comparison (aircraft.toml [report_comparison]
    table1) and ``u`` (de, dr, da[, thrust]) are the report's Table-1 controls."""
    u = np.asarray(u, float).ravel()
    u = np.append(u, 0.0) if u.size == 3 else u
    return bool(aircraft.table1) and bool(np.allclose(u[:4], TABLE1_U, rtol=0.0, atol=1e-9))


def data_label(aircraft) -> str:
    """Short name of an aircraft's tables for table rows: 'SYNTHETIC tables' or '<title> tables'."""
    return "SYNTHETIC tables" if aircraft.synthetic else f"{aircraft.title} tables"


def table1_comparison(model, altitude_m=DEFAULT_ALTITUDE_M, modes=None, phase1s=None):
    """The report's Table 1 beside our phase-1 and full-trim spin at de = dr = -25 deg, da = 0.

    Only for an aircraft that declares it (:func:`is_table1_setting`). Our rows are the phase-1
    intersection and the full-trim mode nearest the report's alpha 49.6 deg (the flat spin);
    ``modes``, ``phase1s`` from ``find_spin_modes(..., return_phase1=True)`` at the Table-1
    controls are reused, else searched. Returns {'rows': [...], 'caveat': str, 'all_modes': [...]}
    with the caveat and the data labels from the aircraft's own files.
    """
    from ..errors import InputError

    ac = model.aircraft
    if not ac.table1:
        raise InputError(f"aircraft {ac.name} does not declare the report's Table-1 comparison "
                         "([report_comparison] table1 = true in its aircraft.toml); its modes stand on their own")
    if modes is None:
        modes, phase1s = find_spin_modes(model, TABLE1_U, altitude_m, return_phase1=True)
    target = 49.6 * DEG
    rows = [dict(r) for r in TABLE1]
    data = data_label(ac)
    pts = phase1s[0].points if phase1s and phase1s[0] is not None else []
    if pts:
        p = min(pts, key=lambda p: abs(p.alpha - target))
        rows.append({"source": f"spin_ocp phase 1 (eqs 7-17, {data})", "alpha_deg": rad2deg(p.alpha),
                     "omega_star": p.omega_star, "V_mps": p.V, "beta_deg": rad2deg(p.beta), "Rs_m": p.Rs})
    if modes:
        m = min(modes, key=lambda m: abs(m.alpha - target))
        rows.append({"source": f"spin_ocp full 6-DOF trim ({data})", "alpha_deg": rad2deg(m.alpha),
                     "omega_star": m.omega_star, "V_mps": m.V, "beta_deg": rad2deg(m.beta), "Rs_m": m.Rs,
                     "stable": m.stable})
    caveat = ac.table1_caveat or f"spin_ocp rows use: {ac.data_statement}"
    return {"rows": rows, "caveat": caveat, "data": ac.data_statement, "altitude_m": altitude_m,
            "all_modes": [m.to_json() for m in modes]}


def table1_markdown(comparison):
    """Markdown table of :func:`table1_comparison`."""
    lines = ["| source | alpha (deg) | Omega* | V (m/s) | beta (deg) | R_s (m) |", "|---|---|---|---|---|---|"]
    for r in comparison["rows"]:
        lines.append(f"| {r['source']} | {r['alpha_deg']:.1f} | {r['omega_star']:.3f} | {r['V_mps']:.1f} | "
                     f"{r['beta_deg']:.2f} | {r['Rs_m']:.2f} |")
    lines += ["", f"de = dr = -25 deg, da = 0, altitude {comparison['altitude_m']:.0f} m. "
              + comparison["caveat"], ""]
    return "\n".join(lines)
