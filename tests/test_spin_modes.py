"""Steady spin modes: phase 1, full trim, stability, symmetry, simulation, multi-start.

SYNTHETIC tables (strip-theory Wamira-like model): the numbers can move when the generator is
recalibrated, so the tests check physics and agreement between methods, in stated bands.
"""

import math
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from spin_ocp.errors import TrimError
from spin_ocp.spin.modes import ModeFinder, find_spin_modes, table1_comparison
from spin_ocp.spin.trim import RESIDUAL_TOL, spin_residual_function, spin_trim
from spin_ocp.units import G0, ft2m

ALT = ft2m(10000.0)
U = np.array([math.radians(-25), math.radians(-25), 0.0, 0.0])
JSON_KEYS = {"alpha_deg", "omega_star", "V_mps", "beta_deg", "Rs_m", "theta_deg", "phi_deg", "p_radps", "q_radps",
             "r_radps", "stable", "eigenvalues", "residual_norm", "sigma_deg", "gamma_deg", "period_s",
             "descent_rate_mps", "iterations", "solve_time_s"}


@pytest.fixture(scope="module")
def finder(model):
    return ModeFinder(model)


@pytest.fixture(scope="module")
def search(model, finder):
    return find_spin_modes(model, U, ALT, finder=finder, return_phase1=True)


def flat(modes):
    """The flattest starboard mode with alpha in 40-60 deg (the report's Table 1 spin)."""
    cand = [m for m in modes if 40 < math.degrees(m.alpha) < 60]
    assert cand, "no flat spin (alpha 40-60 deg) found at de = dr = -25 deg"
    return min(cand, key=lambda m: abs(math.degrees(m.alpha) - 49.6))


def test_every_mode_is_an_exact_trim(model, search):
    modes, _ = search
    assert modes
    res = spin_residual_function(model)
    for m in modes:
        assert m.residual_norm <= RESIDUAL_TOL
        r = np.asarray(res(m.z, m.u, ALT), float).ravel()  # independent re-evaluation
        assert np.linalg.norm(r) <= RESIDUAL_TOL
        # the FULL model (alpha-dot loop active) sees the same equilibrium, and psi-dot = Omega
        xdot = np.asarray(model.f(m.x, m.u), float).ravel()
        assert np.max(np.abs(xdot[:6])) < 1e-7
        y = model.output_dict(m.x, m.u)
        assert abs(y["alpha_dot"]) < 1e-8


def test_mode_kinematics(model, search):
    """Body rate along the vertical, helix relations, starboard-spin signs (REFERENCE section 2)."""
    modes, _ = search
    b = model.aircraft.geometry.b_m
    for m in modes:
        k = np.array([-math.sin(m.theta), math.sin(m.phi) * math.cos(m.theta), math.cos(m.phi) * math.cos(m.theta)])
        assert np.allclose([m.p, m.q, m.r], m.Omega * k, atol=1e-12)
        assert m.Omega > 0 and m.p > 0 and m.r > 0  # dr < 0: starboard spin
        assert m.omega_star == pytest.approx(m.Omega * b / (2 * m.V))
        assert m.Rs == pytest.approx(m.V * math.sin(abs(m.sigma)) / abs(m.Omega))
        assert m.descent_rate == pytest.approx(m.V * math.cos(m.sigma), rel=1e-9)
        assert m.gamma == pytest.approx(-(math.pi / 2 - abs(m.sigma)))
        assert m.period == pytest.approx(2 * math.pi / m.Omega)
    fm = flat(modes)
    assert fm.beta < 0  # c.g. towards the port tip (Table 1: beta < 0)
    assert abs(fm.sigma) < math.radians(10)


def test_helix_force_balance(model, search):
    """Weight = vertical aero force and m Rs Omega^2 = horizontal aero force (exact steady helix)."""
    modes, _ = search
    mass = model.aircraft.mass.mass_kg
    for m in modes:
        F, _ = (np.asarray(a, float).ravel() for a in model.forces_moments(m.x, m.u))
        k = np.array([-math.sin(m.theta), math.sin(m.phi) * math.cos(m.theta), math.cos(m.phi) * math.cos(m.theta)])
        vertical = F @ k
        horizontal = np.linalg.norm(F - vertical * k)
        assert -vertical == pytest.approx(mass * G0, rel=1e-6)
        assert horizontal == pytest.approx(mass * m.Rs * m.Omega ** 2, rel=1e-6)


def test_json_and_state(model, search):
    modes, _ = search
    for m in modes:
        d = m.to_json()
        assert JSON_KEYS <= set(d)
        assert len(d["eigenvalues"]) == 8 and {"re", "im"} <= set(d["eigenvalues"][0])
        assert m.x.shape == (13,) and abs(np.linalg.norm(m.x[6:10]) - 1) < 1e-12
        assert d["stable"] == (max(e["re"] for e in d["eigenvalues"]) < 0)


def test_phase1_agrees_with_full_trim(search):
    """Table 1 spin: phase 1 (no side force, small sigma) and full trim within stated bands."""
    modes, p1s = search
    fm = flat(modes)
    pts = [p for p in p1s[0].points if abs(p.alpha - fm.alpha) < math.radians(5)]
    assert pts, "phase 1 found no intersection near the full-trim flat spin"
    p = min(pts, key=lambda p: abs(p.alpha - fm.alpha))
    print(f"phase 1: alpha {math.degrees(p.alpha):.2f} Om* {p.omega_star:.3f} V {p.V:.1f} beta "
          f"{math.degrees(p.beta):.2f}; full: alpha {math.degrees(fm.alpha):.2f} Om* {fm.omega_star:.3f} "
          f"V {fm.V:.1f} beta {math.degrees(fm.beta):.2f}")
    assert abs(p.alpha - fm.alpha) < math.radians(3.0)   # report's own FDSM(1)-FDSM(2) gap: 2.1 deg
    assert abs(p.omega_star - fm.omega_star) < 0.07      # report: 0.065
    assert abs(p.V - fm.V) < 3.0                         # report: 1.7 m/s
    assert abs(p.beta - fm.beta) < math.radians(2.0)     # report: 1.6 deg
    assert p.stable_candidate


def test_flat_spin_in_table1_band(search):
    """The synthetic data are tuned toward Table 1: loose physical bands, not the printed numbers."""
    fm = flat(search[0])
    assert 40 < math.degrees(fm.alpha) < 60
    assert 0.25 < fm.omega_star < 0.45
    assert 35 < fm.V < 60
    assert -10 < math.degrees(fm.beta) < 0
    assert 0.3 < fm.Rs < 3.0


def test_full_trim_matches_direct_strip_trim(search):
    """Tables + diagonal damping vs the independent direct strip-model trim (synthetic/calibration)."""
    from spin_ocp.synthetic.calibration import spin_trim as strip_trim
    from spin_ocp.synthetic.wamira_like import default_parameters

    fm = flat(search[0])
    ref = strip_trim(default_parameters(), U[0], U[1], U[2], ALT, guess=fm.z)
    assert ref["success"]
    print(f"strip: alpha {math.degrees(ref['alpha_rad']):.2f}, tables: {math.degrees(fm.alpha):.2f}")
    # tolerance: interpolation of a 10-deg alpha / 0.1-0.2 Omega* grid of an ill-conditioned yaw balance
    assert abs(ref["alpha_rad"] - fm.alpha) < 0.04
    assert ref["V_mps"] == pytest.approx(fm.V, rel=0.05)


@pytest.mark.parametrize("start", [(45.0, 48.0, -4.0, 0.30), (50.0, 52.0, -6.0, 0.34), (40.0, 45.0, -3.0, 0.28)])
def test_quasi_newton_and_exact_hessian_trims_agree(model, finder, search, start):
    """A single trim (limited-memory Hessian, the default) and the mode finder's trimmer (exact
    Hessian) converge from the same start to the same flat spin, to the Newton polish's accuracy."""
    from spin_ocp.spin.trim import SpinTrimmer

    V, al, be, om = start
    b = model.aircraft.geometry.b_m
    guess = np.array([V, math.radians(al), math.radians(be), 2 * V * om / b, math.radians(al - 90), 0.0])
    quasi = SpinTrimmer(model)
    z_q, r_q = quasi.solve(U, ALT, guess)[:2]
    z_e, r_e = finder.trimmer.solve(U, ALT, guess)[:2]
    assert max(r_q, r_e) <= RESIDUAL_TOL
    assert np.allclose(z_q, z_e, rtol=1e-8, atol=1e-10)
    assert np.allclose(z_q, flat(search[0]).z, rtol=1e-8, atol=1e-10)
    with pytest.raises(Exception, match="hessian"):
        SpinTrimmer(model, hessian="gauss-newton")


def test_trim_error_names_closest_point(model, finder):
    bad = np.array([150.0, math.radians(80), math.radians(30), 0.5, math.radians(60), math.radians(60)])
    with pytest.raises(TrimError) as exc:
        spin_trim(model, U, ALT, bad, trimmer=finder.trimmer)
    assert exc.value.closest is not None and "residual_norm" in exc.value.closest
    assert "find_spin_modes" in str(exc.value)


def test_multistart_success_fraction(model, finder, search):
    """100 random starts in a stated box around the flat spin; fraction reaching a known mode."""
    modes, _ = search
    rng = np.random.default_rng(1990)
    b = model.aircraft.geometry.b_m
    hits = 0
    n = 100
    for _ in range(n):
        al = math.radians(rng.uniform(40, 60))
        V = rng.uniform(35, 60)
        om = rng.uniform(0.2, 0.45)
        g = np.array([V, al, math.radians(rng.uniform(-10, 0)), 2 * V * om / b,
                      al - math.pi / 2 + math.radians(rng.uniform(-5, 5)), math.radians(rng.uniform(-10, 5))])
        z, res, *_ , inside = finder.trimmer.solve(U, ALT, g)
        if res <= RESIDUAL_TOL and inside and any(np.allclose(z, m.z, atol=1e-6) for m in modes):
            hits += 1
    frac = hits / n
    print(f"multi-start: {hits}/{n} random starts (alpha 40-60 deg, V 35-60 m/s, Om* 0.2-0.45, beta -10-0 deg, "
          f"theta alpha-90+-5 deg, phi -10-5 deg) converged to a known mode: {frac:.0%}")
    assert frac >= 0.8


@pytest.fixture(scope="module")
def shifted_grid_modes(model, finder):
    """The modes found from a start grid shifted by half its spacing (every degree from 15.5 deg)."""
    shifted = np.r_[np.arange(15.5, 30.0, 1.0), np.arange(32.5, 85.0, 5.0)]
    return find_spin_modes(model, U, ALT, alpha_grid_deg=shifted, finder=finder)


def test_steep_and_flat_modes_found_and_the_stable_ones_independently_of_the_start_grid(search, shifted_grid_modes):
    """The default starts find a post-stall steep mode as well as the flat spin, and a start grid
    shifted by half its spacing finds every stable mode again."""
    modes, _ = search
    steep = [m for m in modes if math.degrees(m.alpha) < 30]
    assert steep and flat(modes).alpha > math.radians(40)
    for m in modes:
        if m.stable:
            assert min(np.max(np.abs(o.z - m.z)) for o in shifted_grid_modes) < 1e-6
    for o in shifted_grid_modes:  # and nothing the default starts did not find
        assert min(np.max(np.abs(o.z - m.z)) for m in modes) < 1e-6


def test_unstable_steep_mode_found_independently_of_the_start_grid(search, shifted_grid_modes):
    """The shifted grid finds the unstable steep mode too (alpha 19.3 deg on the v6 tables; the v5
    tables' 21.0 deg mode was reached only from the start at alpha 21 deg, and this was a strict xfail)."""
    modes, _ = search
    assert len(shifted_grid_modes) == len(modes)


def test_stable_mode_returns_to_trim_in_simulation(aircraft):
    """A stable mode, perturbed by 0.5 deg in alpha, stays near and returns toward its trim in 30 s.

    Density frozen at the trim altitude (the trim is quasi-steady in altitude by construction;
    a real 30 s spin descends ~1.5-2.5 km), integrated by CVODES on the full model f.
    """
    from spin_ocp.atmosphere import density
    from spin_ocp.dynamics import SpinModel

    rho0 = float(density(ALT))
    frozen = SpinModel(aircraft, density_fn=lambda h: rho0 + 0 * h)
    modes = find_spin_modes(frozen, U, ALT)
    stable = [m for m in modes if m.stable]
    assert stable, "no stable spin mode at de = dr = -25 deg"
    m = min(stable, key=lambda m: max(e.real for e in m.eigenvalues))  # best damped
    x, u = ca.MX.sym("x", 13), ca.DM(m.u)
    F = ca.integrator("F", "cvodes", {"x": x, "ode": frozen.f(x, u)}, 0.0, [10.0, 20.0, 30.0],
                      {"abstol": 1e-9, "reltol": 1e-9})
    x0 = m.x.copy()
    x0[1] += math.radians(0.5)
    xs = np.asarray(F(x0=x0)["xf"], float)
    dev = np.abs(xs[:6, :] - m.x[:6, None])
    print("deviation after 10/20/30 s (V, alpha deg, beta deg):",
          dev[0].round(4), np.degrees(dev[1]).round(4), np.degrees(dev[2]).round(4))
    assert np.max(dev[0]) < 2.0                          # m/s, all along
    assert np.degrees(dev[1, -1]) < 0.25                  # alpha back within half the kick
    assert np.degrees(np.max(dev[2])) < 2.0
    assert dev[1, -1] < dev[1, 0] or np.degrees(dev[1, 0]) < 0.05


@pytest.fixture(scope="module")
def symmetric_model(tmp_path_factory):
    """Aircraft whose data base is exactly spin-symmetric (synthetic asym_* parameters zeroed)."""
    import spin_ocp
    from spin_ocp.aerodata.database import write_database
    from spin_ocp.aerodata.processing import process
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.synthetic.wamira_like import default_parameters, write_raw_runs

    d = tmp_path_factory.mktemp("symmetric_aircraft")
    write_raw_runs(d / "raw", default_parameters().symmetric())
    db, _ = process(d / "raw")
    write_database(d / "processed", db, "# SYNTHETIC, spin-symmetric test data base (asym_* = 0)")
    shutil.copy(Path(spin_ocp.__file__).resolve().parent.parent / "tables" / "wamira_like" / "aircraft.toml",
                d / "aircraft.toml")
    return SpinModel(spin_ocp.load_aircraft(d))


@pytest.mark.parametrize("controls_deg", [(-25, -25, 0), (-25, -25, 18)])
def test_mirrored_controls_give_mirrored_modes(symmetric_model, controls_deg):
    m = symmetric_model
    u = np.append(np.radians(controls_deg), 0.0)
    a = find_spin_modes(m, u, ALT)
    b = find_spin_modes(m, m.mirror_control(u), ALT)
    assert len(a) == len(b)
    for ma in a:
        mb = min(b, key=lambda x: abs(x.alpha - ma.alpha))
        assert mb.alpha == pytest.approx(ma.alpha, abs=1e-7)
        assert mb.V == pytest.approx(ma.V, abs=1e-5)
        for s in ("beta", "Omega", "phi", "p", "r", "sigma"):
            assert getattr(mb, s) == pytest.approx(-getattr(ma, s), abs=1e-7)
        assert mb.q == pytest.approx(ma.q, abs=1e-7) and mb.theta == pytest.approx(ma.theta, abs=1e-7)
        assert np.allclose(np.sort_complex(mb.eigenvalues), np.sort_complex(ma.eigenvalues), atol=1e-6)
        assert mb.stable == ma.stable
        assert np.allclose(m.mirror_state(ma.x), mb.x, atol=1e-7)


def test_asymmetric_data_mirror_within_band(model, search):
    """Default data carry propeller/rigging asymmetry: the port flat spin differs, within a band."""
    a = flat(search[0])
    b = flat(find_spin_modes(model, model.mirror_control(U), ALT))
    print(f"starboard flat spin alpha {math.degrees(a.alpha):.2f}, port {math.degrees(b.alpha):.2f} deg")
    assert b.Omega < 0
    assert abs(a.alpha - b.alpha) < math.radians(8)
    assert b.V == pytest.approx(a.V, rel=0.15)


def test_table1_comparison(model):
    comp = table1_comparison(model, ALT)
    srcs = [r["source"] for r in comp["rows"]]
    assert any("FDSM(2)" in s for s in srcs) and any("full 6-DOF" in s and "SYNTHETIC" in s for s in srcs)
    assert "SYNTHETIC" in comp["caveat"]


def test_cli_spin_modes(tmp_path):
    import json

    from spin_ocp.cli import main

    out = tmp_path / "sm"
    assert main(["spin-modes", "--aircraft", "wamira_like", "--de", "-25", "--dr", "-25", "--da", "0",
                 "--altitude-ft", "10000", "--out", str(out)]) == 0
    d = json.loads((out / "summary.json").read_text())
    assert d["modes"] and d["approximate"] and all(JSON_KEYS <= set(m) for m in d["modes"])
    for f in ("table1.json", "table1.md", "phase1_pitch.png", "phase1_roll.png", "phase1_yaw.png"):
        assert (out / f).stat().st_size > 0
    assert main(["spin-modes", "--out", str(out)]) == 2  # refuses to overwrite without --force


def test_pro_spin_sign_and_casadi_quaternion():
    from spin_ocp.frames import quaternion_from_euler
    from spin_ocp.spin.trim import pro_spin_sign

    assert pro_spin_sign(math.radians(-25)) == 1.0 and pro_spin_sign(0.0) == 1.0
    assert pro_spin_sign(math.radians(25)) == -1.0
    x = ca.SX.sym("x", 3)
    f = ca.Function("q", [x], [quaternion_from_euler(x[0], x[1], x[2])])
    ang = (0.3, -0.7, 1.1)
    assert np.allclose(np.asarray(f(ang)).ravel(), quaternion_from_euler(*ang), atol=1e-15)


def test_one_point_spin_balance_equals_the_array_form(aircraft):
    """Phase 1's scalar path (root refinement) computes the same required moments and helix
    angle as the array form, for both spin directions and with sideslip."""
    from spin_ocp.spin.phase1 import SpinConstants

    k = SpinConstants.of(aircraft, ft2m(10000.0))
    rng = np.random.default_rng(5)
    for _ in range(50):
        al, be, om, CL = rng.uniform(0.1, 1.5), rng.uniform(-0.4, 0.4), rng.uniform(-0.6, 0.6), rng.uniform(0.1, 1.4)
        sig = k.sigma_one(CL, om)
        assert sig == pytest.approx(float(k.sigma(CL, om)), rel=1e-14, abs=1e-15)
        one = np.array(k.required_one(al, be, om, sig))
        arr = np.asarray(k.required(al, be, om, sig), float).ravel()
        assert np.abs(arr).max() > 0
        assert np.allclose(one, arr, rtol=1e-12, atol=1e-15)
