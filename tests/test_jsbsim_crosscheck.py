"""Independent cross-check of SpinModel's 6-DOF core against JSBSim (pip package ``jsbsim``).

The same aircraft (wamira_like mass, inertia, geometry; Ixz = 800 kg m^2 in the spin case) with
the same analytic aerodynamics (:class:`spin_ocp.linear_aero.LinearAero`, written as JSBSim
<function>s by tests/jsbsim_model/jsbsim_linear.py) is flown for 10 s by JSBSim and by SpinModel
(CasADi CVODES, rtol = atol = 1e-10) from the same state, and V, alpha, beta, p, q, r, the Euler
angles and the altitude are compared every 0.1 s.

JSBSim settings: a <planet> that is a non-rotating sphere of radius 1e10 ft with GM giving
g = 9.80665 m/s^2 at 3000 m (flat, non-rotating, constant-gravity Earth to ~1e-6); integrators
simulation/integrator/{rate,position}/{rotational,translational} = 5 (Adams-Bashforth 4),
dt = 1/240 s; controls set BEFORE run_ic (run_ic's derivatives seed the multistep history).

Atmosphere: JSBSim converts geometric to geopotential altitude (radius 6356766 m) and its gas
constants give a density 7e-6 (relative) above spin_ocp's ``density`` of the geopotential
altitude; spin_ocp's ``density(h)`` takes h as geopotential. That is 1.5e-4 relative at 3000 m
and, left in, dominates the differences (gentle case: V 4e-3 m/s, altitude 2.5 cm), so the
trajectory comparison gives SpinModel JSBSim's density (``density_fn``) to test the 6-DOF core
alone; ``test_atmosphere_difference_is_the_documented_one`` pins the atmosphere difference.

Tolerances (TOL, absolute, max over 10 s) are 5-10x the measured differences of the spin case
(gentle: V 6e-6 m/s, rates 3e-6 rad/s, angles 8e-7 rad, altitude 4e-5 m; spin: V 9e-5 m/s,
rates 2e-5 rad/s, angles 1.2e-5 rad, altitude 4e-4 m). What remains is JSBSim's fixed-step
AB4 at dt = 1/240 s (it shrinks with dt) amplified by the tumbling motion, plus O(1e-6) from
the planet approximation. A wrong Ixz sign gives 0.2 rad/s; the control-before-run_ic slip 4e-4.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import spin_ocp
from spin_ocp.atmosphere import density
from spin_ocp.dynamics import SpinModel, make_state
from spin_ocp.frames import euler_from_quaternion
from spin_ocp.linear_aero import LinearAero

MODEL_DIR = Path(__file__).resolve().parent / "jsbsim_model"
_spec = importlib.util.spec_from_file_location("jsbsim_linear", MODEL_DIR / "jsbsim_linear.py")
J = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(J)

T_END = 10.0
DT = 1 / 240
TOL = {"V": 1e-3, "alpha": 1e-4, "beta": 1e-4, "p": 1e-4, "q": 1e-4, "r": 1e-4,
       "phi": 2e-4, "theta": 2e-4, "psi": 2e-4, "altitude": 5e-3}


def _aircraft(Ixz=0.0):
    ac = spin_ocp.load_aircraft("wamira_like")
    return dataclasses.replace(ac, mass=dataclasses.replace(ac.mass, Ixz=Ixz))


CASES = {
    # gentle low-alpha glide, small control deflections, Ixz = 0
    "gentle": dict(Ixz=0.0, controls=(-0.02, 0.01, 0.02),
                   ic=dict(V=60.0, alpha=0.08, beta=0.02, p=0.05, q=0.02, r=-0.03,
                           phi=0.1, theta=0.03, psi=0.3, altitude=3000.0)),
    # spin-like tumbling: alpha 45 deg, beta -5 deg, (p, q, r) = (1.5, 0.3, 2) rad/s, Ixz != 0
    "spin": dict(Ixz=800.0, controls=(-0.3, -0.4, 0.0),
                 ic=dict(V=40.0, alpha=math.radians(45.0), beta=math.radians(-5.0), p=1.5, q=0.3, r=2.0,
                         phi=0.2, theta=-0.7, psi=1.0, altitude=3000.0)),
}


def _jsbsim():
    import jsbsim  # a test dependency (pyproject [test]); a missing one must fail, not skip

    return jsbsim


def _jsbsim_density_fn(root):
    """JSBSim's standard-atmosphere density as a function of geometric altitude (m), CasADi-safe."""
    fdm = J.make_fdm(root)
    J.set_ic(fdm, V=50.0, alpha=0.0, beta=0.0, p=0.0, q=0.0, r=0.0, phi=0.0, theta=0.0, psi=0.0,
             altitude=J.H_REF_M)
    k = fdm["atmosphere/rho-slugs_ft3"] * J.SLUG / J.FT ** 3 / density(J.geopotential(J.H_REF_M))
    return lambda h: k * density(J.geopotential(h))


def _spin_ocp_flight(model, s0, controls, t):
    """SpinModel from JSBSim's initial state s0 (V, a, b, p, q, r, phi, theta, psi, h) on grid t."""
    x, u = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
    integ = ca.integrator("I", "cvodes", {"x": x, "p": u, "ode": model.f(x, u)}, 0.0, list(t[1:]),
                          {"reltol": 1e-10, "abstol": 1e-10})
    x0 = make_state(*s0[:6], phi=s0[6], theta=s0[7], psi=s0[8], altitude=s0[9])
    X = np.vstack([x0, np.asarray(integ(x0=x0, p=np.r_[controls, 0.0])["xf"]).T])
    eul = np.array([euler_from_quaternion(*qq) for qq in X[:, 6:10]])
    return np.column_stack([X[:, :6], eul, X[:, 12]])


def _max_differences(a, b):
    d = a - b
    d[:, 6:9] = (d[:, 6:9] + np.pi) % (2 * np.pi) - np.pi  # wrap the Euler angles
    return dict(zip(J.RECORD, np.abs(d).max(axis=0)))


# -------------------------------------------------------------------------------------------
def test_linear_aero_split_gives_damping_times_body_rates():
    """rotary(Omega*) + D @ (disturbance rates) == static + D @ body rates, for any Omega."""
    ac = _aircraft()
    aero = LinearAero.for_aircraft(ac)
    b, c = ac.geometry.b_m, ac.geometry.cbar_m
    rng = np.random.default_rng(1)
    for _ in range(20):
        de, dr, da, be, al, V, Om = rng.uniform([-.4, -.4, -.3, -.5, -.3, 20, -3], [.4, .4, .3, .5, 1.5, 80, 3])
        w = rng.uniform(-2, 2, 3)
        xw = np.array([math.cos(al) * math.cos(be), math.sin(be), math.sin(al) * math.cos(be)])
        w0 = w - Om * xw
        split = np.asarray(aero.rotary(de, dr, da, be, al, Om * b / (2 * V))).ravel()
        split[3:] += np.asarray(aero.damping(al, Om * b / (2 * V))).dot(
            np.array([w0[0] * b, w0[1] * c, w0[2] * b]) / (2 * V))
        direct = np.asarray(aero.body_rate_coefficients(de, dr, da, be, al, w[0] * b / (2 * V),
                                                        w[1] * c / (2 * V), w[2] * b / (2 * V))).ravel()
        np.testing.assert_allclose(split, direct, rtol=0, atol=1e-13)
        np.testing.assert_allclose(np.asarray(aero.rotary_xz(de, dr, da, be, al, 0.3)).ravel(),
                                   direct[[0, 2]], atol=1e-15)
    assert aero.max_lift_rate == 0.0


def test_committed_model_is_generated(tmp_path):
    """tests/jsbsim_model/aircraft/spin_linear/spin_linear.xml is the generator's current output."""
    ac = _aircraft()
    committed = (MODEL_DIR / "aircraft" / J.NAME / f"{J.NAME}.xml").read_text()
    assert committed == J.aircraft_xml(ac, LinearAero.for_aircraft(ac)), \
        "regenerate: python tests/jsbsim_model/jsbsim_linear.py"


def _case_setup(case, tmp_path):
    """Case config, aircraft (with the case's Ixz), linear aero and the JSBSim root it is written to."""
    _jsbsim()
    cfg = CASES[case]
    ac = _aircraft(cfg["Ixz"])
    aero = LinearAero.for_aircraft(ac)
    return cfg, ac, aero, J.write_aircraft(tmp_path, ac, aero)


@pytest.mark.parametrize("case", ["gentle", "spin"])
def test_forces_and_moments_match_at_the_initial_state(case, tmp_path):
    """One-point check of the conventions: body forces (X forward, Y right, Z down) and moments."""
    cfg, ac, aero, root = _case_setup(case, tmp_path)
    fdm = J.make_fdm(root)
    J.set_controls(fdm, *cfg["controls"])
    J.set_ic(fdm, **cfg["ic"])
    s0 = J.read_state(fdm)
    model = SpinModel(ac, aero=aero, density_fn=_jsbsim_density_fn(root))
    x0 = make_state(*s0[:6], phi=s0[6], theta=s0[7], psi=s0[8], altitude=s0[9])
    F, M = (np.asarray(v).ravel() for v in model.forces_moments(x0, np.r_[cfg["controls"], 0.0]))
    lbf, lbft = J.LB * J.G0, J.LB * J.G0 * J.FT
    Fj = np.array([fdm[f"forces/fb{a}-aero-lbs"] for a in "xyz"]) * lbf
    Mj = np.array([fdm[f"moments/{a}-aero-lbsft"] for a in "lmn"]) * lbft
    np.testing.assert_allclose(Fj, F, rtol=1e-7, atol=1e-6 * np.abs(F).max())
    np.testing.assert_allclose(Mj, M, rtol=1e-7, atol=1e-6 * np.abs(M).max())


@pytest.mark.parametrize("case", ["gentle", "spin"])
def test_trajectory_matches_jsbsim(case, tmp_path):
    cfg, ac, aero, root = _case_setup(case, tmp_path)
    t0 = time.perf_counter()
    t, xj, _ = J.fly(root, cfg["ic"], cfg["controls"], T=T_END, dt=DT, record_every=24)
    assert t[-1] == pytest.approx(T_END, abs=1e-9)
    # JSBSim starts where it was asked to
    np.testing.assert_allclose(xj[0], [cfg["ic"][k] for k in J.RECORD], rtol=1e-9, atol=1e-6)
    model = SpinModel(ac, aero=aero, density_fn=_jsbsim_density_fn(root))
    xs = _spin_ocp_flight(model, xj[0], cfg["controls"], t)
    diff = _max_differences(xs, xj)
    print(f"\n{case}: max |SpinModel - JSBSim| over {T_END:g} s "
          f"({time.perf_counter() - t0:.2f} s): " + ", ".join(f"{k} {v:.2e}" for k, v in diff.items()))
    bad = {k: (v, TOL[k]) for k, v in diff.items() if not v <= TOL[k]}
    assert not bad, f"{case}: differences above tolerance (value, tol): {bad}"
    if case == "spin":  # the case must really tumble (otherwise it tests little)
        assert np.abs(xj[:, 3:6]).max() > 1.0 and np.ptp(xj[:, 1]) > 0.2


def test_atmosphere_difference_is_the_documented_one(tmp_path):
    """JSBSim density vs spin_ocp.density: geometric/geopotential altitude plus ~1e-5 constants."""
    _jsbsim()
    ac = _aircraft()
    root = J.write_aircraft(tmp_path, ac, LinearAero.for_aircraft(ac))
    fdm = J.make_fdm(root)
    for h in (0.0, 1000.0, 3000.0, 6000.0):
        J.set_ic(fdm, V=50.0, alpha=0.0, beta=0.0, p=0.0, q=0.0, r=0.0, phi=0.0, theta=0.0, psi=0.0, altitude=h)
        rho = fdm["atmosphere/rho-slugs_ft3"] * J.SLUG / J.FT ** 3
        assert rho / density(J.geopotential(h)) - 1 == pytest.approx(0.0, abs=1e-5)
        assert abs(rho / density(h) - 1) < 1e-5 + 1.2e-4 * (h / 3000.0) ** 2 * 1.5
        assert fdm["accelerations/gravity-ft_sec2"] * J.FT == pytest.approx(J.G0, rel=1e-5)
