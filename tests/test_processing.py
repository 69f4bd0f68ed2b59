"""Report section 3.3 processing: on a fake analytic raw set (exact answers known) and on the
synthetic wamira_like strip-theory model (spin_ocp.synthetic), against its direct full grid."""

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.aerodata.database import load_database
from spin_ocp.aerodata.processing import MIRROR_SIGN, build_tables, process, read_raw_runs
from spin_ocp.aerodata.tables import FORCE_MOMENT, write_block
from spin_ocp.errors import TableError

from csv_tables import assert_same_table  # tests/csv_tables.py
from spin_ocp.units import DEG

REPO = Path(__file__).resolve().parent.parent
ALPHA_DEG = np.arange(0.0, 91.0, 10.0)
OMEGA = np.round(np.linspace(-0.6, 0.6, 11), 10)
# the report's test matrix (de, dr, da) deg -> beta deg
ZERO_AIL = [(-25, -25), (-25, 0), (0, -25), (0, 0), (0, 25), (23, 0), (23, 25)]
WITH_AIL = [(-25, 0, 18), (-25, -25, -18), (-25, -25, 18), (0, -25, 18), (0, 25, -18), (23, -25, 18),
            (-25, 25, -18)]
MATRIX = {(de, dr, 0): ((-10, 0, 10) if (de, dr) == (0, 0) else (-10, 0)) for de, dr in ZERO_AIL}
MATRIX.update({c: (-10, 0) for c in WITH_AIL})


# ------------------------------------------------------------------ fake analytic raw set
def fake(de, dr, da, beta, a, om, coupling=0.0, asym=0.0):
    """Spin-symmetric analytic coefficients (SI); the aileron enters additively and independent
    of de, dr, beta unless ``coupling``; ``asym`` adds a constant to the lateral coefficients."""
    s, c = np.sin(a), np.cos(a)
    cx = -0.05 - 0.3 * s**2 + 0.02 * de + 0.1 * dr * om + 0.2 * beta**2 + 0.05 * da * om
    cz = -2.0 * s * c + 0.3 * de + 0.4 * om * beta + 0.1 * da * om * c + coupling * de * da * om
    cm = -0.5 * s - 0.8 * de + 0.05 * dr * beta + 0.02 * da * om
    cy = 0.3 * beta + 0.1 * dr + 0.2 * om * s + 0.05 * da + asym
    cl = -0.1 * beta + 0.2 * om * c + 0.15 * da + 0.02 * dr * om**2 + asym
    cn = 0.05 * beta - 0.1 * dr + 0.05 * om + 0.01 * da * a + coupling * de * da + asym
    return np.stack(np.broadcast_arrays(cx, cy, cz, cl, cm, cn), axis=-1)


def write_fake(folder, matrix=MATRIX, omega=OMEGA, **kw):
    folder = Path(folder)
    A, W = np.meshgrid(ALPHA_DEG * DEG, omega, indexing="ij")
    for (de, dr, da), betas in matrix.items():
        for b in betas:
            C = fake(de * DEG, dr * DEG, da * DEG, b * DEG, A, W, **kw)
            write_block(folder / f"de{de:+03d}_dr{dr:+03d}_da{da:+03d}_beta{b:+03d}.csv",
                        {"de": de, "dr": dr, "da": da, "beta": b}, ALPHA_DEG * DEG, omega,
                        {n: C[..., k] for k, n in enumerate(FORCE_MOMENT)}, "# FAKE test data")
    damp = {n: (k + 1) * 0.01 * np.cos(A) + 0 * W for k, n in
            enumerate(("Clp", "Clq", "Clr", "Cmp", "Cmq", "Cmr", "Cnp", "Cnq", "Cnr"))}
    write_block(folder / "damping.csv", {}, ALPHA_DEG * DEG, omega, damp, "FAKE")
    return folder


def fake_grid(**kw):
    g = [np.array([-25.0, 0, 23]), np.array([-25.0, 0, 25]), np.array([-10.0, 0, 10])]
    de, dr, be, a, om = np.meshgrid(*(x * DEG for x in g), ALPHA_DEG * DEG, OMEGA, indexing="ij")
    return fake(de, dr, 0.0, be, a, om, **kw)


def test_fake_processing_is_exact(tmp_path):
    db, rep = process(write_fake(tmp_path))
    # files carry 10 significant digits: that is the only error when the aileron is decoupled
    assert np.max(np.abs(db.base - fake_grid())) < 1e-9
    A, W = np.meshgrid(ALPHA_DEG * DEG, OMEGA, indexing="ij")
    for i, da in enumerate((-18, 0, 18)):
        want = fake(0, 0, da * DEG, 0, A, W) - fake(0, 0, 0, 0, A, W)
        assert np.max(np.abs(db.aileron[i] - want)) < 1e-9
    assert np.all(db.aileron[1] == 0.0) and db.damping.shape == (10, 11, 9) and db.damping_full
    assert sorted((r["de_deg"], r["dr_deg"], r["from_da_deg"]) for r in rep["reconstructed_configs"]) == \
        [(-25.0, 25.0, -18.0), (23.0, -25.0, 18.0)]
    assert len(rep["generated_configs_deg"]) == 9
    assert rep["aileron_pairs_deg"]["+18"] == [[-25.0, -25.0], [-25.0, 0.0], [0.0, -25.0]]
    assert rep["aileron_pairs_deg"]["-18"] == [[-25.0, -25.0], [0.0, 25.0]]
    assert max(rep["beta_positive_measured_minus_mapped_max_abs"]["de+0_dr+0_beta+10"].values()) < 1e-9
    json.dumps(rep)  # JSON-friendly


def test_fake_coupling_spread_and_asymmetry_are_reported(tmp_path):
    k, a = 0.05, 0.003
    db, rep = process(write_fake(tmp_path, coupling=k, asym=a))
    # +18 pairs have de in {-25, -25, 0}: the spread of dCn = k de da is k * 25 deg * 18 deg
    assert rep["aileron_pair_spread_max_abs"]["+18"]["Cn"] == pytest.approx(k * 25 * 18 * DEG**2, rel=1e-6)
    assert rep["aileron_pair_spread_max_abs"]["+18"]["Cy"] < 1e-9
    # a constant lateral asymmetry a: measured - mapped = 2a in Cy, Cl, Cn, nothing in Cx, Cz, Cm
    d = rep["beta_positive_measured_minus_mapped_max_abs"]["de+0_dr+0_beta+10"]
    for c in ("Cy", "Cl", "Cn"):
        assert d[c] == pytest.approx(2 * a, abs=1e-8)
    for c in ("Cx", "Cz", "Cm"):
        assert d[c] < 1e-9
    db_meas, rep_meas = process(tmp_path, positive_beta="measured")
    k10 = 2
    assert np.max(np.abs(db_meas.base[1, 1, k10] - fake_grid(coupling=k, asym=a)[1, 1, k10])) < 1e-9
    assert np.max(np.abs(db.base[1, 1, k10] - db_meas.base[1, 1, k10])) == pytest.approx(2 * a, abs=1e-8)
    assert rep_meas["positive_beta"] == "measured"
    with pytest.raises(ValueError, match="positive_beta"):
        process(tmp_path, positive_beta="average")


def test_asymmetric_omega_grid_is_refused(tmp_path):
    write_fake(tmp_path, omega=np.array([-0.6, -0.3, 0.0, 0.2, 0.6]))
    with pytest.raises(TableError, match="omega_star breakpoints .* not symmetric about 0") as e:
        process(tmp_path)
    assert "raw run" in str(e.value) and ".csv" in str(e.value)


def test_duplicate_raw_configuration_is_refused(tmp_path):
    write_fake(tmp_path)
    shutil.copy(tmp_path / "de+00_dr+00_da+00_beta+00.csv", tmp_path / "copy_of_zero.csv")
    with pytest.raises(TableError, match=r"duplicate configuration .*\(0.0, 0.0, 0.0, 0.0\) deg, also in") as e:
        read_raw_runs(tmp_path)
    assert "copy_of_zero.csv" in str(e.value) and "raw run" in str(e.value)


def test_missing_raw_configuration_column(tmp_path):
    write_block(tmp_path / "run.csv", {"de": 0, "dr": 0, "beta": 0}, ALPHA_DEG * DEG, OMEGA,
                {c: np.zeros((10, 11)) for c in FORCE_MOMENT}, "x")
    with pytest.raises(TableError, match=r"run.csv: table 'raw run': missing configuration column\(s\) \['da_deg'\]"):
        read_raw_runs(tmp_path)


def test_unrepairable_matrix_names_the_gap(tmp_path):
    m = {k: v for k, v in MATRIX.items() if k != (23, -25, 18)}
    with pytest.raises(TableError, match=r"cannot complete the de x dr x beta grid.*\(23.0, -25.0, -10.0\)"):
        process(write_fake(tmp_path, matrix=m))


# ------------------------------------------------------------------ synthetic strip-theory model
from spin_ocp.synthetic import wamira_like as wl  # noqa: E402


def _quiet(fn, *a, **kw):
    # the strip model evaluates both branches of np.where; silence only that numpy warning
    with np.errstate(invalid="ignore"):
        return fn(*a, **kw)


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    """(params, db, report, full_grid, asym names) for the shipped parameters ("default"), the same
    without any asymmetry ("sym"), with only the shipped constant offsets asym_* ("const": the wing
    rigging asymmetry removed), and with deliberately visible constant offsets only ("asym")."""
    out = {}
    p0 = wl.default_parameters()
    names = [f.name for f in dataclasses.fields(p0) if f.name.startswith("asym_")]
    sym = p0.symmetric()
    cases = (("default", p0), ("sym", sym), ("const", dataclasses.replace(p0, wing_rig_asym_rad=0.0)),
             ("asym", dataclasses.replace(sym, **dict(zip(names, (0.004, -0.002, 0.003))))))
    for tag, p in cases:
        d = tmp_path_factory.mktemp(f"raw_{tag}")
        _quiet(wl.write_raw_runs, d, params=p)
        db, rep = process(d)
        out[tag] = (p, db, rep, _quiet(wl.full_grid, params=p), names)
    return out


# Measured with the shipped strip-model parameters (v6: asym_Cl = -0.0025, asym_Cn = -0.0018, wing
# rigging asymmetry 1.0 deg), base (da = 0) vs full_grid, max |error| over (de, dr, alpha, Omega*):
#     beta <= 0:  Cx 1.4e-2, Cy 1.3e-2, Cz 6.2e-2, Cl 2.3e-2, Cm 1.3e-2, Cn 5.5e-3
#     beta = +10: Cx 2.3e-2, Cy 3.0e-2, Cz 1.0e-1, Cl 4.6e-2, Cm 2.0e-2, Cn 8.6e-3
# (v5, asym_Cl -0.0018, asym_Cn -0.0010, rigging 0.91 deg: Cz 5.8e-2 / 9.1e-2, Cl 2.1e-2 / 4.1e-2)
# and only in the two reconstructed configurations (23, -25), (-25, 25) at beta = -10 (the
# measured ones match to file rounding, ~1e-9). That is the report's own assumption failing:
# dC(da) is taken at beta = 0 (and averaged over (de, dr)), and the model's aileron increment
# changes with beta. At beta = +10 the blocks are mirror images, which drop the asymmetries (the
# rigging's too, which is not a constant offset). Bounds = about 2x the measured error.
BASE_TOL = {"Cx": 0.03, "Cy": 0.025, "Cz": 0.12, "Cl": 0.045, "Cm": 0.025, "Cn": 0.011}
MIRRORED_TOL = {"Cx": 0.045, "Cy": 0.055, "Cz": 0.18, "Cl": 0.085, "Cm": 0.035, "Cn": 0.015}
# aileron increments at beta = 0 vs full_grid[da] - full_grid[0] for each (de, dr): measured
# 8e-10 (the model's beta = 0 increment does not depend on de, dr); bound with room for modest
# coupling, still well below the increments themselves (Cz up to 0.15, Cl up to 0.1).
AIL_TOL = 0.01
FILE_ROUNDING = 1e-8  # files carry 10 significant digits; coefficients are O(1)


def test_processing_reproduces_full_grid(synthetic):
    _, db, rep, G, _ = synthetic["default"]
    err = np.abs(db.base - G[:, :, 1])
    neg, pos = err[:, :, :2].reshape(-1, 6).max(axis=0), err[:, :, 2].reshape(-1, 6).max(axis=0)
    for n, c in enumerate(FORCE_MOMENT):
        assert neg[n] < BASE_TOL[c], (c, neg[n])
        assert pos[n] < MIRRORED_TOL[c], (c, pos[n])
    # exact (file rounding) wherever the block was measured at da = 0 with beta <= 0
    for i, de in enumerate((-25, 0, 23)):
        for j, dr in enumerate((-25, 0, 25)):
            for k, b in enumerate((-10, 0)):
                if (de, dr, 0) in wl.TESTED_CONFIGS:
                    assert np.max(np.abs(db.base[i, j, k] - G[i, j, 1, k])) < FILE_ROUNDING


def test_aileron_increments_reproduce_full_grid(synthetic):
    for tag in ("default", "sym"):
        p, db, rep, G, _ = synthetic[tag]
        want = G[:, :, :, 1] - G[:, :, 1:2, 1]  # (de, dr, da, alpha, om, coef) at beta = 0
        for i in (0, 2):
            err = np.abs(db.aileron[i] - want[:, :, i]).max()
            assert err < AIL_TOL, (tag, i, err)
        assert np.all(db.aileron[1] == 0.0)


def test_mapped_equals_measured_without_asymmetry(synthetic):
    p, db, rep, G, _ = synthetic["sym"]
    d = rep["beta_positive_measured_minus_mapped_max_abs"]["de+0_dr+0_beta+10"]
    assert max(d.values()) < 1e-9, d
    meas = db.notes["beta_positive_blocks"]
    (blocks,) = meas.values()
    assert np.max(np.abs(blocks["measured"] - blocks["mapped"])) < 1e-9


def _asym_bound(p, names):
    return 2.0 * max(abs(getattr(p, n)) for n in names) if names else 0.0


@pytest.mark.parametrize("tag", ["const", "asym"])
def test_measured_minus_mapped_is_tied_to_asymmetry(synthetic, tag):
    p, db, rep, G, names = synthetic[tag]
    d = rep["beta_positive_measured_minus_mapped_max_abs"]["de+0_dr+0_beta+10"]
    # asym_* are constants added to Cy, Cl, Cn: measured - mapped = 2 asym exactly (lateral only)
    for c in ("Cx", "Cz", "Cm"):
        assert d[c] < 1e-9
    for c in ("Cy", "Cl", "Cn"):
        a = getattr(p, f"asym_{c}", 0.0)
        assert abs(d[c] - 2 * abs(a)) < 1e-8, (c, d[c], a)


def _mirror_base(db):
    """Image of the base grid under (dr, beta, Omega*) -> -(dr, beta, Omega*), lat sign flipped."""
    de, dr, be, al, om = db.base_breakpoints
    assert np.allclose(dr, -dr[::-1]) and np.allclose(be, -be[::-1]) and np.allclose(om, -om[::-1])
    return db.base[:, ::-1, ::-1, :, ::-1, :] * MIRROR_SIGN


# (de, dr, beta) indices whose identity involves a reconstructed beta = 0 block: (23, -25) and
# (-25, 25) (rebuilt from aileron runs) against their measured mirrors (23, 25) and (-25, -25)
RECON_BETA0 = [(2, 0, 1), (2, 2, 1), (0, 2, 1), (0, 0, 1)]
SYM_EXACT = 1e-8  # file rounding (10 significant digits)


@pytest.mark.parametrize("tag", ["sym", "const", "asym"])
def test_symmetry_identities_of_processed_database(synthetic, tag):
    p, db, rep, G, names = synthetic[tag]
    lat_off = _asym_bound(p, names)  # constant lateral offsets break the odd identity by 2|asym|
    diff = np.abs(db.base - _mirror_base(db))
    recon = np.zeros(diff.shape[:3], bool)
    for idx in RECON_BETA0:
        recon[idx] = True
    # beta = +-10: the mapped blocks, exact by construction (any asymmetry is in the measured one)
    assert diff[:, :, [0, 2]].max() < 1e-12
    # beta = 0, measured on both sides: exact without asymmetry, lateral off by 2|asym| with it
    assert diff[~recon][..., [0, 2, 4]].max() < SYM_EXACT
    assert diff[~recon][..., [1, 3, 5]].max() < lat_off + SYM_EXACT
    # beta = 0 with a reconstructed side: within the reconstruction error at beta = 0, i.e. the
    # (de, dr) dependence of the aileron increment (measured ~1e-9 for this model; bound AIL_TOL)
    assert diff[recon][..., [0, 2, 4]].max() < AIL_TOL
    assert diff[recon][..., [1, 3, 5]].max() < AIL_TOL + lat_off
    # aileron increments under (da, Omega*) -> -: differences, so the constant asymmetry cancels;
    # averaged over different (de, dr) for +18 and -18, hence AIL_TOL (measured ~7e-10)
    ail_img = db.aileron[::-1, :, ::-1, :] * MIRROR_SIGN
    assert np.abs(db.aileron - ail_img).max() < AIL_TOL


# ------------------------------------------------------------------ build_tables
def _aircraft_copy(tmp_path):
    dst = tmp_path / "wamira_like"
    dst.mkdir()
    for name in ("aircraft.toml", "metadata.toml"):
        shutil.copy(REPO / "tables" / "wamira_like" / name, dst / name)
    return dst


def test_build_tables_refuses_overwrite_and_writes_statement(tmp_path):
    folder = _aircraft_copy(tmp_path)
    msgs = []
    written = _quiet(build_tables, folder, progress=msgs.append)
    assert (folder / "processed" / "processing_report.json") in written and msgs
    first = (folder / "processed" / "base_de-25_dr-25_beta-10.csv").read_text().splitlines()[0]
    assert first.startswith("# SYNTHETIC data generated by spin_ocp's strip-theory model")
    rep = json.loads((folder / "processed" / "processing_report.json").read_text())
    assert rep["statement"].startswith("SYNTHETIC")
    db = load_database(folder / "processed")
    assert db.base.shape == (3, 3, 3, 10, 11, 6) and db.damping_full
    with pytest.raises(TableError, match="--force"):
        build_tables(folder, progress=msgs.append)
    _quiet(build_tables, folder, force=True, progress=msgs.append)


def test_cli_build_and_plot(tmp_path, capsys, monkeypatch):
    import argparse

    from spin_ocp.cli import tables as cli

    monkeypatch.setenv("MPLBACKEND", "Agg")
    parser = argparse.ArgumentParser(prog="spin-ocp")
    cli.add_parser(parser.add_subparsers(dest="command", required=True))
    folder = _aircraft_copy(tmp_path)
    args = parser.parse_args(["tables", "build", str(folder)])
    assert _quiet(args.func, args) == 0
    assert "processed: " in capsys.readouterr().out
    args = parser.parse_args(["tables", "build", str(folder)])
    with pytest.raises(TableError, match="pass --force"):
        args.func(args)
    args = parser.parse_args(["tables", "plot", str(folder), "--out", str(tmp_path / "png")])
    assert _quiet(args.func, args) == 0
    pngs = sorted((tmp_path / "png").glob("*.png"))
    names = {p.name for p in pngs}
    assert {"base_de-25_dr-25.png", "aileron_increments.png", "damping.png",
            "beta_plus_measured_vs_mapped_de+00_dr+00_beta+10.png"} <= names
    assert all(p.stat().st_size > 10_000 for p in pngs)
    from spin_ocp.aircraft import load_aircraft

    ac = load_aircraft(folder)
    assert cli.plot_label(ac) == ac.label and "SYNTHETIC" in cli.plot_label(ac)
    # a second plot into the same folder refuses to overwrite, --force replaces
    from spin_ocp.results import OutputExistsError

    args = parser.parse_args(["tables", "plot", str(folder), "--out", str(tmp_path / "png")])
    with pytest.raises(OutputExistsError, match="--force"):
        _quiet(args.func, args)
    args = parser.parse_args(["tables", "plot", str(folder), "--out", str(tmp_path / "png"), "--force"])
    assert _quiet(args.func, args) == 0


def _measured_aircraft(tmp_path):
    """An aircraft folder whose raw/ holds 'measured' (FAKE analytic) runs: nothing is generated."""
    dst = tmp_path / "measured"
    dst.mkdir()
    shutil.copy(REPO / "tables" / "wamira_like" / "aircraft.toml", dst / "aircraft.toml")
    (dst / "metadata.toml").write_text('aircraft = "measured"\nstatement = "FAKE analytic test data"\n')
    write_fake(dst / "raw")
    return dst


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(Path(folder).iterdir())}


def test_failed_forced_build_keeps_existing_processed_files(tmp_path):
    folder = _measured_aircraft(tmp_path)
    build_tables(folder, progress=lambda m: None)
    before = _snapshot(folder / "processed")
    assert "base_de+00_dr+00_beta+10.csv" in before and "processing_report.json" in before
    bad = folder / "raw" / "de+00_dr+00_da+00_beta+00.csv"
    edit = bad.read_text().splitlines()
    edit[3] = edit[3].rsplit(",", 1)[0] + ",not-a-number"
    bad.write_text("\n".join(edit) + "\n")
    with pytest.raises(TableError, match="not a number"):
        build_tables(folder, force=True, progress=lambda m: None)
    assert _snapshot(folder / "processed") == before


def test_failed_forced_synthetic_build_keeps_raw_and_processed(tmp_path, monkeypatch):
    import spin_ocp.aerodata.processing as processing

    folder = _aircraft_copy(tmp_path)
    _quiet(build_tables, folder, progress=lambda m: None)
    raw_before, out_before = _snapshot(folder / "raw"), _snapshot(folder / "processed")

    def broken(*a, **kw):
        raise TableError("raw", "raw run", "simulated processing failure")

    monkeypatch.setattr(processing, "process", broken)
    with pytest.raises(TableError, match="simulated processing failure"):
        _quiet(build_tables, folder, force=True, progress=lambda m: None)
    assert _snapshot(folder / "raw") == raw_before and _snapshot(folder / "processed") == out_before
    assert sorted(p.name for p in folder.iterdir()) == ["aircraft.toml", "metadata.toml", "processed", "raw"]


def test_shipped_tables_are_what_the_generator_and_processing_give(tmp_path):
    """tables/wamira_like/ is not stale: regenerating raw runs and processing them reproduces it."""
    shipped = Path(__file__).resolve().parents[1] / "tables" / "wamira_like"
    wl.write_raw_runs(tmp_path / "raw")
    for f in sorted((shipped / "raw").glob("*.csv")):
        assert_same_table(tmp_path / "raw" / f.name, f)  # stale raw run if not
    db, _ = process(tmp_path / "raw")
    ship = load_database(shipped / "processed")
    assert np.abs(db.base - ship.base).max() < 1e-8  # files carry 10 significant digits
    assert np.abs(db.aileron - ship.aileron).max() < 1e-8
    assert np.abs(db.damping - ship.damping).max() < 1e-8
