"""Direct trims of the strip model itself (SYNTHETIC Wamira-like trainer).

Steady spin (REFERENCE.md section 4, phase-2 6x6 form) and rectilinear glide, solved with
scipy on ``strip_model.body_coefficients`` with the TRUE body rates (omega = Omega k_B in
the spin), i.e. rotary part plus disturbance rates together. Stability from the
eigenvalues of a finite-difference Jacobian of a plain 6-DOF rigid body with states
(V, alpha, beta, p, q, r, theta, phi).

``python -m spin_ocp.synthetic.calibration`` prints both trims beside the targets of
Hill & Martin (1990) Table 1 and the 90 kt glide, and the sensitivity of the spin alpha.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import least_squares

from ..atmosphere import density
from ..units import FT, G0, KT, deg2rad, rad2deg
from .strip_model import StripParameters, body_coefficients

__all__ = ["isa_density", "spin_trim", "glide_trim", "rigid_body_rhs", "linearise",
           "SPIN_TARGET", "GLIDE_TARGET", "main"]


#: Table 1 of the report, FDSM(2) full trim, and the tunnel (Ref. 5) numbers.
SPIN_TARGET = {"alpha_deg": (48.0, 50.0), "omega_star": (0.28, 0.34), "V_mps": (44.0, 46.0),
               "beta_deg": (-5.0, -4.0), "Rs_m": (1.0, 1.5),
               "FDSM2": {"alpha_deg": 49.6, "omega_star": 0.341, "V_mps": 44.3,
                         "beta_deg": -5.14, "Rs_m": 1.00}}
GLIDE_TARGET = {"alpha_deg": 8.2, "gamma_deg": -6.7, "de_deg": -2.6, "dr_deg": 1.8,
                "da_deg": -1.9}


def isa_density(altitude_m: float) -> float:
    """ISA troposphere density (kg/m^3): ``spin_ocp.atmosphere.density`` (shared, not re-derived)."""
    return float(density(altitude_m))


def _mass():
    from .wamira_like import mass_properties

    return mass_properties()


def _inertia(mp):
    return np.array([[mp["Ixx_kgm2"], 0.0, -mp["Ixz_kgm2"]],
                     [0.0, mp["Iyy_kgm2"], 0.0],
                     [-mp["Ixz_kgm2"], 0.0, mp["Izz_kgm2"]]])


def _aero(params, rho, V, alpha, beta, w_body, de, dr, da):
    """Dimensional aerodynamic force and moment (body axes) at body rates w_body (rad/s)."""
    b, c, S = params.b_m, params.cbar_m, params.S_m2
    ph = w_body[0] * b / (2 * V)
    qh = w_body[1] * c / (2 * V)
    rh = w_body[2] * b / (2 * V)
    C = body_coefficients(params, alpha, beta, ph, qh, rh, de, dr, da)
    qS = 0.5 * rho * V**2 * S
    F = qS * C[:3]
    M = qS * np.array([b * C[3], c * C[4], b * C[5]])
    return F, M, C


def _kB(theta, phi):
    return np.array([-np.sin(theta), np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta)])


def _vB(V, alpha, beta):
    return V * np.array([np.cos(alpha) * np.cos(beta), np.sin(beta), np.sin(alpha) * np.cos(beta)])


def _spin_residual(x, params, de, dr, da, rho, mp, I):
    V, alpha, beta, Om, theta, phi = x
    m = mp["mass_kg"]
    k = _kB(theta, phi)
    w = Om * k
    v = _vB(V, alpha, beta)
    F, M, _ = _aero(params, rho, V, alpha, beta, w, de, dr, da)
    rf = (m * np.cross(w, v) - F - m * G0 * k) / (m * G0)
    qSb = 0.5 * rho * V**2 * params.S_m2 * params.b_m
    rm = (np.cross(w, I @ w) - M) / qSb
    return np.concatenate([rf, rm])


def rigid_body_rhs(state, params, de, dr, da, rho, mp=None):
    """Time derivative of (V, alpha, beta, p, q, r, theta, phi) for a flat-earth rigid body
    with frozen density and zero thrust (psi, position ignorable)."""
    mp = _mass() if mp is None else mp
    I = _inertia(mp)
    V, alpha, beta, p, q, r, theta, phi = state
    m = mp["mass_kg"]
    w = np.array([p, q, r])
    v = _vB(V, alpha, beta)
    F, M, _ = _aero(params, rho, V, alpha, beta, w, de, dr, da)
    vdot = F / m + G0 * _kB(theta, phi) - np.cross(w, v)
    wdot = np.linalg.solve(I, M - np.cross(w, I @ w))
    u, vv, ww = v
    Vdot = v @ vdot / V
    adot = (u * vdot[2] - ww * vdot[0]) / (u**2 + ww**2)
    bdot = (vdot[1] * V - vv * Vdot) / (V**2 * np.cos(beta))
    thdot = q * np.cos(phi) - r * np.sin(phi)
    phdot = p + np.tan(theta) * (q * np.sin(phi) + r * np.cos(phi))
    return np.array([Vdot, adot, bdot, *wdot, thdot, phdot])


def linearise(state, params, de, dr, da, rho, mp=None, rel_step=1e-6):
    """Central finite-difference Jacobian of ``rigid_body_rhs`` and its eigenvalues."""
    state = np.asarray(state, float)
    n = state.size
    J = np.empty((n, n))
    for j in range(n):
        h = rel_step * max(1.0, abs(state[j]))
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (rigid_body_rhs(state + e, params, de, dr, da, rho, mp)
                   - rigid_body_rhs(state - e, params, de, dr, da, rho, mp)) / (2 * h)
    return J, np.linalg.eigvals(J)


def _spin_guesses(params, de, dr, da, sign):
    """Generic starts: flat spins near V 45 m/s, steep ones near 80 m/s (several seeds, as
    the strip model has several modes; the unstable ones are hit less often)."""
    out = []
    seeds = [(50, 45, 0.32, 4), (45, 45, 0.32, 4), (55, 45, 0.32, 4), (40, 45, 0.32, 4),
             (60, 45, 0.32, 4), (70, 45, 0.32, 4), (25, 80, 0.32, 4), (30, 80, 0.25, 5),
             (33, 80, 0.25, 5), (36, 80, 0.25, 5)]
    for a, V, om, b in seeds:
        Om = sign * om * 2 * V / params.b_m
        out.append(np.array([V, deg2rad(a), deg2rad(-sign * b), Om,
                             deg2rad(a - 90.0), deg2rad(-sign * 2.0)]))
    return out


def spin_trim(params: StripParameters, de, dr, da, altitude_m, guess=None, sign=None,
              all_modes=False):
    """Steady spin of the strip model at fixed controls (rad) and frozen ISA density.

    Unknowns (V, alpha, beta, Omega, theta, phi), omega_B = Omega k_B; six equations
    m omega x v = F + m g k_B, omega x (I omega) = M. ``sign`` of Omega defaults to
    -sign(dr) (dr < 0 gives the starboard spin). Returns a dict (SI units, radians) for the
    best converged mode, the one closest to ``guess`` if given, or a list of all distinct
    converged modes when ``all_modes`` is true. Each dict carries residual norm, eigenvalues
    of the 8-state linearisation and a stability flag.
    """
    t0 = time.perf_counter()
    mp = _mass()
    I = _inertia(mp)
    rho = isa_density(altitude_m)
    if sign is None:
        sign = -np.sign(dr) if dr != 0 else 1.0
    starts = [np.asarray(guess, float)] if guess is not None else []
    starts += _spin_guesses(params, de, dr, da, sign)
    lo = np.array([5.0, -np.pi / 2, -np.pi / 3, -20.0, -np.pi / 2 + 1e-3, -np.pi / 2])
    hi = np.array([300.0, np.pi / 2, np.pi / 3, 20.0, np.pi / 2 - 1e-3, np.pi / 2])
    if sign > 0:
        lo[3] = 1e-3
    else:
        hi[3] = -1e-3
    modes = []
    closest = (np.inf, None)
    for x0 in starts:
        x0 = np.clip(x0, lo + 1e-6, hi - 1e-6)
        # unbounded (bounds made the trust region miss the unstable modes); the answer is
        # then checked against the physical box and the requested spin direction
        sol = least_squares(_spin_residual, x0, xtol=1e-14, ftol=1e-14,
                            gtol=1e-14, max_nfev=400,
                            args=(params, de, dr, da, rho, mp, I))
        res = float(np.linalg.norm(sol.fun))
        inside = not (np.any(sol.x < lo) or np.any(sol.x > hi))
        if inside and res < closest[0]:
            closest = (res, sol.x)
        if res > 1e-7 or not inside:
            continue
        if any(np.allclose(sol.x[:4], m["x"][:4], rtol=1e-4, atol=1e-6) for m in modes):
            continue
        modes.append({"x": sol.x, "residual": res, "nfev": sol.nfev})
    results = [_spin_result(m, params, de, dr, da, rho, mp, time.perf_counter() - t0)
               for m in modes]
    if all_modes:
        return sorted(results, key=lambda d: d["alpha_rad"])
    if not results:
        return {"success": False,
                "message": "no steady spin converged from the starts; try a guess "
                           "(V, alpha, beta, Omega, theta, phi) near the expected mode",
                "closest_x": closest[1], "closest_residual": closest[0],
                "wall_time_s": time.perf_counter() - t0}
    if guess is not None:
        scale = np.array([50.0, 1.0, 1.0, 1.0, 1.0, 1.0])
        return min(results, key=lambda d: np.linalg.norm((d["x"] - np.asarray(guess)) / scale))
    # prefer a stable mode, then the flattest
    stable = [r for r in results if r["stable"]]
    pool = stable if stable else results
    return max(pool, key=lambda d: d["alpha_rad"])


def _spin_result(m, params, de, dr, da, rho, mp, wall):
    V, alpha, beta, Om, theta, phi = m["x"]
    k = _kB(theta, phi)
    w = Om * k
    v = _vB(V, alpha, beta)
    cos_sig = np.clip(w @ v / (abs(Om) * V), -1, 1)
    sig = np.arccos(cos_sig)  # 0..pi, unsigned
    sigma = np.sign(Om) * sig
    Rs = V * np.sin(sig) / abs(Om)
    state = np.array([V, alpha, beta, *w, theta, phi])
    J, ev = linearise(state, params, de, dr, da, rho, mp)
    _, _, C = _aero(params, rho, V, alpha, beta, w, de, dr, da)
    CL = C[0] * np.sin(alpha) - C[2] * np.cos(alpha)
    CD = -(C[0] * np.cos(alpha) * np.cos(beta) + C[1] * np.sin(beta)
           + C[2] * np.sin(alpha) * np.cos(beta))
    return {
        "success": True,
        "x": m["x"],
        "V_mps": V, "alpha_rad": alpha, "beta_rad": beta, "Omega_radps": Om,
        "omega_star": Om * params.b_m / (2 * V),
        "theta_rad": theta, "phi_rad": phi, "sigma_rad": sigma, "Rs_m": Rs,
        "gamma_rad": -(np.pi / 2 - sig),
        "p_radps": w[0], "q_radps": w[1], "r_radps": w[2],
        "period_s": 2 * np.pi / abs(Om),
        "CL": CL, "CD": CD, "coefficients": C,
        "residual": m["residual"], "nfev": m["nfev"],
        "eigenvalues": ev, "jacobian": J,
        "stable": bool(np.max(ev.real) < 0.0),
        "rho_kgpm3": rho, "wall_time_s": wall,
    }


def _glide_residual(x, params, V, rho, mp):
    alpha, theta, de, da, dr, beta = x
    m = mp["mass_kg"]
    k = _kB(theta, 0.0)
    F, M, _ = _aero(params, rho, V, alpha, beta, np.zeros(3), de, dr, da)
    qSb = 0.5 * rho * V**2 * params.S_m2 * params.b_m
    return np.concatenate([(F + m * G0 * k) / (m * G0), M / qSb])


def glide_trim(params: StripParameters, V_mps, altitude_m, guess=None):
    """Zero-thrust rectilinear glide at true airspeed V_mps, wings level (phi = 0),
    p = q = r = 0. Unknowns (alpha, theta, de, da, dr, beta); all in rad."""
    t0 = time.perf_counter()
    mp = _mass()
    rho = isa_density(altitude_m)
    x0 = np.array([0.14, 0.03, -0.05, 0.0, 0.0, 0.0]) if guess is None else np.asarray(guess)
    lim = deg2rad(np.array([40.0, 60.0, 30.0, 25.0, 30.0, 20.0]))
    sol = least_squares(_glide_residual, x0, bounds=(-lim, lim), xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, args=(params, V_mps, rho, mp))
    alpha, theta, de, da, dr, beta = sol.x
    v = _vB(V_mps, alpha, beta)
    k = _kB(theta, 0.0)
    gamma = -np.arcsin(v @ k / V_mps)  # exact: climb angle from the velocity's vertical part
    _, _, C = _aero(params, rho, V_mps, alpha, beta, np.zeros(3), de, dr, da)
    CL = C[0] * np.sin(alpha) - C[2] * np.cos(alpha)
    state = np.array([V_mps, alpha, beta, 0.0, 0.0, 0.0, theta, 0.0])
    J, ev = linearise(state, params, de, dr, da, rho, mp)
    return {"success": bool(np.linalg.norm(sol.fun) < 1e-8), "alpha_rad": alpha,
            "theta_rad": theta, "gamma_rad": gamma, "de_rad": de, "da_rad": da, "dr_rad": dr,
            "beta_rad": beta, "V_mps": V_mps, "CL": CL, "coefficients": C,
            "residual": float(np.linalg.norm(sol.fun)), "eigenvalues": ev,
            "rho_kgpm3": rho, "wall_time_s": time.perf_counter() - t0}


def _fmt_spin(r):
    d = rad2deg
    return (f"alpha {d(r['alpha_rad']):6.2f} deg  Om* {r['omega_star']:.3f}  "
            f"V {r['V_mps']:5.1f} m/s  "
            f"beta {d(r['beta_rad']):6.2f} deg  Rs {r['Rs_m']:.2f} m  phi {d(r['phi_rad']):6.2f}  "
            f"theta {d(r['theta_rad']):6.2f}  period {r['period_s']:.2f} s  "
            f"r {r['r_radps']:.2f} rad/s  stable {r['stable']}  res {r['residual']:.1e}")


def sensitivity(params, names=("ct_sep_amp", "fuse_cd_lateral"), frac=0.10,
                altitude_m=10000 * FT):
    """Spin alpha for +-frac of each named parameter (d_e = d_r = -25 deg, d_a = 0)."""
    out = {}
    de = dr = deg2rad(-25.0)
    base = spin_trim(params, de, dr, 0.0, altitude_m)
    for n in names:
        row = {}
        for s in (-frac, +frac):
            p2 = params.replace(**{n: getattr(params, n) * (1 + s)})
            modes = spin_trim(p2, de, dr, 0.0, altitude_m, all_modes=True)
            if modes:
                best = min(modes, key=lambda m: abs(m["alpha_rad"] - base["alpha_rad"]))
                row[s] = (rad2deg(best["alpha_rad"]), best["stable"],
                          [round(float(rad2deg(m["alpha_rad"])), 1) for m in modes])
            else:
                row[s] = (np.nan, False, [])
        out[n] = row
    return base, out


def main():
    from .wamira_like import default_parameters

    params = default_parameters()
    alt = 10000 * FT
    de = dr = deg2rad(-25.0)
    t0 = time.perf_counter()
    modes = spin_trim(params, de, dr, 0.0, alt, all_modes=True)
    print("SYNTHETIC Wamira-like strip model (spin_ocp.synthetic), 10 000 ft ISA, "
          f"rho = {isa_density(alt):.4f} kg/m^3")
    print("Steady spin modes, de = dr = -25 deg, da = 0 (direct strip-model trim):")
    for r in modes:
        print("  " + _fmt_spin(r))
        ev = np.sort_complex(r["eigenvalues"])
        print("     eigenvalues: " + ", ".join(f"{e.real:+.3f}{e.imag:+.3f}j" for e in ev))
    t = SPIN_TARGET["FDSM2"]
    print(f"  target FDSM(2): alpha {t['alpha_deg']} Om* {t['omega_star']} V {t['V_mps']} "
          f"beta {t['beta_deg']} Rs {t['Rs_m']}; tunnel: 48 / 0.28 / 46 / -4 / 1.4")
    g = glide_trim(params, 90 * KT, alt)
    d = rad2deg
    print(f"Glide 90 kt TAS: alpha {d(g['alpha_rad']):.2f} gamma {d(g['gamma_rad']):.2f} "
          f"de {d(g['de_rad']):.2f} dr {d(g['dr_rad']):.2f} da {d(g['da_rad']):.2f} "
          f"beta {d(g['beta_rad']):.2f} deg  CL {g['CL']:.3f}  res {g['residual']:.1e}")
    print("  target: alpha 8.2 gamma -6.7 de -2.6 dr 1.8 da -1.9")
    ev = np.sort_complex(g["eigenvalues"])
    print("  glide eigenvalues: " + ", ".join(f"{e.real:+.3f}{e.imag:+.3f}j" for e in ev))
    base, sens = sensitivity(params)
    print(f"Sensitivity of the spin alpha (base {d(base['alpha_rad']):.2f} deg):")
    for n, row in sens.items():
        for s, (a, st, allm) in row.items():
            print(f"  {n} x {1 + s:.2f}: alpha {a:.2f} deg (stable {st}); all modes {allm}")
    print(f"(total {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
