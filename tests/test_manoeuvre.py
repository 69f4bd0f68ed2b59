"""The report's manoeuvre (section 6.2) through the CLI, control schedules, and problem-file errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.cli import main
from spin_ocp.errors import AircraftError, ControlLimitError, ProblemFileError
from spin_ocp.manoeuvre import REPORT_MANOEUVRE, load_manoeuvre, run_manoeuvre
from spin_ocp.simulate import ControlSchedule
from spin_ocp.units import DEG, FT

REPO = Path(__file__).resolve().parent.parent
PROBLEM = REPO / "problems" / "hill_martin_manoeuvre.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("manoeuvre")
    assert main(["simulate", str(PROBLEM), "--out", str(out), "--no-plots"]) == 0
    return out, json.loads((out / "summary.json").read_text())


def test_cli_writes_time_history_and_summary(run, aircraft):
    out, s = run
    header = (out / "time_history.csv").read_text().splitlines()[0].split(",")
    for col in ("t_s", "V_mps", "alpha_deg", "beta_deg", "p_radps", "altitude_m", "north_m", "de_deg",
                "dr_deg", "thrust_N", "omega_star", "phi_deg", "nz_g", "speed_kt"):
        assert col in header
    data = np.loadtxt(out / "time_history.csv", delimiter=",", skiprows=1)
    t = data[:, header.index("t_s")]
    assert t[0] == 0.0 and t[-1] == pytest.approx(70.0) and np.all(np.diff(t) > 0)
    dr = data[:, header.index("dr_deg")]
    # rate limits on: the rudder never moves faster than the aircraft's rudder rate limit
    dr_rate_deg = aircraft.controls.rate_limits["dr"] / DEG
    assert np.max(np.abs(np.diff(dr) / np.diff(t))) <= dr_rate_deg * (1 + 1e-9) + 1e-6
    # the report block carries the report's numbers (REFERENCE section 6) with their source, and
    # each is a quantity this run computes under the same key (the CLI's comparison table)
    assert s["report"] == REPORT_MANOEUVRE
    assert "REFERENCE section 6" in s["report_source"]
    assert set(REPORT_MANOEUVRE) <= set(s)
    assert "wall_time_s" in s
    assert s["trim"]["residual_norm"] <= 1e-9


def test_manoeuvre_physics(run):
    """What must hold whatever the calibration: stall after the elevator input, a starboard
    rotation with pro-spin (dr < 0) rudder, height lost in the rotation, rotation stopped by the
    anti-spin rudder, and a pull-out."""
    _, s = run
    assert 5.0 < s["stall_time_s"] < 8.0  # report: about 6 s
    assert s["turns"] > 2.0 and s["spin_direction"].startswith("starboard")
    assert s["recovered"] and s["recovery_time_s"] < 8.0
    assert s["altitude_lost_m"] > 1000.0
    assert s["min_gamma_deg"] < -45.0
    # pulled out of the dive: after the anti-spin rudder the near-vertical flight path comes back
    # to within 20 deg of level (the requirement's |gamma| <= 20 deg at 70 s; the report: "rounds out
    # to almost level flight"), and over the last 10 s it is still rising towards level
    out = run[0]
    header = (out / "time_history.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(out / "time_history.csv", delimiter=",", skiprows=1)
    t, gamma = data[:, header.index("t_s")], data[:, header.index("gamma_deg")]
    assert gamma[t > s["anti_spin_time_s"]].max() > -20.0
    late = t >= t[-1] - 10.0
    assert np.all(np.diff(gamma[late]) > 0.0) or gamma[-1] > -5.0
    assert data[:, header.index("altitude_m")].min() > 0.0  # above ground throughout
    assert 120.0 < s["peak_speed_kt"] < 280.0
    # the entry window starts at the first timed event (full up elevator at 5 s in the file)
    assert s["entry_window_s"][0] == pytest.approx(s["events_s"]["elevator full up"]) == 5.0
    assert s["entry_window_s"][1] == pytest.approx(s["stall_time_s"] + 5.0)


def test_port_spin_gets_anti_spin_and_recovery_times(tmp_path):
    """The mirrored manoeuvre (dr -> +25 deg at the stall, -25 deg anti-spin): the pro-spin rudder
    sign comes from the stall event, so the anti-spin time and the recovery time are found."""
    text = PROBLEM.read_text()
    for old, new in (("t_final_s = 70.0", "t_final_s = 60.0"),
                     ("dr_deg = -25.0", "dr_deg = 25.0"),      # pro-spin (port) at the stall
                     ("t_s = 45.0\ndr_deg = 25.0", "t_s = 45.0\ndr_deg = -25.0")):  # anti-spin
        assert old in text
        text = text.replace(old, new, 1)
    p = tmp_path / "port.toml"
    p.write_text(text)
    problem = load_manoeuvre(p)
    assert [e.controls.get("dr") for e in problem.events][1:3] == [25 * DEG, -25 * DEG]
    _, s = run_manoeuvre(problem)
    assert s["spin_direction"] == "port" and s["turns"] < -2.0
    assert s["anti_spin_time_s"] == pytest.approx(45.0)
    assert s["recovered"] and s["recovery_time_s"] is not None and 0.0 < s["recovery_time_s"] < 8.0


def test_developed_spin_like_the_report(run):
    """Bands around the report's run (alpha 48 deg, Omega* 0.36, 2.3 s/turn, ~9000 ft lost, 225 kt)."""
    _, s = run
    assert s["spin_developed"]
    assert 40.0 <= s["spin_alpha_deg"] <= 58.0
    assert 0.2 <= s["spin_omega_star"] <= 0.45
    assert 1.6 <= s["period_s"] <= 3.5
    assert s["recovery_time_s"] <= 8.0
    assert 5000.0 <= s["altitude_lost_ft"] <= 12000.0
    assert 170.0 <= s["peak_speed_kt"] <= 260.0


# ------------------------------------------------------------------ schedules
def test_steps_become_rate_limited_ramps(aircraft):
    s = ControlSchedule.from_events(aircraft, [0.0, 0.0, 0.0, 0.0],
                                    [(5.0, {"de": -25 * DEG}), (6.0, {"dr": -25 * DEG, "thrust": 1000.0})])
    rate = aircraft.controls.rate_limits["de"]
    t_end = 5.0 + 25 * DEG / rate
    assert s.value(5.0)[0] == pytest.approx(0.0)
    assert s.value(0.5 * (5.0 + t_end))[0] == pytest.approx(-12.5 * DEG)
    assert s.value(t_end)[0] == pytest.approx(-25 * DEG)
    assert s.value(60.0)[1] == pytest.approx(-25 * DEG)
    assert s.value(6.0)[3] == 1000.0 and s.value(5.99)[3] == 0.0  # thrust: a step, no rate limit
    raw = ControlSchedule.from_events(aircraft, [0.0] * 4, [(5.0, {"de": -25 * DEG})], rate_limits=False)
    assert raw.value(5.0)[0] == pytest.approx(-25 * DEG) and raw.value(4.999)[0] == 0.0


def test_schedule_validation(aircraft):
    with pytest.raises(ControlLimitError, match=r"de = -40 deg at t = 3 s"):
        ControlSchedule.build(aircraft, [0.0, 3.0], [[0, 0, 0, 0], [-40 * DEG, 0, 0, 0]])
    with pytest.raises(ControlLimitError, match="thrust"):
        ControlSchedule.build(aircraft, [0.0], [[0, 0, 0, -1.0]])
    with pytest.raises(ControlLimitError, match="negative"):
        ControlSchedule.build(aircraft, [-1.0], [[0, 0, 0, 0]])
    with pytest.raises(ControlLimitError, match="increase"):
        ControlSchedule.build(aircraft, [0.0, 2.0, 1.0], [[0, 0, 0, 0]] * 3)
    with pytest.raises(ControlLimitError, match="rate limit"):
        ControlSchedule.build(aircraft, [0.0, 0.1], [[0, 0, 0, 0], [-20 * DEG, 0, 0, 0]])


# ------------------------------------------------------------------ problem-file errors
def _variant(tmp_path, old, new):
    text = PROBLEM.read_text()
    assert old in text
    p = tmp_path / "problem.toml"
    p.write_text(text.replace(old, new, 1))
    return p


def test_unknown_key(tmp_path):
    with pytest.raises(ProblemFileError, match="unknown key.*colour"):
        load_manoeuvre(_variant(tmp_path, "t_final_s = 70.0", "t_final_s = 70.0\ncolour = 'red'"))


def test_altitude_above_atmosphere_model(tmp_path):
    with pytest.raises(ProblemFileError, match=r"above 11000 m.*at or below"):
        load_manoeuvre(_variant(tmp_path, "altitude_ft = 10000.0", "altitude_ft = 40000.0"))
    # below sea level is fine (the ISA troposphere extends there)
    assert load_manoeuvre(_variant(tmp_path, "altitude_ft = 10000.0", "altitude_ft = -500.0")).altitude < 0


def test_negative_time(tmp_path):
    with pytest.raises(ProblemFileError, match="negative"):
        load_manoeuvre(_variant(tmp_path, "t_s = 5.0", "t_s = -5.0"))


def test_control_beyond_limit(tmp_path):
    problem = load_manoeuvre(_variant(tmp_path, "de_deg = -25.0", "de_deg = -40.0"))
    with pytest.raises(ControlLimitError, match="de = -40 deg"):
        run_manoeuvre(problem)


def test_unknown_aircraft(tmp_path):
    problem = load_manoeuvre(_variant(tmp_path, 'aircraft = "wamira_like"', 'aircraft = "no_such_plane"'))
    with pytest.raises(AircraftError, match="no_such_plane"):
        run_manoeuvre(problem)


def test_cli_reports_errors_and_refuses_to_overwrite(tmp_path, capsys):
    bad = _variant(tmp_path, "t_s = 5.0", "t_s = -5.0")
    assert main(["simulate", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "negative" in capsys.readouterr().err
    out = tmp_path / "existing"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    assert main(["simulate", str(PROBLEM), "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "summary.json").read_text() == "{}"


def test_trim_cli(tmp_path, capsys):
    out = tmp_path / "trim"
    args = ["trim", "rectilinear", "--aircraft", "wamira_like", "--speed-kt", "90", "--altitude-ft",
            "10000", "--thrust", "0", "--out", str(out)]
    assert main(args) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["residual_norm"] <= 1e-9 and s["altitude_m"] == pytest.approx(10000 * FT)
    assert "alpha_deg" in capsys.readouterr().out
    assert main(args) == 2  # exists: refused without --force
    assert main(args + ["--force"]) == 0
