"""Optimal spin recovery: physics and agreement checks, not frozen numbers.

The aerodynamic tables are SYNTHETIC and being recalibrated, so the tests compare the optimum
with baselines simulated on the same model from the same spin, and the optimiser's trajectory
with an adaptive re-simulation of its own controls. CI budget: the solves use N = 40 (Table-1
spin), N = 20 (three further spins in one test, the seeded guess, and the infeasible case,
capped at 150 Ipopt iterations) and N = 25 (the command line on the shipped file, which stalls at
N = 20) instead of the file's N = 100 (coarser grids, N <= 12, need many more Ipopt iterations);
about 100 s in total on two cores.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.errors import ProblemFileError, SpinOcpError
from spin_ocp.units import DEG, FT, KT

PROBLEM_FILE = str(Path(__file__).resolve().parent.parent / "problems" / "recovery_min_altitude.toml")
#: re-simulation (adaptive CVODES, full model) vs optimiser nodes, N = 40, RK4 with 2 substeps
MISMATCH_BOUND = {"max_V_mps": 0.05, "max_angles_deg": 0.1, "max_rates_radps": 0.01, "max_altitude_m": 0.5,
                  "max_attitude_deg": 0.2}
TERMINAL_TOL = {"alpha_deg": 0.1, "rate_radps": 0.005, "gamma_deg": 0.1}  #: on the re-simulated end state


@pytest.fixture(scope="module")
def problem(aircraft):
    from spin_ocp.recovery import load_recovery_problem

    return load_recovery_problem(PROBLEM_FILE, aircraft=aircraft).with_options(N=40)


@pytest.fixture(scope="module")
def result(problem, model):
    from spin_ocp.recovery import solve_recovery

    return solve_recovery(problem, model=model, progress=None)


def test_problem_file_reads_and_rejects_unknown_keys(tmp_path, aircraft):
    from spin_ocp.recovery import load_recovery_problem

    p = load_recovery_problem(PROBLEM_FILE, aircraft=aircraft)
    assert p.objective == "min_altitude_loss" and p.options.N == 100 and p.options.integrator == "rk4"
    assert p.initial.altitude_m == pytest.approx(10000 * FT)
    assert p.initial.de == pytest.approx(-25 * DEG) and p.initial.dr == pytest.approx(-25 * DEG)
    assert p.terminal.alpha_max == pytest.approx(15 * DEG)
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(PROBLEM_FILE).read_text().replace("[terminal]", "[terminal]\nalpha_maxx_deg = 3"))
    with pytest.raises(ProblemFileError, match="alpha_maxx_deg"):
        load_recovery_problem(bad, aircraft=aircraft)
    bad.write_text('objective = "fastest"\n')
    with pytest.raises(ProblemFileError, match="objective"):
        load_recovery_problem(bad, aircraft=aircraft)


@pytest.mark.parametrize("path", sorted(Path(PROBLEM_FILE).parent.glob("recovery_*.toml")), ids=lambda p: p.name)
def test_every_recovery_problem_file_loads(path, aircraft):
    from spin_ocp.recovery import load_recovery_problem

    p = load_recovery_problem(path, aircraft=aircraft)
    assert p.name == path.stem and p.objective in ("min_altitude_loss", "min_time")


def test_nlp_alpha_dot_iterations_follow_the_sideslip_limit(problem):
    """The NLP's alpha-dot loop is cut by the contraction bound over the problem's own |beta|
    limit: the bound grows with tan(beta_max), so a wider limit takes at least as many
    iterations, each iteration count meets fixed_point_tol on the bound, and a limit where the
    bound reaches 1 is refused naming beta_max_deg."""
    import dataclasses

    from spin_ocp.dynamics import alpha_dot_gain_bound
    from spin_ocp.errors import ConvergenceError
    from spin_ocp.recovery.transcription import nlp_iterations

    def at(beta_deg):
        return dataclasses.replace(problem, path=dataclasses.replace(problem.path, beta_max=beta_deg * DEG))

    counts = []
    for beta_deg in (10.0, 30.0, 45.0, 60.0, 75.0):
        pr = at(beta_deg)
        n, tol = nlp_iterations(pr), pr.options.fixed_point_tol
        k = alpha_dot_gain_bound(pr.aircraft, pr.aircraft.aero, beta_max=beta_deg * DEG)
        assert k ** n / (1 - k) <= tol and (n == 2 or k ** (n - 1) / (1 - k) > tol)
        counts.append(n)
    assert counts == sorted(counts) and counts[-1] > counts[0]
    with pytest.raises(ConvergenceError, match="beta_max_deg"):
        nlp_iterations(at(89.9))


def test_fixed_thrust_enters_the_nlp_as_its_number(problem, model):
    """With thrust = "fixed" the dynamics read the spin's thrust itself: the constraints are the
    same function as with the thrust variables in them (where those sit at their pinned value),
    and the Hessian of the Lagrangian has no entry in a thrust row (the thrust rates' only
    entries are the rate regulariser's, with themselves and the final time); with thrust =
    "free" the dynamics bring thrust entries in."""
    import dataclasses

    from spin_ocp.recovery import baselines as bl
    from spin_ocp.recovery.transcription import NC, NX, build_nlp, nlp_model

    small = problem.with_options(N=6, compile=False)
    spin = bl.initial_spin_state(model, small.initial)
    fixed = build_nlp(small, spin.x, spin.u, nlp_model(small), say=None)
    free = build_nlp(dataclasses.replace(small, thrust="free"), spin.x, spin.u, nlp_model(small), say=None)
    nb, N = NX + 2 * NC, small.options.N
    thrust = [k * nb + NX + NC - 1 for k in range(N)] + [nb * N + NX + NC - 1]
    thrust_rate = [k * nb + NX + 2 * NC - 1 for k in range(N)]
    held = fixed.pack(np.tile(spin.x, (N + 1, 1)), np.tile(spin.u, (N + 1, 1)), np.zeros((N, NC)), 5.0)
    w = np.clip(held * (1 + 0.01 * np.random.default_rng(0).normal(size=fixed.n_w)), fixed.lbw, fixed.ubw)
    w[thrust + thrust_rate] = held[thrust + thrust_rate]  # the thrust where its bounds pin it
    assert np.array_equal(np.asarray(fixed.g_fn(w)), np.asarray(free.g_fn(w)))
    for nlp, touched in ((fixed, False), (free, True)):
        pairs = set(zip(*nlp.solver.get_function("nlp_hess_l").sparsity_out(0).get_triplet()))
        assert any(i in thrust or j in thrust for i, j in pairs) is touched
        rate_pairs = {(i, j) for i, j in pairs if i in thrust_rate or j in thrust_rate}
        regulariser = {(i, j) for i, j in rate_pairs if {i, j} <= set(thrust_rate) | {nlp.idx_T}}
        assert (rate_pairs == regulariser) is not touched


def test_load_factor_and_end_accelerations_are_the_models_at_the_nodes(problem, model):
    """The NLP reads each node's load factor and the last node's angular accelerations from the
    first stage of the interval that node starts (a zero-length one after the last node): at a
    perturbed point, the load-factor rows of g equal the NLP model's own nz output at nodes 1..N,
    and the accel_tol rows its (pdot, qdot, rdot) at node N under the final controls."""
    import dataclasses

    from spin_ocp.dynamics import IY
    from spin_ocp.recovery import baselines as bl
    from spin_ocp.recovery.transcription import NC, build_nlp, nlp_model

    small = problem.with_options(N=6, compile=False)
    small = dataclasses.replace(small, terminal=dataclasses.replace(small.terminal, accel_tol=0.05))
    inner = nlp_model(small)
    spin = bl.initial_spin_state(model, small.initial)
    nlp = build_nlp(small, spin.x, spin.u, inner, say=None)
    N, rng = small.options.N, np.random.default_rng(4)
    X = np.tile(spin.x, (N + 1, 1)) * (1 + 0.02 * rng.normal(size=(N + 1, spin.x.size)))
    C = np.tile(spin.u, (N + 1, 1)) + np.r_[0.05, 0.05, 0.02, 0.0] * rng.normal(size=(N + 1, NC))
    w = nlp.pack(X, C, np.zeros((N, NC)), 5.0)
    g = np.asarray(nlp.g_fn(w), float).ravel()
    phys = nlp.unpack(w)
    rows = [i for i, lab in enumerate(nlp.g_labels) if lab.startswith("load factor nz")]
    want = [float(inner.outputs(phys["X"][k], phys["C"][k])[IY["nz"]]) for k in range(1, N + 1)]
    assert len(rows) == N and np.allclose(g[rows], want, rtol=1e-12, atol=1e-12)
    acc = [i for i, lab in enumerate(nlp.g_labels) if "<= accel_tol" in lab]
    want = np.asarray(inner.f(phys["X"][N], phys["C"][N])).ravel()[3:6]
    assert len(acc) == 3 and np.allclose(g[acc], want, rtol=1e-12, atol=1e-12)


def test_optimum_beats_the_baselines(result, model):
    s = result.summary()
    assert s["ipopt_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert s["altitude_lost_m"] < s["baseline_standard_altitude_lost_m"]
    # the report's sequence (controls to the 90 kt glide trim) may never reach gamma >= 0: then it
    # is no baseline, and the result says so rather than inventing one
    if "baseline_report_altitude_lost_m" in s:
        assert s["altitude_lost_m"] < s["baseline_report_altitude_lost_m"]
    else:
        from spin_ocp.recovery import baselines

        assert "report" not in result.baselines
        with pytest.raises(SpinOcpError, match="did not reach level flight"):
            baselines.report_recovery(model, result.problem, result.spin)
    # the re-simulated optimum, not only the optimiser's nodes, beats them too
    assert s["resimulation_mismatch"]["resim_altitude_lost_m"] < s["baseline_standard_altitude_lost_m"]
    # a real recovery: rotation stops, and the spin's descent is arrested within the envelope
    assert 0 < s["time_to_stop_rotation_s"] < s["time_to_level_s"]
    n_min, n_max, vmax = result.problem.envelope()
    assert n_min - 1e-3 <= s["min_nz"] and s["peak_nz"] <= n_max + 1e-3
    assert s["peak_speed_mps"] <= vmax + 1e-6


def test_resimulation_matches_optimiser(result):
    mm = result.mismatch
    for k, bound in MISMATCH_BOUND.items():
        assert mm[k] < bound, (k, mm[k], bound)
    # the solver's own judgement against the problem's tolerance agrees
    s = result.summary()
    assert s["resimulation_ok"] is True and s["resimulation_exceeded"] == []
    assert result.trusted


def test_untrusted_when_tolerance_is_exceeded(result):
    from dataclasses import replace

    tight = result.problem.with_options(resim_tolerance={"max_altitude_m": 1e-12})
    res = replace(result, problem=tight)
    assert not res.trusted
    s = res.summary()
    assert s["resimulation_ok"] is False and "max_altitude_m" in s["resimulation_exceeded"][0]


def test_control_limits_checked_against_the_aircraft(tmp_path, aircraft):
    from spin_ocp.errors import ControlLimitError
    from spin_ocp.recovery import RecoveryProblem, load_recovery_problem

    lo, hi = aircraft.controls.limits["de"]
    with pytest.raises(ControlLimitError, match="de"):
        RecoveryProblem(aircraft, limits={"de": (lo - 5 * DEG, hi)})
    bad = tmp_path / "wide.toml"
    bad.write_text(f"[controls]\nde_deg = [{lo / DEG - 5:g}, {hi / DEG:g}]\n")
    with pytest.raises(ProblemFileError, match="de_deg"):
        load_recovery_problem(bad, aircraft=aircraft)
    # a baseline elevator outside the (narrowed) limits is refused, not clipped
    bad.write_text("[controls]\nde_deg = [-20, 5]\n[baselines]\nstandard_de_forward_deg = 10\n")
    with pytest.raises(ProblemFileError, match="standard_de_forward_deg"):
        load_recovery_problem(bad, aircraft=aircraft)


def test_baseline_schedule_is_validated(result, model):
    from spin_ocp.errors import ControlLimitError
    from spin_ocp.recovery.baselines import simulate_piecewise_linear

    hi = model.aircraft.controls.limits["dr"][1]
    ku = np.vstack([result.spin.u, result.spin.u])
    ku[1, 1] = hi + 5 * DEG
    with pytest.raises(ControlLimitError, match="dr"):
        simulate_piecewise_linear(model, result.spin.x, [0.0, 1.0], ku, 1.0)


def test_terminal_conditions_met_by_resimulation(result):
    tc, mm = result.problem.terminal, result.mismatch
    assert mm["resim_final_alpha_deg"] <= tc.alpha_max / DEG + TERMINAL_TOL["alpha_deg"]
    assert np.all(np.abs(mm["resim_final_rates_radps"]) <= tc.rate_tol + TERMINAL_TOL["rate_radps"])
    assert mm["resim_final_gamma_deg"] >= tc.gamma_min / DEG - TERMINAL_TOL["gamma_deg"]


def test_controls_within_limits_and_rate_limits(result):
    pr = result.problem
    lim, rl = pr.control_limits(), pr.control_rate_limits()
    h = result.T / (len(result.t) - 1)
    for j, n in enumerate(("de", "dr", "da")):
        u = result.u[:, j]
        assert lim[n][0] - 1e-6 <= u.min() and u.max() <= lim[n][1] + 1e-6, n
        assert np.all(np.abs(np.diff(u)) / h <= rl[n] * (1 + 1e-6) + 1e-9), n
        assert np.all(np.abs(result.rates[:, j]) <= rl[n] * (1 + 1e-6)), n
    assert np.allclose(result.u[:, 3], pr.initial.thrust_N)  # thrust fixed by default
    # the controls start at the spin's (continuity of the control states)
    assert np.allclose(result.u[0], result.spin.u)


def test_infeasible_rate_limit_is_reported(aircraft, model):
    from spin_ocp.recovery import RecoveryProblem, solve_recovery
    from spin_ocp.recovery.solve import RecoveryInfeasibleError

    slow = {n: 0.1 * DEG for n in ("de", "dr", "da")}  # 0.1 deg/s: the surfaces barely move in 5 s
    pr = RecoveryProblem(aircraft, rate_limits=slow, T_max_s=5.0).with_options(N=20, max_iter=150)
    with pytest.raises(RecoveryInfeasibleError) as info:
        solve_recovery(pr, model=model, progress=None, with_baselines=False)
    msg = str(info.value)
    assert isinstance(info.value, SpinOcpError)
    assert "terminal" in msg and "rate limit" in msg and "T_max_s" in msg
    assert info.value.violations


def test_report_recovery_seeds_the_guess_when_the_standard_one_fails(aircraft, model, monkeypatch):
    """Without the standard recovery (here: made to fail) the report's recovery is the initial guess,
    and the optimum still beats it. The report's sequence returns the controls to a glide trim; at
    90 kt the shipped aircraft then glides down without ever reaching gamma >= 0, so this problem
    trims for 85 kt, from which the pull-out does level off."""
    import dataclasses

    from spin_ocp.recovery import RecoveryProblem, baselines, solve_recovery

    def unavailable(*args, **kwargs):
        raise SpinOcpError("standard recovery made unavailable by the test")

    monkeypatch.setattr(baselines, "standard_recovery", unavailable)
    said = []
    pr = RecoveryProblem(aircraft).with_options(N=20)
    pr = dataclasses.replace(pr, baselines=dataclasses.replace(pr.baselines, report_trim_speed_mps=85 * KT))
    res = solve_recovery(pr, model=model, progress=said.append)
    assert "initial guess: the report's recovery" in said
    assert set(res.baselines) == {"report"}
    assert res.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert res.altitude_lost_m < res.baselines["report"].altitude_lost_m
    assert abs(res.x[-1, 3:6]).max() <= pr.terminal.rate_tol + 1e-6


@pytest.mark.slow
def test_converges_for_three_more_spins(aircraft, model):
    """6 000 ft, 14 000 ft and a spin with aileron (da = +10 deg), N = 20 for CI time."""
    from spin_ocp.recovery import InitialSpin, RecoveryProblem, solve_recovery

    cases = [InitialSpin(altitude_m=6000 * FT), InitialSpin(altitude_m=14000 * FT), InitialSpin(da=10 * DEG)]
    lost = []
    for init in cases:
        pr = RecoveryProblem(aircraft, initial=init).with_options(N=20)
        res = solve_recovery(pr, model=model, progress=None, with_baselines=False)
        assert res.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        assert res.altitude_lost_m < res.baselines["standard"].altitude_lost_m
        assert res.mismatch["max_altitude_m"] < 2.0
        assert abs(res.x[-1, 3:6]).max() <= pr.terminal.rate_tol + 1e-6
        lost.append(res.altitude_lost_m)
    # thinner air at 14 000 ft: the same recovery needs more height than at 6 000 ft
    assert lost[1] > lost[0]


def test_cli_writes_outputs(tmp_path, monkeypatch):
    """The command on the shipped problem file (N = 25 to keep CI short: at N = 20 its solve stalls
    at a dual infeasibility near 0.1 after reaching the optimum); outputs and --force."""
    from spin_ocp.cli import main

    out = tmp_path / "rec"
    assert main(["recover", PROBLEM_FILE, "--out", str(out), "--N", "25"]) == 0
    s = json.loads((out / "summary.json").read_text())
    for key in ("altitude_lost_m", "baseline_standard_altitude_lost_m",
                "time_to_stop_rotation_s", "time_to_level_s", "peak_nz", "peak_speed_mps", "peak_speed_kt",
                "ipopt_status", "iterations", "solve_time_s", "resimulation_mismatch", "initial_spin"):
        assert key in s, key
    header = (out / "controls.csv").read_text().splitlines()[0]
    assert header == "time_s,de_deg,dr_deg,da_deg,thrust_N"
    assert (out / "trajectory.csv").exists() and (out / "recovery_controls_states.png").stat().st_size > 1000
    assert main(["recover", PROBLEM_FILE, "--out", str(out), "--N", "25"]) == 2  # refuses without --force
    # the final line tolerates a baseline that failed (solve_recovery keeps going without it)
    from spin_ocp.cli.recover import summary_line

    s.pop("baseline_report_altitude_lost_m", None)
    assert "report sequence n/a" in summary_line(s)
    cols = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert cols[0] == "t_s" and "alpha_deg" in cols and "de_deg" in cols and "thrust_N" in cols


def test_terminal_accelerations_hold_the_final_rates(tmp_path, aircraft, model, result):
    """With [terminal] accel_tol_radps2 the full model's angular accelerations at the final node,
    under the final controls, are within it (the NLP's model cuts the alpha-dot loop: 1e-4 rad/s^2
    of margin for that); the shipped problem without it ends outside that tolerance, so the condition acts.
    Zero or negative tolerances are refused."""
    import dataclasses

    from spin_ocp.recovery import load_recovery_problem, solve_recovery

    tol = 0.05

    def end_accel(res):
        return np.abs(np.asarray(model.f(res.x[-1], res.u[-1])).ravel()[3:6])

    assert end_accel(result).max() > tol
    pr = result.problem.with_options(N=20, compile=False)
    pr = dataclasses.replace(pr, terminal=dataclasses.replace(pr.terminal, accel_tol=tol))
    res = solve_recovery(pr, model=model, progress=None, with_baselines=False)
    assert res.ipopt_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert end_accel(res).max() <= tol + 1e-4  # measured 0.049956 rad/s^2 at N = 20
    assert abs(res.x[-1, 3:6]).max() <= pr.terminal.rate_tol + 1e-6
    assert res.problem.describe()["terminal"]["accel_tol_radps2"] == tol
    bad = tmp_path / "bad.toml"
    for value in ("0.0", "-0.1", '"small"'):
        bad.write_text(Path(PROBLEM_FILE).read_text().replace("[terminal]", f"[terminal]\naccel_tol_radps2 = {value}"))
        with pytest.raises(ProblemFileError, match="accel_tol_radps2"):
            load_recovery_problem(bad, aircraft=aircraft)
