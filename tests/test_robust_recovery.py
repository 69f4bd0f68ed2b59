"""Robust recovery: the [robust] declaration, perturbed scenario models, and the multi-scenario
transcription against the nominal one."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.errors import ProblemFileError

ROBUST = Path("problems/recovery_robust.toml")


def _with(tmp_path, old, new):
    text = ROBUST.read_text()
    assert old in text
    p = tmp_path / "p.toml"
    p.write_text(text.replace(old, new, 1).replace('"uncertainty_default.toml"',
                                                   f'"{Path("problems/uncertainty_default.toml").resolve()}"'))
    return p


def test_robust_section_is_read(aircraft):
    from spin_ocp.recovery.problem import load_recovery_problem

    pr = load_recovery_problem(ROBUST, aircraft)
    assert pr.robust.scenarios == 4 and pr.robust.objective == "worst"
    assert Path(pr.robust.uncertainty_model).is_file()  # resolved next to the problem file
    assert load_recovery_problem("problems/recovery_min_altitude.toml", aircraft).robust is None


@pytest.mark.parametrize("old, new, what", [
    ("scenarios = 4", "scenarios = 0", "scenarios must be an integer >= 1"),
    ("scenarios = 4", "scenarios = -2", "scenarios must be an integer >= 1"),
    ("scenarios = 4", "scenarios = 2.5", "scenarios must be an integer >= 1"),
    ('objective = "worst"', 'objective = "max"', "objective 'max' unknown"),
    ("seed = 0", "seeds = 0", "unknown key(s) ['seeds'] in [robust]"),
    ("sigma_scale = 1.0", "sigma_scale = 0.0", "sigma_scale must be > 0"),
    ('thrust = "fixed"', 'thrust = "free"', "a [robust] recovery holds the thrust at the spin's thrust"),
])
def test_bad_robust_section(tmp_path, aircraft, old, new, what):
    from spin_ocp.recovery.problem import load_recovery_problem

    with pytest.raises(ProblemFileError, match=re.escape(what)):
        load_recovery_problem(_with(tmp_path, old, new), aircraft)


def test_nominal_recover_refuses_a_robust_problem(tmp_path):
    from spin_ocp.cli import main

    assert main(["recover", str(ROBUST), "--out", str(tmp_path / "r")]) == 2


def test_perturbed_database_round_trip(aircraft):
    """Nominal node values give back the data base; a draw changes base, aileron (not da = 0) and damping."""
    from spin_ocp.recovery.problem import load_recovery_problem
    from spin_ocp.recovery.robust import ScenarioFactory, perturbed_database

    pr = load_recovery_problem(ROBUST, aircraft)
    fac = ScenarioFactory(pr, pr.robust.uncertainty_model)
    db = aircraft.database
    same = perturbed_database(db, fac.tables, fac.tables.nominal_values)
    for f in ("base", "aileron", "damping"):
        assert np.array_equal(getattr(same, f), getattr(db, f))
    d = perturbed_database(db, fac.tables, fac.sampler.draw(np.random.default_rng(0)))
    zero = np.abs(db.aileron_breakpoints[0]) < 1e-12
    assert np.all(d.aileron[zero] == 0.0) and np.any(d.aileron != db.aileron)
    assert np.any(d.base != db.base) and np.any(d.damping[..., 4] != db.damping[..., 4])
    assert np.array_equal(d.damping[..., 1], db.damping[..., 1])  # off-diagonal terms unused (diagonal aircraft)


@pytest.mark.slow
def test_one_nominal_scenario_reproduces_the_nominal_optimum(aircraft):
    """K = 1 with the nominal tables is the nominal problem in another variable layout: same optimum.

    N = 25: at N = 20 the nominal solve stalls at a dual infeasibility near 0.1 after reaching
    its optimum (tests/test_recovery.py, test_cli_writes_outputs)."""
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.recovery import baselines as bl
    from spin_ocp.recovery.problem import load_recovery_problem
    from spin_ocp.recovery.robust import Scenario, solve_robust
    from spin_ocp.recovery.solve import solve_recovery
    from spin_ocp.recovery.transcription import nlp_model

    pr = load_recovery_problem(ROBUST, aircraft).with_options(N=25)
    pr = dataclasses.replace(pr, robust=dataclasses.replace(pr.robust, scenarios=1, objective="mean"))
    nom = solve_recovery(dataclasses.replace(pr, robust=None), resimulate=False, with_baselines=False, progress=None)
    full = SpinModel(aircraft)
    sc = Scenario(full, nlp_model(pr), bl.initial_spin_state(full, pr.initial), 0)
    rob = solve_robust(pr, nom.t, nom.u, nom.T, [sc], progress=None)
    assert rob.altitude_lost_m[0] == pytest.approx(nom.altitude_lost_m, abs=0.05)
    assert rob.T == pytest.approx(nom.T, abs=1e-3)
    assert np.allclose(rob.u, nom.u, atol=1e-3)


def test_validation_reports_each_tenth_of_the_draws_where_no_bar_is_drawn():
    """Without a bar (pipe, log, CI), validation says how far it is at each tenth of the draws,
    ending at all of them; with a bar, or without ``say``, it stays quiet."""
    import time

    from spin_ocp.progress import progress_enabled
    from spin_ocp.recovery.robust import _progress_lines

    chunks = [list(range(5))] * 39 + [[0, 1, 2]]  # 198 draws in chunks of 5
    lines = []
    with progress_enabled(False):
        after = _progress_lines(lines.append, chunks, 198, time.perf_counter())
        for k in range(1, len(chunks) + 1):
            after(k)
        _progress_lines(None, chunks, 198, 0.0)(40)
    counts = [int(re.match(r"validation: (\d+)/198 draws \(\d+ s\)$", s).group(1)) for s in lines]
    assert len(counts) == 10 and counts == sorted(counts) and counts[-1] == 198 and counts[0] == 20
    quiet = []
    with progress_enabled(True):
        _progress_lines(quiet.append, chunks, 198, 0.0)(40)
    assert quiet == []


def test_a_departing_flight_ends_where_it_leaves_the_sideslip_envelope(model, monkeypatch):
    """A run with ``beta_limit`` ends at the first output point past it (the same flight as
    without the limit up to there), the standard recovery's schedule raises DepartureError (and
    is the standard recovery's own schedule inside the limit), and the validation counts the
    flight as departed and not recovered."""
    from spin_ocp.dynamics import BETA_BOUND, IX
    from spin_ocp.errors import DepartureError, InputError
    from spin_ocp.recovery import baselines as bl
    from spin_ocp.recovery import robust
    from spin_ocp.recovery.problem import load_recovery_problem

    problem = load_recovery_problem(ROBUST)
    spin = bl.initial_spin_state(model, problem.initial)
    std = bl.standard_recovery(model, problem, spin)
    kt, ku, _ = bl.standard_recovery_knots(model, problem, spin, beta_limit=BETA_BOUND)  # nominal tables: inside
    assert np.array_equal(kt, std.knots_t) and np.array_equal(ku, std.knots_u) and std.time_to_level_s > 0
    beta = np.abs(std.sim.x[:, IX["beta"]])
    limit = 0.5 * (beta[0] + beta.max())  # crossed during the recovery, not at its start
    first = float(std.sim.t[np.argmax(beta > limit)])
    cut = bl.simulate_piecewise_linear(model, spin.x, std.knots_t, std.knots_u, 60.0, beta_limit=limit)
    assert abs(cut.metadata["departed_at_s"] - first) <= 0.05 + 1e-9 and cut.t[-1] == cut.metadata["departed_at_s"]
    assert abs(cut.x[-1, IX["beta"]]) > limit and np.all(np.abs(cut.x[:-1, IX["beta"]]) <= limit)
    n = min(cut.t.size, std.sim.t.size) - 1
    assert np.allclose(cut.x[:n], std.sim.x[:n], rtol=1e-5, atol=1e-5)

    tight = 0.5 * abs(spin.x[IX["beta"]])  # the spin itself is outside it: departs at once
    with pytest.raises(DepartureError, match=r"departed at t = 0\.05 s") as exc:
        bl.standard_recovery_knots(model, problem, spin, beta_limit=tight)
    assert exc.value.t_s == pytest.approx(0.05)
    monkeypatch.setattr(robust, "BETA_BOUND", tight)
    ok, lost, t, departed = robust._fly(problem, model, spin, std.knots_t, std.knots_u)
    assert (ok, departed, t) == (False, True, pytest.approx(0.05)) and np.isnan(lost)
    rows = [{"s": (True, 300.0, 9.0, False)}, {"s": (ok, lost, t, departed)}, None, {"s": (False, np.nan, np.nan, False)}]
    st = robust.validation_statistics(rows, ["s"])["s"]
    assert (st["recovered"], st["departed"], st["draws"]) == (1, 1, 3)
    with pytest.raises(InputError, match="beta_limit"):
        bl.simulate_piecewise_linear(model, spin.x, std.knots_t, std.knots_u, 60.0, beta_limit=-0.1)
