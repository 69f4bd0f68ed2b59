"""NASA GTM T2 importer: conversion, provenance, sign conventions, robustness.

Needs NASA's ``T2_polynomial_aerodatabase.mat`` (nasa/GTM_DesignSim, NOSA 1.3), looked for in
``$SPIN_OCP_GTM_DIR`` and in ``shared/data/gtm_t2`` beside the repository; every test skips
without it. Converted output goes to pytest's tmp folders only, never into the repository.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.errors import SpinOcpError, TableError
from spin_ocp.units import DEG, FT

REPO = Path(__file__).resolve().parents[1]
MAT_NAME = "T2_polynomial_aerodatabase.mat"


def _find_mat():
    dirs = [os.environ.get("SPIN_OCP_GTM_DIR"), REPO.parent / "shared" / "data" / "gtm_t2"]
    for d in dirs:
        if d and (Path(d) / MAT_NAME).is_file():
            return Path(d) / MAT_NAME
    return None


MAT = _find_mat()
pytestmark = pytest.mark.skipif(
    MAT is None, reason=f"NASA's {MAT_NAME} not found (set SPIN_OCP_GTM_DIR to its folder, or put it in "
                        f"{REPO.parent / 'shared' / 'data' / 'gtm_t2'}); get it from nasa/GTM_DesignSim")

M = np.array([1, -1, 1, -1, 1, -1], float)  # spin symmetry: lateral coefficients odd


@pytest.fixture(scope="module")
def raw():
    """NASA's tables straight from the .mat (independent of the importer)."""
    from scipy.io import loadmat

    return loadmat(str(MAT), squeeze_me=True, struct_as_record=False)


def rgi(raw, name, axes, **point):
    """Multilinear value of NASA's table ``name`` (independent evaluation)."""
    from scipy.interpolate import RegularGridInterpolator

    s = raw[name]
    f = RegularGridInterpolator([np.asarray(getattr(s, a), float) for a in axes], np.asarray(s.data, float))
    return f([[point[a] for a in axes]])[0]


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    from spin_ocp.importers import import_gtm

    out = tmp_path_factory.mktemp("gtm") / "gtm_t2"
    return import_gtm(MAT, out)


@pytest.fixture(scope="module")
def aircraft(imported):
    import spin_ocp

    return spin_ocp.load_aircraft(imported)


def idx(bp, value_deg, scale=DEG):
    i = int(np.argmin(np.abs(np.asarray(bp) - value_deg * scale)))
    assert abs(bp[i] - value_deg * scale) < 1e-9, (value_deg, bp)
    return i


def to_cg(C):
    """Independent moment transfer 25 % MAC -> c.g. 21.99 % MAC with r x F (dimensionless)."""
    cbar, b = 0.9153 * FT, 6.8488 * FT
    r = np.array([-(0.25 - 0.2199) * cbar, 0.0, (-0.9401 + 0.9761) * FT])  # reference seen from c.g.
    F, Mref = C[:3], C[3:] * np.array([b, cbar, b])
    return np.concatenate([F, (Mref + np.cross(r, F)) / np.array([b, cbar, b])])


def gtm_base(raw, de, dr, beta, alpha, w):
    """NASA's total at the moment reference, negative rudder only."""
    C = rgi(raw, "C6_bas", ("alpha", "beta"), alpha=alpha, beta=beta).copy()
    C += rgi(raw, "dC6_w", ("alpha", "what", "beta"), alpha=alpha, what=w, beta=beta)
    C[[0, 2, 4]] += rgi(raw, "dC3_ele", ("alpha", "beta", "stab", "elev"), alpha=alpha, beta=beta, stab=0, elev=de)
    assert dr <= 0
    C += rgi(raw, "dC6_rud", ("alpha", "beta", "rud"), alpha=alpha, beta=beta, rud=dr)
    return C


def test_import_writes_folder_and_loads(imported, aircraft):
    for name in ("aircraft.toml", "metadata.toml", "NOSA_NOTICE.md", "CHANGELOG.md"):
        assert (imported / name).is_file(), name
    assert aircraft.synthetic is False
    assert aircraft.damping == "full"
    g = aircraft.geometry
    assert g.S_m2 == pytest.approx(5.9018 * FT**2) and g.b_m == pytest.approx(6.8488 * FT)
    assert g.cbar_m == pytest.approx(0.9153 * FT)
    assert aircraft.mass.mass_kg == pytest.approx(57.75 * 0.45359237)
    assert aircraft.mass.Ixz == pytest.approx(0.274 * 1.3558179483314004)
    assert aircraft.mass.Ixz > 0  # product of inertia of I = [[Ixx, 0, -Ixz], ...]
    assert aircraft.mass.inertia[0, 2] < 0
    lim = aircraft.controls.limits
    assert np.allclose(np.degrees(lim["de"]), (-30, 20)) and np.allclose(np.degrees(lim["dr"]), (-45, 45))
    assert np.allclose(np.degrees(lim["da"]), (-30, 30))
    db = aircraft.database
    assert db.damping_full and db.base.shape[-1] == 6


def test_provenance_notice_and_changelog(imported):
    notice = (imported / "NOSA_NOTICE.md").read_text()
    assert "NASA Open Source Agreement" in notice and "1.3" in notice
    assert ("Copyright 2009 United States Government as represented by the Administrator of the National "
            "Aeronautics and Space Administration. No copyright is claimed in the United States under Title 17, "
            "U.S. Code. All Other Rights Reserved.") in notice
    log = (imported / "CHANGELOG.md").read_text()
    for word in ("section 3C", "mirrored", "right aileron", "slope at zero", "25 % MAC", "Units"):
        assert word in log, word
    meta = tomllib.loads((imported / "metadata.toml").read_text())
    assert meta["source_sha256"] == "7f34845a54bcecdd788f91226b6be6b386612b3cb691a42538854b4c49466f5c"
    assert meta["source_sha256_matches_known"] is True
    assert meta["source_commit"] == "9717143270144aca1f5d38d7c24c0fce678d1589"
    assert "GTM_DesignSim" in meta["source_repository"] and "NOSA" in meta["licence"]
    first = next((imported / "processed").glob("base_*.csv")).read_text().splitlines()[:3]
    assert any("NOSA" in ln for ln in first)


@pytest.mark.parametrize("de,dr,beta,alpha,w", [
    (0, 0, 0, 4, 0.0), (-10, -30, -8, 24, 0.3), (20, -45, 12, 50, -0.15), (-30, -10, -45, 85, 0.5),
    (10, 0, 30, 2, -0.5),  # alpha 2 deg lies between dC6_w breakpoints: linear there
])
def test_base_reproduces_gtm(raw, aircraft, de, dr, beta, alpha, w):
    db = aircraft.database
    de_bp, dr_bp, b_bp, a_bp, w_bp = db.base_breakpoints
    got = db.base[idx(de_bp, de), idx(dr_bp, dr), idx(b_bp, beta), idx(a_bp, alpha), idx(w_bp, w, 1.0)]
    want = to_cg(gtm_base(raw, de, dr, beta, alpha, w))
    assert np.allclose(got, want, atol=1e-9, rtol=1e-8)
    # the smooth CasADi model goes through the data base's nodes
    model = aircraft.aero.rotary(de * DEG, dr * DEG, 0.0, beta * DEG, alpha * DEG, w)
    assert np.allclose(np.asarray(model).ravel(), want, atol=1e-7)


def test_aileron_reproduces_gtm(raw, aircraft):
    db = aircraft.database
    da_bp, a_bp, w_bp = db.aileron_breakpoints
    for da, alpha in ((20, 4), (-10, 30), (30, 60)):
        right = rgi(raw, "dC6_ail", ("alpha", "beta", "ail"), alpha=alpha, beta=0, ail=da)
        left = M * rgi(raw, "dC6_ail", ("alpha", "beta", "ail"), alpha=alpha, beta=0, ail=-da)
        for j in range(len(w_bp)):  # no Omega* dependence
            assert np.allclose(db.aileron[idx(da_bp, da), idx(a_bp, alpha), j], to_cg(right + left), atol=1e-10)
    assert np.all(db.aileron[idx(da_bp, 0)] == 0.0)


def test_damping_is_slope_at_zero_rate(raw, aircraft):
    db = aircraft.database
    a_bp = db.damping_breakpoints[0]
    D = db.damping  # (alpha, omega, 9): Clp Clq Clr Cmp Cmq Cmr Cnp Cnq Cnr
    cbar, b = 0.9153, 6.8488
    dx, dz = -(0.25 - 0.2199) * cbar, -0.9401 + 0.9761  # ft, reference seen from the c.g.

    def slope(name, ax, alpha, step):
        hi = rgi(raw, name, ("alpha", ax), alpha=alpha, **{ax: step})
        lo = rgi(raw, name, ("alpha", ax), alpha=alpha, **{ax: -step})
        return (hi - lo) / (2 * step)

    for alpha in (4, 20, 45):
        i = idx(a_bp, alpha)
        p, r, q = slope("dC3_p", "phat", alpha, 0.009), slope("dC3_r", "rhat", alpha, 0.009), \
            slope("dC3_q", "qhat", alpha, 0.0013)
        assert np.allclose(D[i, :, 0], p[1] - dz / b * p[0])  # Clp
        assert np.allclose(D[i, :, 2], r[1] - dz / b * r[0])  # Clr
        assert np.allclose(D[i, :, 4], q[2] + dz / cbar * q[0] - dx / cbar * q[1])  # Cmq
        assert np.allclose(D[i, :, 6], p[2] + dx / b * p[0])  # Cnp
        assert np.allclose(D[i, :, 8], r[2] + dx / b * r[0])  # Cnr
    assert np.all(D[..., [1, 3, 5, 7]] == 0)
    # beyond dC3_q's last alpha (50 deg) the value is held
    assert np.allclose(D[idx(a_bp, 85), :, 4], D[idx(a_bp, 50), :, 4])
    # at low alpha the tables are damping: Clp < 0, Cmq < 0, Cnr < 0
    i = idx(a_bp, 4)
    assert D[i, 0, 0] < 0 and D[i, 0, 4] < 0 and D[i, 0, 8] < 0


def coeffs(aircraft, de=0.0, dr=0.0, da=0.0, beta=0.0, alpha=4.0, w=0.0):
    return np.asarray(aircraft.aero.rotary(de * DEG, dr * DEG, da * DEG, beta * DEG, alpha * DEG, w)).ravel()


def test_sign_conventions(aircraft):
    c0 = coeffs(aircraft)
    # spin_ocp dr = -25 deg: trailing edge to starboard, side force to port, nose right
    dCr = coeffs(aircraft, dr=-25) - c0
    assert dCr[1] < 0 and dCr[5] > 0  # Cn_dr < 0
    assert (coeffs(aircraft, dr=25) - c0)[5] < 0
    # spin_ocp da > 0: right aileron down, left up: rolls left, Cl_da < 0
    assert (coeffs(aircraft, da=20) - c0)[3] < 0
    # elevator trailing edge down: nose down
    assert (coeffs(aircraft, de=10) - c0)[4] < 0
    # static lateral stability at low alpha: Cn_beta > 0, Cl_beta < 0, Cy_beta < 0
    dCb = coeffs(aircraft, beta=4) - c0
    assert dCb[5] > 0 and dCb[3] < 0 and dCb[1] < 0
    # rotation about the velocity at low alpha is roll: roll damping
    assert (coeffs(aircraft, w=0.15) - c0)[3] < 0
    # the c.g. ahead of the moment reference: Cm at the c.g. = Cm(25 % MAC) + 0.0301 CZ + 0.0393 CX
    idx(aircraft.database.base_breakpoints[3], 4)  # alpha 4 deg is a node
    assert c0[4] == pytest.approx(0.0460 + 0.0301 * c0[2] + 0.0393 * c0[0], abs=2e-4)


def test_generated_positive_rudder_is_spin_symmetric(aircraft, raw):
    db = aircraft.database
    de_bp, dr_bp, b_bp = db.base_breakpoints[:3]
    j0 = idx(dr_bp, 0)
    for dr in (10, 30, 45):
        jp, jm = idx(dr_bp, dr), idx(dr_bp, -dr)
        for k, beta in enumerate(b_bp):
            km = idx(b_bp, -beta / DEG)
            pos = db.base[:, jp, k] - db.base[:, j0, k]
            neg = db.base[:, jm, km] - db.base[:, j0, km]
            assert np.allclose(pos, M * neg, atol=1e-8)  # CSV: 10 significant digits
    # and directly against NASA's negative-rudder table
    want = M * rgi(raw, "dC6_rud", ("alpha", "beta", "rud"), alpha=30, beta=8, rud=-30)
    got = db.base[idx(de_bp, 0), idx(dr_bp, 30), idx(b_bp, -8)] - db.base[idx(de_bp, 0), j0, idx(b_bp, -8)]
    assert np.allclose(got[idx(db.base_breakpoints[3], 30), 0], to_cg(want), atol=1e-10)
    # aileron increments obey the same map
    da_bp = db.aileron_breakpoints[0]
    for da in (10, 20, 30):
        assert np.allclose(db.aileron[idx(da_bp, -da)], M * db.aileron[idx(da_bp, da)], atol=1e-8)


def test_truncated_random_missing_and_incomplete_files(tmp_path):
    from scipy.io import savemat

    from spin_ocp.importers import import_gtm, read_gtm_mat

    data = MAT.read_bytes()
    half = tmp_path / "half.mat"
    half.write_bytes(data[: len(data) // 2])
    noise = tmp_path / "noise.mat"
    noise.write_bytes(np.random.default_rng(0).bytes(4096))
    for bad in (half, noise):
        with pytest.raises(TableError, match=str(bad.name)):
            read_gtm_mat(bad)
    with pytest.raises(TableError, match="file not found"):
        import_gtm(tmp_path / "absent.mat", tmp_path / "out")
    lacking = tmp_path / "lacking.mat"
    savemat(lacking, {"ver": "test", "dC6_w": {"data": np.zeros((2, 2, 2, 6)), "alpha": [0, 1],
                                               "what": [0, 1], "beta": [0, 1]}})
    with pytest.raises(TableError, match="missing table 'C6_bas'"):
        import_gtm(lacking, tmp_path / "out2")
    assert not (tmp_path / "out2").exists() and not (tmp_path / "out").exists()


def test_checksum_mismatch_warns_not_fails(raw, tmp_path):
    from scipy.io import savemat

    from spin_ocp.importers import GtmChecksumWarning, read_gtm_mat
    from spin_ocp.importers.gtm import REQUIRED

    tables = {}
    for name, (axes, _) in REQUIRED.items():
        s = raw[name]
        tables[name] = {"data": s.data, **{a: np.asarray(getattr(s, a), float) for a in axes}}
    copy = tmp_path / "resaved.mat"
    savemat(copy, {"ver": "resaved", **tables})
    with pytest.warns(GtmChecksumWarning, match="sha256"):
        gtm = read_gtm_mat(copy)
    assert np.array_equal(gtm["C6_bas"].data, raw["C6_bas"].data)


def test_refuses_output_inside_repository_and_existing(imported):
    from spin_ocp.importers import import_gtm
    from spin_ocp.results import OutputExistsError

    target = REPO / "tables" / "gtm_t2_should_not_exist"
    with pytest.raises(SpinOcpError, match="NOSA"):
        import_gtm(MAT, target)
    assert not target.exists()
    with pytest.raises(OutputExistsError, match="--force"):
        import_gtm(MAT, imported)


def test_nothing_written_under_repository(imported):
    assert not imported.resolve().is_relative_to(REPO)
    skip = {".git", ".pytest_cache", "__pycache__", ".venv", "node_modules"}
    found = []
    for root, dirs, files in os.walk(REPO):
        # virtual environments (CI's .venv-ci holds scipy's own test .mat files) are not the repository's
        dirs[:] = [d for d in dirs if d not in skip and not d.startswith(".venv")
                   and not (Path(root) / d / "pyvenv.cfg").exists()]
        found += [Path(root) / f for f in files if f == "NOSA_NOTICE.md" or f.endswith(".mat")
                  or f.startswith("base_de") and "gtm" in root.lower()]
    assert found == []


def test_cli_import(tmp_path, capsys):
    from spin_ocp.cli import main

    out = tmp_path / "cli_gtm"
    assert main(["import", "gtm", str(MAT), "--out", str(out)]) == 0
    assert (out / "aircraft.toml").is_file() and "NOSA" in capsys.readouterr().out
    assert main(["import", "gtm", str(MAT), "--out", str(out)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err
    assert main(["import", "gtm", str(MAT), "--out", str(out), "--force"]) == 0
    assert main(["import", "gtm", str(tmp_path / "nope.mat"), "--out", str(tmp_path / "x")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_rectilinear_trim_near_stall(aircraft):
    """Integration with spin_ocp.trim (skips while that module is not there)."""
    trim = pytest.importorskip("spin_ocp.trim")
    if not hasattr(trim, "rectilinear_trim"):
        pytest.skip("spin_ocp.trim.rectilinear_trim not available yet")
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.units import KT

    tr = trim.rectilinear_trim(SpinModel(aircraft), 60 * KT, 0.0, thrust=0.0)
    assert tr.success
    assert 8 < np.degrees(tr.alpha) < 11 and -8 < np.degrees(tr.gamma) < -4
    assert abs(np.degrees(tr.dr)) < 0.01 and abs(np.degrees(tr.da)) < 0.01  # symmetric data


# ---- toolchain on the GTM: continuation in rudder, NASA's target with free controls ---------------
@pytest.fixture(scope="module")
def gtm_spin(aircraft):
    """The stable steep left spin at de -30, dr +30, da +30 deg, 4000 ft (docs/gtm.md)."""
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.spin.modes import ModeFinder, find_spin_modes

    model = SpinModel(aircraft)
    finder = ModeFinder(model)
    u = np.array([-30 * DEG, 30 * DEG, 30 * DEG, 0.0])
    modes = find_spin_modes(model, u, 4000 * FT, finder=finder)
    stable = [m for m in modes if m.stable]
    assert len(stable) == 1
    return model, finder, u, stable[0]


def test_spin_mode_stable_steep_left_spin(gtm_spin):
    _, _, _, m = gtm_spin
    assert m.Omega < 0 and m.p < 0 and m.r < 0  # left spin, as NASA's target
    assert np.degrees(m.alpha) == pytest.approx(22.66, abs=0.05) and m.V == pytest.approx(40.2, abs=0.1)
    assert np.degrees(m.beta) == pytest.approx(-15.50, abs=0.05) and max(m.eigenvalues.real) < 0


def test_continuation_in_rudder(gtm_spin):
    from spin_ocp.spin.continuation import continue_spin
    from spin_ocp.spin.trim import spin_trim

    model, finder, u, m = gtm_spin
    br = continue_spin(model, u, 4000 * FT, m.z, param="dr", mu_end=0.0, finder=finder)
    assert br.stop_reason == "reached the end value" and br.mu[-1] == 0.0
    assert np.all(br.residual_norm <= 1e-9)
    assert np.all(np.diff(br.mu) < 0)  # no fold between +30 and 0 deg
    # the spin flattens to a faster, lower-alpha, larger-sideslip rotation and stays stable
    assert np.degrees(br.z[-1, 1]) == pytest.approx(16.5, abs=0.3) and br.stable[-1]
    assert np.degrees(br.z[-1, 2]) < -20
    # pointwise trim at a mid-branch rudder, from a perturbed branch point, lands on the branch
    i = int(np.argmin(np.abs(br.mu - 15 * DEG)))
    uu = u.copy()
    uu[1] = br.mu[i]
    mode = spin_trim(model, uu, 4000 * FT, br.z[i] * (1 + 0.01 * np.array([1, -1, 1, 1, -1, 1])),
                     trimmer=finder.trimmer)
    assert np.allclose(mode.z, br.z[i], atol=1e-7)


def test_nasa_target_with_free_controls(aircraft):
    """Steady spin nearest NASA's piloted target with (de, dr, da) free: docs/gtm.md numbers."""
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.importers.gtm import target_spin_trim

    model = SpinModel(aircraft)
    r = target_spin_trim(model, match="rates")
    assert r["residual_norm"] <= 1e-9 and r["status"] == "Solve_Succeeded"
    d = r["deviation"]
    assert abs(d["alpha_deg"]) < 1.5 and abs(d["beta_deg"]) < 0.6 and abs(d["V_mps"]) < 3.0
    assert abs(d["Omega_radps"]) < 0.02 and d["rate_direction_deg"] < 1.5
    assert r["target"]["V"] == pytest.approx(38.57, abs=0.01)  # 70.66 kt EAS at 4000 ft ISA
    de, dr, da = np.degrees(r["u"][:3])
    lim = aircraft.controls.limits
    assert np.all(r["u"][:3] >= [lim[n][0] - 1e-9 for n in ("de", "dr", "da")])
    assert dr > 30 and da > 5 and de > -10  # pro-spin rudder, ailerons with the spin, elevator near neutral


def test_recovery_ocp_from_stable_spin(aircraft):
    """problems/gtm_recovery.toml at N = 20 (RK4, 4 substeps): converges, beats the standard
    recovery, and the adaptive re-simulation reproduces it (docs/gtm.md, ~40 s)."""
    from spin_ocp.recovery import load_recovery_problem, solve_recovery

    pr = load_recovery_problem(REPO / "problems" / "gtm_recovery.toml", aircraft=aircraft).with_options(N=20)
    res = solve_recovery(pr, progress=None)
    assert res.ipopt_status == "Solve_Succeeded"
    std = res.baselines["standard"].altitude_lost_m
    assert res.altitude_lost_m < 0.8 * std  # 136 m vs 228 m
    assert res.trusted, res.resimulation_check()[1]
    assert abs(res.x[-1, 5]) <= 0.1 + 1e-6 and np.degrees(res.x[-1, 1]) <= 12 + 1e-6


@pytest.mark.slow
def test_spin_modes_on_nasa_data_show_no_table1_block(imported, tmp_path, capsys):
    """The GTM does not declare the report's comparison: even at the report's Table-1 controls the
    command prints a plain modes table, and its data line is NASA's statement, not 'SYNTHETIC'."""
    import json

    from spin_ocp.cli import main

    out = tmp_path / "gtm_modes"
    assert main(["spin-modes", "--aircraft", str(imported), "--de", "-25", "--dr", "-25", "--da", "0",
                 "--altitude-ft", "4000", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "FDSM" not in text and "Ref. 5" not in text and "Table 1" not in text and "SYNTHETIC" not in text
    assert "data: Converted NASA GTM T2" in text and "de -25 dr -25 da 0 deg" in text
    assert not (out / "table1.json").exists() and not (out / "table1.md").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["data_statement"].startswith("Converted NASA GTM T2") and "SYNTHETIC" not in summary["data"]
