"""Physics tests of the SYNTHETIC strip-theory Wamira-like model (spin_ocp.synthetic)."""

import csv
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.synthetic import calibration, wamira_like
from spin_ocp.units import FT, deg2rad, rad2deg
from spin_ocp.synthetic.strip_model import (
    body_coefficients,
    damping_matrix,
    rotary_coefficients,
)

R = deg2rad
LON = [0, 2, 4]  # Cx, Cz, Cm: even under y -> -y
LAT = [1, 3, 5]  # Cy, Cl, Cn: odd


@pytest.fixture(scope="module")
def params():
    return wamira_like.default_parameters()


@pytest.fixture(scope="module")
def sym(params):
    return params.symmetric()


@pytest.fixture(scope="module")
def spin(params):
    return calibration.spin_trim(params, R(-25.0), R(-25.0), 0.0, 10000 * FT)


def test_mirror_symmetry_exact_rotary(sym):
    """(beta, Om*, dr, da) -> -(...) leaves Cx, Cz, Cm unchanged and flips Cy, Cl, Cn,
    including alpha beyond +-90 deg, negative alpha and |Om*| > 0.6."""
    rng = np.random.default_rng(1)
    n = 400
    a = rng.uniform(-np.pi, np.pi, n)
    b = rng.uniform(-0.6, 0.6, n)
    om = rng.uniform(-1.2, 1.2, n)
    de, dr, da = (rng.uniform(-0.5, 0.5, n) for _ in range(3))
    c1 = rotary_coefficients(sym, de, dr, da, b, a, om)
    c2 = rotary_coefficients(sym, de, -dr, -da, -b, a, -om)
    scale = 1.0 + np.abs(c1)
    assert np.all(np.abs(c1[:, LON] - c2[:, LON]) <= 1e-12 * scale[:, LON])
    assert np.all(np.abs(c1[:, LAT] + c2[:, LAT]) <= 1e-12 * scale[:, LAT])


def test_mirror_symmetry_exact_body_rates(sym):
    """Same map for general body rates: (p, r) are axial and flip, q does not."""
    rng = np.random.default_rng(2)
    n = 300
    a = rng.uniform(-np.pi, np.pi, n)
    b = rng.uniform(-1.0, 1.0, n)
    p, q, r = (rng.uniform(-1.0, 1.0, n) for _ in range(3))
    de, dr, da = (rng.uniform(-0.5, 0.5, n) for _ in range(3))
    c1 = body_coefficients(sym, a, b, p, q, r, de, dr, da)
    c2 = body_coefficients(sym, a, -b, -p, q, -r, de, -dr, -da)
    scale = 1.0 + np.abs(c1)
    assert np.all(np.abs(c1[:, LON] - c2[:, LON]) <= 1e-12 * scale[:, LON])
    assert np.all(np.abs(c1[:, LAT] + c2[:, LAT]) <= 1e-12 * scale[:, LAT])


def test_symmetric_flight_has_no_lateral_coefficients(sym):
    a = np.linspace(-np.pi, np.pi, 73)
    c = body_coefficients(sym, a, 0.0, 0.0, 0.3, 0.0, 0.2, 0.0, 0.0)
    assert np.max(np.abs(c[:, LAT])) < 1e-13


def test_asymmetry_is_small_and_breaks_symmetry(params):
    """The default set carries a small asymmetry (constant offsets and wing rigging, needed for the
    report's glide trim offsets): at a glide-like alpha it is nonzero and less than 4 deg of control
    can trim (the glide's lateral trim bands, targets.GLIDE_LATERAL_BANDS): Cy and Cn against the
    rudder, Cl against the aileron."""
    from spin_ocp.synthetic.targets import GLIDE_LATERAL_BANDS

    sym, d = params.symmetric(), R(GLIDE_LATERAL_BANDS["dr_deg"][1])
    assert R(-GLIDE_LATERAL_BANDS["da_deg"][0]) == d
    c0 = body_coefficients(sym, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    asym = body_coefficients(params, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) - c0
    rudder = body_coefficients(sym, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, d, 0.0) - c0
    aileron = body_coefficients(sym, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, d) - c0
    assert np.max(np.abs(asym[LAT])) > 0
    assert abs(asym[1]) < abs(rudder[1]) and abs(asym[5]) < abs(rudder[5])  # Cy, Cn
    assert abs(asym[3]) < abs(aileron[3])  # Cl


def _derivative(params, name, alpha, h=1e-4):
    kw = dict(alpha=alpha, beta=0.0, p_hat=0.0, q_hat=0.0, r_hat=0.0, de=0.0, dr=0.0, da=0.0)
    hi = dict(kw, **{name: kw[name] + h})
    lo = dict(kw, **{name: kw[name] - h})
    return (body_coefficients(params, **hi) - body_coefficients(params, **lo)) / (2 * h)


@pytest.mark.parametrize("alpha_deg", [0.0, 8.0, 30.0, 50.0])
def test_control_sign_conventions(params, alpha_deg):
    """dr > 0 is trailing edge to port: nose-left yawing moment (Cn_dr < 0); da > 0 is right
    aileron down: left rolling moment (Cl_da < 0); de > 0 trailing edge down: nose down."""
    a = R(alpha_deg)
    assert _derivative(params, "dr", a)[5] < 0
    assert _derivative(params, "da", a)[3] < 0
    assert _derivative(params, "de", a)[4] < 0


def test_low_alpha_static_derivatives(params):
    """Weathercock and dihedral stability, side force opposing sideslip, pitch stability."""
    d_beta = _derivative(params, "beta", R(5.0))
    assert d_beta[5] > 0 and d_beta[3] < 0 and d_beta[1] < 0
    d_alpha = _derivative(params, "alpha", R(5.0))
    assert d_alpha[4] < 0       # Cm_alpha < 0
    assert d_alpha[2] < -3.0    # Cz_alpha ~ -C_L_alpha, a lift slope of a few per rad


@pytest.mark.parametrize("alpha_deg", [0.0, 5.0, 10.0])
@pytest.mark.parametrize("omega_star", [0.0, 0.2, -0.2])
def test_damping_diagonal_negative_low_alpha(params, alpha_deg, omega_star):
    D = damping_matrix(params, R(alpha_deg), omega_star)
    assert D.shape == (3, 3)
    assert D[0, 0] < 0 and D[1, 1] < 0 and D[2, 2] < 0


def test_damping_matrix_matches_independent_evaluation(params):
    """Build the disturbance derivatives directly from body_coefficients at the rotary
    rates Omega * x_w (beta = 0), with a different step, and compare."""
    alpha = R(np.array([5.0, 35.0, 60.0]))
    om = np.array([0.1, -0.3, 0.5])
    D = damping_matrix(params, alpha, om)
    h = 2e-4
    ph = om * np.cos(alpha)
    qh = np.zeros_like(om)
    rh = om * np.sin(alpha)
    base = np.stack([ph, qh, rh])
    for j in range(3):
        e = np.zeros((3, 1))
        e[j] = h
        up = body_coefficients(params, alpha, 0.0, *(base + e), 0.0, 0.0, 0.0)
        dn = body_coefficients(params, alpha, 0.0, *(base - e), 0.0, 0.0, 0.0)
        ref = (up[:, 3:] - dn[:, 3:]) / (2 * h)
        # the two central differences (steps 1e-3, 2e-4) differ by O(h^2) truncation ~1e-5
        np.testing.assert_allclose(D[:, :, j], ref, rtol=1e-3, atol=2e-5)


def test_damping_symmetry(sym):
    """Clp, Cmq, Cnr are even in Om* for the symmetric model; Clq, Cmp, Cmr, Cnq odd."""
    a = R(np.array([10.0, 45.0, 80.0]))[:, None]
    om = np.array([0.2, 0.5])[None, :]
    Dp = damping_matrix(sym, a, om)
    Dm = damping_matrix(sym, a, -om)
    even = np.array([[1, -1, 1], [-1, 1, -1], [1, -1, 1]])
    np.testing.assert_allclose(Dp, even * Dm, rtol=1e-6, atol=1e-8)


def test_finite_and_continuous_over_full_alpha_range(params):
    """No NaN and no jumps over -180..180 deg, also for extreme rates and deflections."""
    a = np.linspace(-np.pi, np.pi, 3601)  # 0.1 deg steps
    for om, b, de, dr in [(0.0, 0.0, 0.0, 0.0), (0.9, R(-15), R(-25), R(-25)),
                          (-1.0, R(20), R(23), R(25))]:
        c = rotary_coefficients(params, de, dr, R(18.0), b, a, om)
        assert np.all(np.isfinite(c))
        # a smooth function changes by O(step * slope): slopes here are O(10) per rad
        assert np.max(np.abs(np.diff(c, axis=0))) < 0.02
        # periodic in alpha
        np.testing.assert_allclose(c[0], c[-1], atol=1e-9)


def test_vectorised_broadcasting(params):
    a = R(np.array(wamira_like.ALPHA_DEG, float))[:, None]
    om = np.asarray(wamira_like.OMEGA_STAR)[None, :]
    c = rotary_coefficients(params, 0.0, 0.0, 0.0, 0.0, a, om)
    assert c.shape == (10, 11, 6)
    c00 = rotary_coefficients(params, 0.0, 0.0, 0.0, 0.0, a[3, 0], om[0, 7])
    np.testing.assert_allclose(c[3, 7], c00, rtol=0, atol=1e-14)


def test_test_matrix_constants():
    assert wamira_like.ALPHA_DEG == (0, 10, 20, 30, 40, 50, 60, 70, 80, 90)
    om = wamira_like.OMEGA_STAR
    assert len(om) == 11 and om[0] == -0.6 and om[-1] == 0.6 and 0.0 in om
    assert tuple(-x for x in reversed(om)) == om  # symmetric about zero
    cfg = wamira_like.TESTED_CONFIGS
    assert len(cfg) == 14
    assert (23, -25, 0) not in cfg and (-25, 25, 0) not in cfg
    assert cfg[(0, 0, 0)] == (-10.0, 0.0, 10.0)
    assert all(v == (-10.0, 0.0) for k, v in cfg.items() if k != (0, 0, 0))


def _read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(line for line in fh if not line.startswith("#")))


def test_write_raw_runs(tmp_path, params):
    paths = wamira_like.write_raw_runs(tmp_path / "raw", params)
    names = sorted(p.name for p in paths)
    expected = sorted(
        [wamira_like.run_filename(de, dr, da, b)
         for (de, dr, da), betas in wamira_like.TESTED_CONFIGS.items() for b in betas]
        + ["damping.csv"])
    assert names == expected
    assert "de-25_dr-25_da+00_beta-10.csv" in names
    assert sorted(p.name for p in (tmp_path / "raw").iterdir()) == expected
    for p in paths:
        lines = p.read_text().splitlines()
        assert lines[0].startswith("# SYNTHETIC") and "NOT" in lines[0]
    run = tmp_path / "raw" / "de-25_dr-25_da+00_beta-10.csv"
    rows = _read_csv(run)
    assert list(rows[0].keys()) == list(wamira_like.COLUMNS)
    n_rows = len(wamira_like.default_alpha_grid()) * len(wamira_like.OMEGA_STAR)
    assert len(rows) == n_rows
    # alpha outer loop
    assert [float(r["alpha_deg"]) for r in rows[:11]] == [0.0] * 11
    assert [float(r["omega_star"]) for r in rows[:11]] == list(wamira_like.OMEGA_STAR)
    # values agree with the model to the 10 significant digits written
    r = rows[57]
    c = rotary_coefficients(params, R(-25), R(-25), 0.0, R(-10), R(float(r["alpha_deg"])),
                            float(r["omega_star"]))
    got = np.array([float(r[k]) for k in ("Cx", "Cy", "Cz", "Cl", "Cm", "Cn")])
    np.testing.assert_allclose(got, c, rtol=1e-9, atol=1e-12)
    damp = _read_csv(tmp_path / "raw" / "damping.csv")
    assert list(damp[0].keys()) == list(wamira_like.DAMPING_COLUMNS)
    assert len(damp) == n_rows


def test_full_grid_matches_direct_evaluation(params):
    g = wamira_like.full_grid(params)
    alphas = wamira_like.default_alpha_grid()
    assert g.shape == (3, 3, 3, 3, len(alphas), len(wamira_like.OMEGA_STAR), 6)
    c = rotary_coefficients(params, R(23), R(-25), R(-18), R(10), R(70), 0.3)
    np.testing.assert_allclose(g[2, 0, 0, 2, list(alphas).index(70), 7], c, rtol=1e-12, atol=1e-14)


def test_mass_properties_agree_with_aircraft_toml():
    from spin_ocp import load_aircraft

    toml_path = Path(__file__).resolve().parent.parent / "tables" / "wamira_like" / "aircraft.toml"
    cfg = tomllib.loads(toml_path.read_text())
    mp = wamira_like.mass_properties()
    for k in ("S_m2", "b_m", "cbar_m"):
        assert mp[k] == pytest.approx(cfg["geometry"][k], rel=1e-12), k
    for k in ("mass_kg", "Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2", "Ixz_kgm2"):
        assert mp[k] == pytest.approx(cfg["mass"][k], rel=1e-12, abs=1e-12), k
    assert mp["cg_frac_cbar"] == pytest.approx(cfg["mass"]["xcg_cbar"], rel=1e-12)
    # and as the package reads it
    ac = load_aircraft(toml_path.parent)
    assert (ac.geometry.S_m2, ac.geometry.b_m, ac.geometry.cbar_m) == pytest.approx(
        (mp["S_m2"], mp["b_m"], mp["cbar_m"]))
    assert (ac.mass.mass_kg, ac.mass.Ixx, ac.mass.Iyy, ac.mass.Izz, ac.mass.Ixz, ac.mass.xcg_cbar) == \
        pytest.approx((mp["mass_kg"], mp["Ixx_kgm2"], mp["Iyy_kgm2"], mp["Izz_kgm2"], mp["Ixz_kgm2"],
                       mp["cg_frac_cbar"]))


def test_run_filename_is_lossless_for_fractional_degrees():
    assert wamira_like.run_filename(0, -25, 18, -10) == "de+00_dr-25_da+18_beta-10.csv"
    assert wamira_like.run_filename(2.5, 3, -0.25, 0) == "de+02.5_dr+03_da-00.25_beta+00.csv"
    assert wamira_like.run_filename(2.5, 0, 0, 0) != wamira_like.run_filename(3, 0, 0, 0)


def test_calibration_shares_units_and_atmosphere(params):
    from spin_ocp import atmosphere, units

    assert calibration.G0 is units.G0 and calibration.FT is units.FT and calibration.KT is units.KT
    assert calibration.isa_density(3000.0) == pytest.approx(float(atmosphere.density(3000.0)), rel=1e-15)
    # the spin guesses use the parameters' span
    wide = params.replace(b_m=2 * params.b_m)
    g1 = calibration._spin_guesses(params, 0, 0, 0, 1.0)[0]
    g2 = calibration._spin_guesses(wide, 0, 0, 0, 1.0)[0]
    assert g1[3] == pytest.approx(2 * g2[3])


def test_mass_properties_consistent(params):
    mp = wamira_like.mass_properties()
    assert mp["mass_kg"] == 2200.0 and mp["S_m2"] == 20.0 and mp["b_m"] == 11.0
    assert mp["cbar_m"] == params.cbar_m
    # the reference chord is the geometric MAC of the trapezoid, rounded
    assert abs(params.cbar_m - params.mac_m) < 0.01
    # triangle inequality for a physical rigid body
    assert mp["Izz_kgm2"] <= mp["Ixx_kgm2"] + mp["Iyy_kgm2"] + 1e-9


def test_spin_trim_in_table1_bands(spin):
    """The strip model's own flat spin (no tables) in the calibration's Table-1 bands
    (targets.TABLE1_BANDS: the spread of the tunnel, FDSM(1) and FDSM(2) rows, widened)."""
    from spin_ocp.synthetic.targets import TABLE1_BANDS as B

    assert spin["success"] and spin["residual"] < 1e-8
    assert B["alpha_deg"][0] <= rad2deg(spin["alpha_rad"]) <= B["alpha_deg"][1]
    assert B["omega_star"][0] <= spin["omega_star"] <= B["omega_star"][1]
    assert B["V_mps"][0] <= spin["V_mps"] <= B["V_mps"][1]
    assert B["beta_deg"][0] <= rad2deg(spin["beta_rad"]) <= B["beta_deg"][1]
    assert B["Rs_m"][0] <= spin["Rs_m"] <= B["Rs_m"][1]
    assert spin["Omega_radps"] > 0 and spin["r_radps"] > 0 and spin["p_radps"] > 0


def test_spin_trim_is_stable_and_self_consistent(spin, params):
    """Eigenvalues of the 8-state linearisation all in the left half plane; the trim is a
    true equilibrium of the same rigid-body model; phase-1 relations hold."""
    assert spin["stable"] and np.max(spin["eigenvalues"].real) < 0
    state = np.array([spin["V_mps"], spin["alpha_rad"], spin["beta_rad"], spin["p_radps"],
                      spin["q_radps"], spin["r_radps"], spin["theta_rad"], spin["phi_rad"]])
    xdot = calibration.rigid_body_rhs(state, params, R(-25), R(-25), 0.0, spin["rho_kgpm3"])
    assert np.max(np.abs(xdot)) < 1e-8
    # drag holds the weight (D = m g cos(sigma)), theta ~ alpha - 90 deg
    m = wamira_like.mass_properties()["mass_kg"]
    D = 0.5 * spin["rho_kgpm3"] * spin["V_mps"] ** 2 * params.S_m2 * spin["CD"]
    assert abs(D - m * calibration.G0 * np.cos(spin["sigma_rad"])) < 1e-3 * m * calibration.G0
    assert abs(rad2deg(spin["theta_rad"] - (spin["alpha_rad"] - np.pi / 2))) < 3.0


def test_glide_trim(params):
    """90 kt TAS, 10 000 ft, zero thrust: alpha 7-9.5 deg, gamma -8..-5.5 deg, small
    up-elevator, and the asymmetry needs small lateral control offsets with the report's signs
    (targets.GLIDE_LATERAL_BANDS: rudder 0..+4 deg, aileron -4..0 deg). The rudder band is the
    calibration's target on the tables the aircraft flies (``targets.glide_values``); the strip model
    itself trims near them (the tables come from its 5-deg tunnel grid): on the v6 set rudder -0.34 deg
    against the tables' +0.16 deg, aileron -1.93 deg against -3.03 deg (bound 1.5 deg)."""
    from spin_ocp.aircraft import load_aircraft
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.synthetic.targets import GLIDE_LATERAL_BANDS as L
    from spin_ocp.synthetic.targets import glide_values

    g = calibration.glide_trim(params, 90 * calibration.KT, 10000 * FT)
    assert g["success"]
    assert 7.0 <= rad2deg(g["alpha_rad"]) <= 9.5
    assert -8.0 <= rad2deg(g["gamma_rad"]) <= -5.5
    assert -6.0 <= rad2deg(g["de_rad"]) <= 0.0
    assert L["da_deg"][0] <= rad2deg(g["da_rad"]) < L["da_deg"][1]
    tables = glide_values(SpinModel(load_aircraft("wamira_like")))
    assert L["dr_deg"][0] < tables["dr_deg"] <= L["dr_deg"][1]
    assert L["da_deg"][0] <= tables["da_deg"] < L["da_deg"][1]
    assert abs(rad2deg(g["dr_rad"]) - tables["dr_deg"]) < 1.5
    assert abs(rad2deg(g["da_rad"]) - tables["da_deg"]) < 1.5
    # with the asymmetry removed the glide is symmetric
    gs = calibration.glide_trim(params.symmetric(), 90 * calibration.KT, 10000 * FT)
    assert max(abs(gs["da_rad"]), abs(gs["dr_rad"]), abs(gs["beta_rad"])) < 1e-8


def test_port_spin_mirrors_starboard_spin_when_symmetric(sym):
    """With the asymmetry removed, full port rudder gives the mirror image of the starboard
    spin: same alpha, V, theta; opposite beta, Omega, phi."""
    alt = 10000 * FT
    stbd = calibration.spin_trim(sym, R(-25), R(-25), 0.0, alt)
    port = calibration.spin_trim(sym, R(-25), R(25), 0.0, alt,
                                 guess=stbd["x"] * np.array([1, 1, -1, -1, 1, -1]))
    assert stbd["success"] and port["success"]
    np.testing.assert_allclose(port["x"], stbd["x"] * np.array([1, 1, -1, -1, 1, -1]),
                               rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(np.sort(port["eigenvalues"].real),
                               np.sort(stbd["eigenvalues"].real), atol=1e-5)


def test_cg_shift_is_a_moment_transfer_at_zero_rates():
    """Moving the c.g. aft by d (``cg_frac_cbar``) moves the whole airframe forward relative to it:
    at zero body rates the forces are unchanged and the moments change by r x F with r = (d, 0, 0)."""
    from spin_ocp.synthetic.strip_model import StripParameters, body_coefficients

    p0 = StripParameters()
    p1 = p0.replace(cg_frac_cbar=p0.cg_frac_cbar + 0.08)
    d = 0.08 * p0.mac_m
    a = np.radians(np.array([4.0, 12.0, 25.0, 50.0, 70.0]))
    beta, de, dr, da = np.radians(6.0), np.radians(-10.0), np.radians(15.0), np.radians(5.0)
    z = np.zeros_like(a)
    C0 = body_coefficients(p0, a, beta + z, z, z, z, de + z, dr + z, da + z)
    C1 = body_coefficients(p1, a, beta + z, z, z, z, de + z, dr + z, da + z)
    np.testing.assert_allclose(C1[:, :3], C0[:, :3], atol=1e-12)
    np.testing.assert_allclose(C1[:, 3], C0[:, 3], atol=1e-12)  # r parallel to x: no rolling moment
    np.testing.assert_allclose(C1[:, 4], C0[:, 4] - d / p0.cbar_m * C0[:, 2], atol=1e-12)
    np.testing.assert_allclose(C1[:, 5], C0[:, 5] + d / p0.b_m * C0[:, 1], atol=1e-12)
