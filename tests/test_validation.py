"""Refused inputs: every kind (NaN, inf, out of range, outside travel) for every command that takes
numbers, through the CLI (exit 2, one line naming the argument, its value and the allowed range,
no traceback, nothing written) and through the Python API (a named exception, InputError).

Refusal happens before any model is built, so these cases are fast; a case that reached CasADi
would show in the time and in the "CasADi" check on the output.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import spin_ocp as so
from spin_ocp.cli import main
from spin_ocp.errors import ControlLimitError, InputError, ProblemFileError, SpinOcpError
from spin_ocp.units import DEG, FT, KT

REPO = Path(__file__).resolve().parents[1]
MANOEUVRE = REPO / "problems" / "hill_martin_manoeuvre.toml"
RECOVERY = REPO / "problems" / "recovery_min_altitude.toml"
SPIN = ["--aircraft", "wamira_like", "--de", "-25", "--dr", "-25", "--da", "0", "--altitude-ft", "10000"]


def _with(argv, option, value):
    """``argv`` with the value of ``option`` replaced."""
    argv = list(argv)
    argv[argv.index(option) + 1] = value
    return argv


def _problem(tmp_path, source, old, new):
    text = source.read_text()
    assert old in text, old
    path = tmp_path / source.name
    path.write_text(text.replace(old, new, 1))
    return str(path)


# (command, kind, argv builder(tmp_path), words the one-line message must contain)
CLI_CASES = [
    ("trim", "nan", lambda t: ["trim", "rectilinear", "--speed-kt", "nan", "--altitude-ft", "10000"],
     ["--speed-kt", "nan", "(0, 660.907] kt"]),
    ("trim", "inf", lambda t: ["trim", "rectilinear", "--speed-kt", "90", "--altitude-ft", "inf"],
     ["--altitude-ft", "inf", "[-1640.42, 36089.2] ft"]),
    ("trim", "range", lambda t: ["trim", "rectilinear", "--speed-kt", "90", "--altitude-ft", "10000",
                                 "--thrust", "-1"], ["--thrust", "-1 N", "[0, 6000] N"]),
    ("spin-modes", "nan", lambda t: ["spin-modes", *_with(SPIN, "--dr", "nan")], ["--dr", "nan", "[-25, 25] deg"]),
    ("spin-modes", "inf", lambda t: ["spin-modes", *_with(SPIN, "--da", "inf")], ["--da", "inf", "[-18, 18] deg"]),
    ("spin-modes", "range", lambda t: ["spin-modes", *_with(SPIN, "--altitude-ft", "40000")],
     ["--altitude-ft", "40000 ft", "36089.2] ft"]),
    ("spin-modes", "travel", lambda t: ["spin-modes", *_with(SPIN, "--de", "-90")],
     ["--de", "-90 deg", "[-25, 23] deg", "--allow-outside-travel"]),
    ("continuation", "nan", lambda t: ["continuation", *SPIN, "--to", "nan"], ["--to", "nan", "[-25, 25] deg"]),
    ("continuation", "inf", lambda t: ["continuation", *SPIN, "--from", "inf"], ["--from", "inf", "[-25, 25] deg"]),
    ("continuation", "range", lambda t: ["continuation", *_with(SPIN, "--altitude-ft", "-5000")],
     ["--altitude-ft", "-5000 ft", "[-1640.42"]),
    ("continuation", "travel", lambda t: ["continuation", *SPIN, "--to", "40"], ["--to", "40 deg", "[-25, 25] deg"]),
    ("atlas", "nan", lambda t: ["atlas", "--de", "-25", "nan", "--dr", "-25", "--da", "0"],
     ["--de", "nan", "[-25, 23] deg"]),
    ("atlas", "inf", lambda t: ["atlas", "--de", "-25", "--dr", "inf", "--da", "0"], ["--dr", "inf", "[-25, 25] deg"]),
    ("atlas", "range", lambda t: ["atlas", "--de", "-25", "--dr", "-25", "--workers", "0"],
     ["--workers", "0", ">= 1"]),
    ("atlas", "travel", lambda t: ["atlas", "--de", "-25", "--dr", "-25", "-40"], ["--dr", "-40 deg", "[-25, 25] deg"]),
    ("recover", "nan", lambda t: ["recover", _problem(t, RECOVERY, "altitude_ft = 10000.0", "altitude_ft = nan")],
     ["altitude_ft", "nan"]),
    ("recover", "inf", lambda t: ["recover", _problem(t, RECOVERY, "T_max_s = 30.0", "T_max_s = inf")],
     ["T_max_s", "inf"]),
    ("recover", "range", lambda t: ["recover", _problem(t, RECOVERY, "thrust_N = 0.0", "thrust_N = -5.0")],
     ["thrust_N", "-5 N", "[0, 6000] N"]),
    ("recover", "travel", lambda t: ["recover", _problem(t, RECOVERY, "da_deg = 0.0", "da_deg = -40.0")],
     ["da = -40 deg", "[-18, 18] deg"]),
    ("simulate", "nan", lambda t: ["simulate", _problem(t, MANOEUVRE, "de_deg = -25.0", "de_deg = nan")],
     ["de_deg", "nan"]),
    ("simulate", "inf", lambda t: ["simulate", _problem(t, MANOEUVRE, "speed_kt = 90.0", "speed_kt = inf")],
     ["speed_kt", "inf"]),
    ("simulate", "range", lambda t: ["simulate", _problem(t, MANOEUVRE, "speed_kt = 90.0", "speed_kt = 900.0")],
     ["speed_kt", "900 kt", "(0, 660.907] kt"]),
    ("simulate", "travel", lambda t: ["simulate", _problem(t, MANOEUVRE, "de_deg = -25.0", "de_deg = -90.0")],
     ["de = -90 deg", "[-25, 23] deg"]),
    ("sensitivity", "nan", lambda t: ["sensitivity", *_with(SPIN, "--de", "nan")], ["--de", "nan", "[-25, 23] deg"]),
    ("sensitivity", "inf", lambda t: ["sensitivity", *_with(SPIN, "--altitude-ft", "inf")], ["--altitude-ft", "inf"]),
    ("sensitivity", "range", lambda t: ["sensitivity", *SPIN, "--top", "0"], ["--top", "0", ">= 1"]),
    ("sensitivity", "travel", lambda t: ["sensitivity", *_with(SPIN, "--dr", "-30")], ["--dr", "-30 deg", "[-25, 25] deg"]),
    ("uncertainty", "nan", lambda t: ["uncertainty", *SPIN, "--sigma-scale", "nan"], ["--sigma-scale", "nan"]),
    ("uncertainty", "inf", lambda t: ["uncertainty", *_with(SPIN, "--da", "inf")], ["--da", "inf", "[-18, 18] deg"]),
    ("uncertainty", "range", lambda t: ["uncertainty", *SPIN, "--draws", "0"], ["--draws", "0", ">= 1"]),
    ("uncertainty", "travel", lambda t: ["uncertainty", *_with(SPIN, "--da", "20")], ["--da", "20 deg", "[-18, 18] deg"]),
    ("robust-recovery", "range", lambda t: ["robust-recovery", str(REPO / "problems" / "recovery_robust.toml"),
                                            "--draws", "0"], ["--draws", "0", ">= 1"]),
    ("fmu", "nan", lambda t: ["fmu", "--check", "--dr", "nan"], ["--dr", "nan", "[-25, 25] deg"]),
    ("fmu", "inf", lambda t: ["fmu", "--check", "--altitude-ft", "inf"], ["--altitude-ft", "inf"]),
    ("fmu", "range", lambda t: ["fmu", "--rk4-step-s", "0"], ["--rk4-step-s", "0 s", "(0, 1] s"]),
    ("fmu", "travel", lambda t: ["fmu", "--check", "--de", "-90"], ["--de", "-90 deg", "[-25, 23] deg"]),
]


@pytest.mark.parametrize("command, kind, build, words", CLI_CASES, ids=[f"{c}-{k}" for c, k, _, _ in CLI_CASES])
def test_cli_refuses(tmp_path, capsys, command, kind, build, words):
    out = tmp_path / "out"
    assert main([*build(tmp_path), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith(f"spin-ocp {command.split()[0]}: error: ")
    for w in words:
        assert w in lines[0], (w, lines[0])
    assert "Traceback" not in cap.err + cap.out and "CasADi" not in cap.err + cap.out
    assert not out.exists()  # nothing written


def test_outside_travel_accepted_on_request_and_reported(tmp_path, capsys):
    """--allow-outside-travel: the run goes ahead and its summary says which control was outside."""
    import json

    out = tmp_path / "out"
    assert main(["spin-modes", *_with(SPIN, "--de", "-27"), "--allow-outside-travel", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outside_travel"] == ["de = -27 deg is outside the elevator travel of wamira_like [-25, 23] deg"]
    assert "NOTE: de = -27 deg is outside" in capsys.readouterr().out
    assert not (out / "table1.json").exists()  # not the report's Table-1 controls


def test_api_refuses(aircraft, model):
    """The library refuses the same inputs with a named exception, before building anything."""
    u = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
    h = 10000 * FT
    cases = [
        (lambda: so.rectilinear_trim(model, math.nan, h), "V = nan"),
        (lambda: so.rectilinear_trim(model, 90 * KT, math.inf), "altitude = inf"),
        (lambda: so.rectilinear_trim(model, 90 * KT, h, thrust=1e5), "thrust = 100000 N"),
        (lambda: so.find_spin_modes(model, [-25 * DEG, math.nan, 0.0], h), "dr = nan rad"),
        (lambda: so.find_spin_modes(model, u, math.inf), "altitude_m = inf"),
        (lambda: so.find_spin_modes(model, u, 20000.0), "altitude_m = 20000 m: outside its range"),
        (lambda: so.find_spin_modes(model, [-90 * DEG, -25 * DEG, 0.0], h), "de = -1.5708 rad (-90 deg)"),
        (lambda: so.continue_spin(model, u, h, np.zeros(6), "dr", 40 * DEG), "mu_end = 0.698132 rad (40 deg)"),
        (lambda: so.continue_spin(model, u, h, np.full(6, math.nan), "dr", 0.0), "z0[0] = nan"),
        (lambda: so.simulate(model, np.full(13, math.inf), None, 1.0), "x0[0] = inf"),
        (lambda: so.simulate(model, np.zeros(13), None, math.nan), "t_final = nan"),
    ]
    for call, words in cases:
        with pytest.raises(InputError) as info:
            call()
        assert words in str(info.value) and "\n" not in str(info.value), (words, str(info.value))
        assert isinstance(info.value, SpinOcpError)


def test_api_problem_files_and_declarations(tmp_path, aircraft):
    from spin_ocp.recovery.problem import InitialSpin, RecoveryProblem

    with pytest.raises(ProblemFileError, match=r"altitude_m = nan"):
        RecoveryProblem(aircraft, initial=InitialSpin(altitude_m=math.nan))
    with pytest.raises(ControlLimitError, match=r"dr = -40 deg is outside"):
        RecoveryProblem(aircraft, initial=InitialSpin(dr=-40 * DEG))
    with pytest.raises(ProblemFileError, match=r"N = 2: outside its range"):
        so.load_recovery_problem(RECOVERY).with_options(N=2)
    with pytest.raises(ProblemFileError, match=r"speed_kt = inf: not a finite number"):
        so.load_manoeuvre(_problem(tmp_path, MANOEUVRE, "speed_kt = 90.0", "speed_kt = inf"))
    assert issubclass(ProblemFileError, InputError) and issubclass(ControlLimitError, InputError)


def test_validation_layer_itself(aircraft):
    from spin_ocp import validation as check

    assert check.number("x", 2, 0, 3) == 2.0 and check.number("x", np.float64(1.5), 0, 3) == 1.5
    for bad in (math.nan, math.inf, -math.inf, "3", True, None):
        with pytest.raises(InputError):
            check.number("x", bad, 0, 3)
    with pytest.raises(InputError, match=r"x = 0: outside its range; allowed: \(0, 3\]"):
        check.number("x", 0, 0, 3, open_lo=True)
    assert check.altitude("h", 10000, "ft") == pytest.approx(3048.0)
    rad, note = check.control(aircraft, "de", -30, "de", "deg", allow_outside_travel=True)
    assert rad == pytest.approx(-30 * DEG) and "outside the elevator travel" in note
    with pytest.raises(ControlLimitError, match="beyond any deflection"):
        check.control(aircraft, "de", -120, "de", "deg", allow_outside_travel=True)
    assert check.control(aircraft, "dr", 25, "dr", "deg") == (pytest.approx(25 * DEG), None)  # the end is inside
    with pytest.raises(InputError, match="whole number"):
        check.integer("n", 2.5, 1)
    err = pytest.raises(InputError, check.number, "x", 5, 0, 3).value
    assert (err.name, err.value, err.allowed) == ("x", 5, "[0, 3]")


def test_missing_uncertainty_model_is_refused_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["uncertainty", *SPIN, "--model", str(tmp_path / "nosuch.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--model" in err[0] and "no such file" in err[0]
    assert not out.exists()
