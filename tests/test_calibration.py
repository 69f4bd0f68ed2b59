"""Calibration of the SYNTHETIC Wamira-like strip model: request validation, the search's
bookkeeping and reproducibility, the staged install (an interrupted search leaves the tables
untouched) and the rebuild of the shipped tables from calibration.toml."""

import csv
import hashlib
import math
import shutil

import numpy as np
import pytest

from spin_ocp.aircraft import TABLES_DIR
from spin_ocp.cli import main
from spin_ocp.synthetic import search
from spin_ocp.synthetic.search import CalibrationError, calibrate, read_calibration
from spin_ocp.synthetic.targets import band_violation

from csv_tables import assert_same_table  # tests/csv_tables.py

SHIPPED = TABLES_DIR / "wamira_like"
SMALL = {"cn_dip_amp": (-0.5, 0.0), "rudder_tau": (0.5, 0.7)}


def _fake_evaluate(calls):
    """A cheap deterministic stand-in for targets.evaluate: a bowl in the two parameters."""

    def evaluate(params):
        calls.append(params)
        x = np.array([params.cn_dip_amp + 0.2, params.rudder_tau - 0.6])
        obj = float(x @ x)
        return {"objective": obj, "wall_time_s": 0.0, "details": {},
                "targets": {"fake.x": {"value": float(x[0]), "lo": 0.0, "hi": 0.0, "violation": abs(x[0])}}}

    return evaluate


def _digest(folder):
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(folder)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.mark.parametrize("bounds, needle", [
    ({"no_such_parameter": (0.0, 1.0)}, "no_such_parameter"),
    ({"b_m": (10.0, 12.0)}, "b_m"),  # fixed by aircraft.toml: not searchable
    ({"cn_dip_amp": (0.0, 0.0)}, "cn_dip_amp"),
    ({"rudder_tau": (0.7, 0.5)}, "rudder_tau"),
    ({"rudder_tau": (math.nan, 0.5)}, "rudder_tau"),
    ({}, "no parameters"),
    # no rigid body anywhere in the box (Izz above Ixx + Iyy at their largest)
    ({"Izz_kgm2": (12000.0, 13000.0), "Ixx_kgm2": (2500.0, 3000.0)}, "Izz_kgm2"),
    ({"Ixx_kgm2": (-10.0, 3000.0)}, "Ixx_kgm2"),
])
def test_bad_requests_are_refused_naming_the_problem(tmp_path, bounds, needle):
    calls = []
    with pytest.raises(CalibrationError, match=needle):
        calibrate(tmp_path / "o", bounds=bounds, budget=3, evaluate_fn=_fake_evaluate(calls),
                  show_progress=False)
    assert calls == []  # refused before any evaluation


def test_the_shipped_set_lies_inside_the_default_search_space():
    """A search with the default space starts at the shipped set itself, not at a clipped copy."""
    values, _ = read_calibration(SHIPPED / "calibration.toml")
    for name, (lo, hi) in search.DEFAULT_BOUNDS.items():
        assert lo <= values[name] <= hi, (name, values[name], (lo, hi))


def test_inertia_bounds_with_some_rigid_body_are_accepted():
    """A box is refused only if no point in it is a rigid body: Ixx 2 400-3 400 with Izz 8 000-12 000
    holds rigid bodies (Izz 8 000 <= Ixx + Iyy) although its corner Ixx 2 400, Izz 12 000 is none."""
    from spin_ocp.synthetic.strip_model import StripParameters

    search.check_inertia_bounds({"Ixx_kgm2": (2400.0, 3400.0), "Izz_kgm2": (8000.0, 12000.0)}, StripParameters())
    with pytest.raises(CalibrationError, match="Izz_kgm2 >= 12000"):
        search.check_inertia_bounds({"Izz_kgm2": (12000.0, 13000.0)}, StripParameters())


def test_nan_target_is_refused():
    with pytest.raises(CalibrationError, match="table1.alpha_deg"):
        search.check_bands({"table1": {"alpha_deg": (math.nan, 52.0)}})
    with pytest.raises(CalibrationError, match="glide.de_deg"):
        search.check_bands({"glide": {"de_deg": (-1.5, -4.0)}})
    assert band_violation("x", math.nan, (0.0, 1.0)) > 0  # a missing value is a miss, never a pass


def test_margin_tightens_the_scored_bands_but_not_the_count_of_bands_met():
    from spin_ocp.synthetic.targets import QUIET_SCALE, _score, band_scale, tightened

    bands = {"heading_change_deg": (15.0, 75.0), "entry_max_speed_kt": (-math.inf, 95.0),
             "stable": (1.0, 1.0), "recovery_time_s": (-math.inf, 4.0)}
    assert tightened("heading_change_deg", bands["heading_change_deg"], 0.1) == pytest.approx((21.0, 69.0))
    assert tightened("entry_max_speed_kt", bands["entry_max_speed_kt"], 0.1) == (-math.inf, 95.0 - 0.1 * 10.0)
    assert tightened("stable", bands["stable"], 0.1) == (1.0, 1.0)  # a one-value band cannot shrink
    assert tightened("heading_change_deg", bands["heading_change_deg"], 0.0) == (15.0, 75.0)
    # just inside every band: met, yet scored by the search while within the margin of an edge
    values = {"heading_change_deg": 16.0, "entry_max_speed_kt": 94.5, "stable": 1.0,
              "recovery_time_s": 3.9, "recovery_quiet_Omega_radps": 0.195, "recovery_Omega_threshold_radps": 0.2}
    rows = _score(values, bands, "x.", margin=0.1)
    assert all(r["violation"] == 0.0 for r in rows.values())
    assert rows["x.heading_change_deg"]["search_violation"] == pytest.approx(5.0 / band_scale(
        "heading_change_deg", bands["heading_change_deg"]))
    assert rows["x.entry_max_speed_kt"]["search_violation"] == pytest.approx(0.5 / 10.0)
    assert rows["x.stable"]["search_violation"] == 0.0
    assert rows["x.recovery_time_s"]["search_violation"] == pytest.approx((0.195 - 0.19) / QUIET_SCALE)
    # deep inside: nothing to score; without a margin the two violations are the same
    deep = dict(values, heading_change_deg=45.0, entry_max_speed_kt=80.0, recovery_quiet_Omega_radps=0.1)
    assert all(r["search_violation"] == 0.0 for r in _score(deep, bands, "x.", margin=0.1).values())
    assert all(r["search_violation"] == r["violation"] for r in _score(values, bands, "x.").values())


@pytest.mark.parametrize("margin", [-0.1, 0.5, math.nan, True, "0.1"])
def test_a_bad_margin_is_refused_before_any_evaluation(tmp_path, margin):
    calls = []
    with pytest.raises(CalibrationError, match="margin"):
        calibrate(tmp_path / "o", bounds=SMALL, budget=3, evaluate_fn=_fake_evaluate(calls),
                  show_progress=False, margin=margin)
    assert calls == [] and not (tmp_path / "o").exists()


def test_cli_refuses_with_exit_2(tmp_path, capsys):
    assert main(["tables", "calibrate", "wamira_like", "--param", "bogus=0:1", "--out", str(tmp_path)]) == 2
    assert "bogus" in capsys.readouterr().err
    assert main(["tables", "calibrate", "wamira_like", "--param", "rudder_tau=0.7:0.5",
                 "--out", str(tmp_path)]) == 2
    assert "inverted" in capsys.readouterr().err
    assert main(["tables", "calibrate", "wamira_like", "--margin", "0.7", "--out", str(tmp_path / "m")]) == 2
    assert "margin" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_search_records_every_evaluation_and_is_reproducible(tmp_path):
    reps = []
    for k in range(2):
        calls = []
        rep = calibrate(tmp_path / f"o{k}", bounds=SMALL, budget=12, seed=3,
                        evaluate_fn=_fake_evaluate(calls), show_progress=False)
        assert len(calls) == 12 == rep["search"]["evaluations"]
        with open(tmp_path / f"o{k}" / "history.csv", newline="") as fh:
            rows = list(csv.DictReader(fh))
        assert len(rows) == 12
        assert rep["objective"] == pytest.approx(min(float(r["objective"]) for r in rows))
        reps.append(rows)
        values, s = read_calibration(tmp_path / f"o{k}" / "calibration.toml")
        assert set(values) == set(SMALL) and s["seed"] == 3
        assert rep["parameters"] == pytest.approx(values)
    assert reps[0] == reps[1]  # same seed, same evaluations


def test_powell_refines_from_the_start_within_bounds_and_budget(tmp_path):
    start = search.params_from_values({"cn_dip_amp": -0.45, "rudder_tau": 0.52})
    calls = []
    rep = calibrate(tmp_path / "o", bounds=SMALL, budget=60, method="powell", start=start,
                    evaluate_fn=_fake_evaluate(calls), show_progress=False)
    assert len(calls) <= 60 and rep["search"]["evaluations"] == len(calls)
    assert (calls[0].cn_dip_amp, calls[0].rudder_tau) == pytest.approx((-0.45, 0.52))  # starts at the start
    for p in calls:
        assert SMALL["cn_dip_amp"][0] <= p.cn_dip_amp <= SMALL["cn_dip_amp"][1]
        assert SMALL["rudder_tau"][0] <= p.rudder_tau <= SMALL["rudder_tau"][1]
    first = calls[0].cn_dip_amp + 0.2, calls[0].rudder_tau - 0.6
    assert rep["objective"] < 0.01 * (first[0] ** 2 + first[1] ** 2)  # walked down the bowl
    assert rep["parameters"] == pytest.approx({"cn_dip_amp": -0.2, "rudder_tau": 0.6}, abs=0.02)
    assert "Powell" in rep["search"]["method"]
    with pytest.raises(CalibrationError, match="simplex"):
        calibrate(tmp_path / "p", bounds=SMALL, budget=3, method="simplex", evaluate_fn=_fake_evaluate([]),
                  show_progress=False)


def test_interrupted_calibration_leaves_tables_untouched(tmp_path):
    folder = tmp_path / "wamira_like"
    shutil.copytree(SHIPPED, folder)
    before = _digest(folder)
    calls = []
    fake = _fake_evaluate(calls)

    def interrupted(params):
        if len(calls) == 5:
            raise KeyboardInterrupt
        return fake(params)

    with pytest.raises(KeyboardInterrupt):
        calibrate(tmp_path / "o", bounds=SMALL, budget=10, evaluate_fn=interrupted, aircraft_folder=folder,
                  write=True, show_progress=False)
    assert _digest(folder) == before


def test_failed_install_leaves_tables_untouched(tmp_path, monkeypatch):
    folder = tmp_path / "wamira_like"
    shutil.copytree(SHIPPED, folder)
    before = _digest(folder)
    good = tmp_path / "calibration.toml"
    search.write_calibration_toml(good, {"rudder_tau": 0.6}, {"seed": 1, "bounds": {}})

    def broken(*args, **kwargs):
        raise RuntimeError("processing failed")

    monkeypatch.setattr("spin_ocp.aerodata.processing.process", broken)
    with pytest.raises(RuntimeError):
        search.install(good, folder, progress=lambda *a: None)
    assert _digest(folder) == before
    assert not list(tmp_path.glob(".calibrate-*"))  # staging cleaned up


def test_shipped_tables_rebuild_from_calibration_toml(tmp_path):
    """Every table file rebuilt from calibration.toml has the shipped headers and values (to the
    files' 10 digits: ``csv_tables``)."""
    from spin_ocp.aerodata.processing import build_tables

    folder = tmp_path / "wamira_like"
    shutil.copytree(SHIPPED, folder)
    build_tables(folder, force=True, progress=lambda *a: None)
    for part in ("raw", "processed"):
        shipped = sorted((SHIPPED / part).glob("*.csv"))
        assert shipped and sorted(p.name for p in (folder / part).glob("*.csv")) == [p.name for p in shipped]
        for p in shipped:
            assert_same_table(folder / part / p.name, p)


def test_calibration_file_is_validated(tmp_path):
    bad = tmp_path / "calibration.toml"
    bad.write_text("[parameters]\nrudder_tau = nan\n")
    with pytest.raises(CalibrationError, match="rudder_tau"):
        read_calibration(bad)
    bad.write_text("[parameters]\nnot_a_field = 1.0\n")
    with pytest.raises(CalibrationError, match="not_a_field"):
        read_calibration(bad)


def test_parameters_not_searched_keep_the_start_values(tmp_path):
    from spin_ocp.synthetic.strip_model import StripParameters

    start = StripParameters().replace(dihedral_rad=math.radians(11.0), cn_dip_amp=-0.1)
    calls = []
    calibrate(tmp_path / "o", bounds={"rudder_tau": (0.5, 0.7)}, budget=4, start=start,
              evaluate_fn=_fake_evaluate(calls), show_progress=False)
    assert all(p.dihedral_rad == pytest.approx(math.radians(11.0)) and p.cn_dip_amp == -0.1 for p in calls)
    values, _ = read_calibration(tmp_path / "o" / "calibration.toml")
    assert values["dihedral_deg"] == pytest.approx(11.0) and values["cn_dip_amp"] == -0.1
    assert set(values) == {"dihedral_deg", "cn_dip_amp", "rudder_tau"}


# --- hard constraints, tunnel grid, c.g. ------------------------------------------------------------
def _stub_evaluation(monkeypatch, glide, table1):
    """targets.evaluate with the tables, trims and flights replaced by stubs; returns the flights made."""
    from spin_ocp.synthetic import targets

    flown = []
    monkeypatch.setattr("spin_ocp.dynamics.SpinModel", lambda ac: None)
    monkeypatch.setattr(targets, "glide_values", lambda model: dict(glide))
    monkeypatch.setattr(targets, "table1_values", lambda model: dict(table1))

    def fly(ac, port=False, **kw):
        flown.append(port)
        return None, {}, {"entry_time_to_alpha40_s": 5.0}

    monkeypatch.setattr(targets, "fly", fly)
    return flown


GOOD_GLIDE = {"alpha_deg": 8.0, "gamma_deg": -6.5, "de_deg": -2.5, "da_deg": -1.0, "dr_deg": 1.0}
GOOD_T1 = {"alpha_deg": 49.0, "omega_star": 0.34, "V_mps": 45.0, "beta_deg": -5.0, "Rs_m": 1.1, "stable": 1.0}


@pytest.mark.parametrize("glide, table1, hard_miss", [
    ({**GOOD_GLIDE, "de_deg": 1.0}, GOOD_T1, "glide.de_deg"),
    (GOOD_GLIDE, {**GOOD_T1, "stable": 0.0}, "table1.stable"),
    (GOOD_GLIDE, {**GOOD_T1, "alpha_deg": 57.8}, "table1.alpha_deg"),
    (GOOD_GLIDE, {}, "table1.alpha_deg"),  # no flat mode found at all
])
def test_a_set_missing_a_hard_target_is_rejected_before_flying(monkeypatch, glide, table1, hard_miss):
    from spin_ocp.synthetic import targets

    flown = _stub_evaluation(monkeypatch, glide, table1)
    r = targets.evaluate(None, aircraft=object())
    assert r["rejected"] and r["objective"] >= targets.REJECTED
    assert r["targets"][hard_miss]["violation"] > 0
    assert flown == []  # its manoeuvres are not flown
    assert all(r["targets"][k]["violation"] == targets.FAIL for k in r["targets"] if k.startswith(("stbd.", "port.")))


def test_a_feasible_set_flies_both_ways_and_is_not_rejected(monkeypatch):
    from spin_ocp.synthetic import targets

    flown = _stub_evaluation(monkeypatch, GOOD_GLIDE, GOOD_T1)
    r = targets.evaluate(None, aircraft=object())
    assert not r["rejected"] and r["objective"] < targets.REJECTED  # REJECTED exceeds any feasible objective
    assert flown == [False, True]
    assert all(r["targets"][k]["violation"] == 0 for k in targets.HARD_TARGETS)
    # without the hard constraints the same numbers give the same objective
    assert targets.evaluate(None, aircraft=object(), hard=False)["objective"] == r["objective"]


def test_tunnel_grid_comes_from_calibration_toml(tmp_path):
    from spin_ocp.synthetic.wamira_like import FINE_ALPHA_DEG, REPORT_ALPHA_DEG, alpha_grid_for

    assert alpha_grid_for(tmp_path) == REPORT_ALPHA_DEG  # no calibration.toml: the report's matrix
    f = tmp_path / "calibration.toml"
    search.write_calibration_toml(f, {"rudder_tau": 0.6}, {"seed": 1, "bounds": {}}, alpha_deg=FINE_ALPHA_DEG)
    assert alpha_grid_for(tmp_path) == FINE_ALPHA_DEG
    for bad in ("[0, 20, 10, 90]", "[0, 10, 20, nan, 90]", "[5, 10, 20, 90]"):
        f.write_text(f"[parameters]\nrudder_tau = 0.6\n[tunnel]\nalpha_deg = {bad}\n")
        with pytest.raises(CalibrationError, match="alpha_deg"):
            alpha_grid_for(tmp_path)


def test_install_writes_the_cg_and_inertias_into_aircraft_toml(tmp_path):
    import tomllib

    cal = tmp_path / "calibration.toml"
    search.write_calibration_toml(cal, {"cg_frac_cbar": 0.41, "Ixx_kgm2": 2700.0, "Izz_kgm2": 9000.0},
                                  {"seed": 1, "bounds": {}})
    mass = search.parameters_mass(cal)
    assert mass == {"xcg_cbar": 0.41, "Ixx_kgm2": 2700.0, "Iyy_kgm2": 6500.0, "Izz_kgm2": 9000.0}
    toml = tmp_path / "aircraft.toml"
    shutil.copyfile(SHIPPED / "aircraft.toml", toml)
    search.set_aircraft_mass(toml, mass)
    cfg = tomllib.loads(toml.read_text())
    shipped = tomllib.loads((SHIPPED / "aircraft.toml").read_text())
    assert {k: cfg["mass"][k] for k in mass} == mass
    assert cfg["mass"]["mass_kg"] == shipped["mass"]["mass_kg"] and cfg["geometry"] == shipped["geometry"]
    toml.write_text("[mass]\nmass_kg = 1.0\n")
    with pytest.raises(CalibrationError, match="xcg_cbar"):
        search.set_aircraft_mass(toml, mass)
    # a set no rigid body can have is refused before install touches anything
    folder = tmp_path / "wamira_like"
    shutil.copytree(SHIPPED, folder)
    before = _digest(folder)
    search.write_calibration_toml(cal, {"Izz_kgm2": 10000.0}, {"seed": 1, "bounds": {}})
    with pytest.raises(CalibrationError, match="Izz 10000 kg m\\^2 exceeds"):
        search.install(cal, folder)
    assert _digest(folder) == before


def test_inertias_reach_the_flight_model_and_an_unphysical_set_is_rejected_unflown(monkeypatch):
    from spin_ocp.synthetic import targets
    from spin_ocp.synthetic.strip_model import StripParameters

    p = StripParameters().replace(Ixx_kgm2=2600.0, Iyy_kgm2=6000.0, Izz_kgm2=8400.0)
    ac = targets.table_aircraft(p, alpha_deg=(0, 30, 60, 90))
    assert (ac.mass.Ixx, ac.mass.Iyy, ac.mass.Izz, ac.mass.xcg_cbar) == (2600.0, 6000.0, 8400.0, p.cg_frac_cbar)
    assert p.inertia_problem() is None
    bad = p.replace(Izz_kgm2=9000.0)
    assert "Izz" in bad.inertia_problem()
    monkeypatch.setattr(targets, "table_aircraft", lambda *a, **k: pytest.fail("built tables for it"))
    r = targets.evaluate(bad, hard=False)
    assert r["rejected"] and r["objective"] >= targets.REJECTED
    assert all(t["violation"] > 0 for t in r["targets"].values())
    assert "Izz" in r["details"]["inertia.error"]


def test_recorded_candidate_sets_are_valid_calibrations():
    """Every candidate set kept beside the shipped tables (MODEL.md sections 10-18) can start a search:
    known parameters, finite values, a valid tunnel grid, moments of inertia a rigid body can have."""
    files = sorted(SHIPPED.glob("calibration_candidate*.toml"))
    assert files
    for f in files:
        values, _ = read_calibration(f)
        search.read_tunnel(f)
        assert search.params_from_values(values).inertia_problem() is None, f.name


def test_a_smaller_yaw_roll_inertia_difference_spins_faster():
    """The flat spin's pitch balance (report eq. 9) makes Omega*^2 proportional to the aerodynamic
    pitching moment over (Iz - Ix): the same tables with Iz - Ix lowered to 0.9 and 0.77 of the
    shipped value spin faster, the more so the smaller the difference, by at most about
    sqrt(1 / fraction) (that is at a fixed pitching moment; the mode's alpha falls a little, by 1.4 deg
    at 0.77 on the v6 tables, and its Cm with it: measured ratios 1.042 and 1.104 against 1.054 and
    1.140)."""
    import dataclasses

    from spin_ocp.aircraft import load_aircraft
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.synthetic import targets

    ac = load_aircraft("wamira_like")
    diff = ac.mass.Izz - ac.mass.Ixx
    base = targets.table1_values(SpinModel(ac))
    ratios = []
    for fraction in (0.9, 0.77):
        low = dataclasses.replace(ac, mass=dataclasses.replace(ac.mass, Izz=ac.mass.Ixx + fraction * diff))
        low.__dict__["database"] = ac.database
        fast = targets.table1_values(SpinModel(low))
        ratios.append(fast["omega_star"] / base["omega_star"])
        assert 1.0 < ratios[-1] <= 1.03 * math.sqrt(1 / fraction), (fraction, ratios[-1])
        assert abs(fast["alpha_deg"] - base["alpha_deg"]) < 5.0
    assert ratios[1] > ratios[0]  # a smaller difference spins faster still


def test_a_real_search_draws_the_recovery_of_its_start_and_best_set(tmp_path):
    """One real evaluation: the figure of the recovery is written, and the best set's quiet-window
    rates in calibration.json (the final evaluation) are those of the recovery histories."""
    from spin_ocp.synthetic.targets import recovery_histories

    values, _ = read_calibration(SHIPPED / "calibration.toml")
    start = search.params_from_values(values)
    rep = calibrate(tmp_path / "o", bounds={"rudder_tau": (0.6, 0.75)}, budget=1, method="powell",
                    start=start, show_progress=False)
    png = tmp_path / "o" / "recovery_windows.png"
    assert png.stat().st_size > 10_000
    hist = recovery_histories(search.params_from_values(rep["parameters"]))
    for d in ("stbd", "port"):
        assert rep["details"][d + ".metrics"]["recovery_quiet_Omega_radps"] == pytest.approx(
            hist[d]["recovery_quiet_Omega_radps"], rel=1e-9)
        quiet = hist[d]["recovery_quiet_Omega_radps"]
        assert (rep["targets"][d + ".recovery_time_s"]["violation"] > 0) == (quiet >= 0.2)
    with open(tmp_path / "o" / "history.csv", newline="") as fh:
        row = next(csv.DictReader(fh))  # the search's own evaluation, at the search tolerance
    for d in ("stbd", "port"):
        assert float(row[d + ".recovery_quiet_Omega_radps"]) == pytest.approx(
            hist[d]["recovery_quiet_Omega_radps"], abs=0.05)
