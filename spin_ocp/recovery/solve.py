"""Solve a recovery problem: initial guess from the standard recovery, homotopy, honesty check.

Stages (one NLP graph and one Ipopt solver, built once; stages change bounds and a parameter):

1. **soft** — the terminal conditions carry slacks s >= 0 with an exact L1 penalty (weight
   ``rho`` = 100 in scaled units), warm-started from the standard recovery resampled on the grid.
   Always feasible, so it converges from a poor guess; positive slacks at its optimum mean the
   terminal conditions cannot be met (the problem is infeasible, see below).
2. **hard** — slacks fixed to 0, warm-started from stage 1 (primal and multipliers).

Honesty check (Dymos style): the optimal control history, piecewise linear as transcribed, is
fed to the adaptive CVODES simulator with the *full* model (not the NLP's cut fixed point) from
the same spin; the state mismatch against the optimiser's nodes is reported per group and judged
against the problem's tolerance (``RecoveryProblem.resimulation_tolerance()``, defaults 0.5 deg,
0.02 rad/s, 0.2 m/s, 2 m): ``summary()['resimulation_ok']`` and :attr:`RecoveryResult.trusted`,
with a printed WARNING when it is exceeded.

Infeasible problems raise :class:`RecoveryInfeasibleError` naming the terminal conditions that
stayed violated (positive slacks), the largest constraint violations at Ipopt's last iterate,
and the controls that sat on their limits or rate limits.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import IX, IY, SpinModel
from ..errors import SpinOcpError
from ..progress import bars_on
from ..progress import progress as progress_bar
from ..units import DEG, KT
from . import baselines as bl
from .transcription import NC, NX, SLACK_NAMES, build_nlp, nlp_model

RHO_SOFT = 100.0  #: L1 penalty of the terminal slacks in stage 1 (scaled objective units)
HARD_SKIP_TOL = 1e-7  #: stage-1 slacks below this: stage 2 is not needed
SLACK_TOL = 1e-4  #: slack (rad, rad/s, (m/s)/10) above which a terminal condition counts as unmet
STATE_GROUPS = {"V_mps": [IX["V"]], "angles_deg": [IX["alpha"], IX["beta"]],
                "rates_radps": [IX["p"], IX["q"], IX["r"]], "altitude_m": [IX["altitude"]]}


class RecoveryInfeasibleError(SpinOcpError):
    """No recovery meets the terminal conditions within the limits; names the binding constraints."""

    def __init__(self, message, closest=None, violations=None):
        super().__init__(message)
        self.closest = closest
        self.violations = violations or []


@dataclass(frozen=True)
class Stage:
    name: str
    status: str
    iterations: int
    solve_time_s: float
    objective: float
    max_slack: float


@dataclass(frozen=True)
class RecoveryResult:
    """An optimal recovery: node trajectories (SI), stages, baselines and the re-simulation."""

    problem: object
    t: np.ndarray  #: node times (N+1)
    x: np.ndarray  #: (N+1, 13)
    u: np.ndarray  #: (N+1, 4), piecewise linear in between
    rates: np.ndarray  #: (N, 4) control rates per interval
    T: float
    y: np.ndarray  #: outputs at the nodes (full model)
    spin: object
    stages: tuple
    ipopt_status: str
    iterations: int
    solve_time_s: float
    hessian: str
    solver_kind: str = ""  #: "compiled C (from the cache)", "compiled C (compiled now in X s)" or "virtual machine ..."
    resim: object = None  #: Trajectory of the re-simulated optimal controls
    mismatch: dict = field(default_factory=dict)
    baselines: dict = field(default_factory=dict)

    def resimulation_check(self) -> tuple:
        """(ok, exceeded): the re-simulation mismatch against the problem's tolerance
        (:meth:`RecoveryProblem.resimulation_tolerance`); ok is None when not re-simulated, and
        exceeded lists ``"key value > tolerance"`` for each group beyond it."""
        if self.resim is None or not self.mismatch:
            return None, []
        tol = self.problem.resimulation_tolerance()
        exceeded = [f"{k} {self.mismatch[k]:.3g} > {v:g}" for k, v in tol.items()
                    if not self.mismatch.get(k, float("inf")) <= v]
        return not exceeded, exceeded

    @property
    def trusted(self) -> bool:
        """True when an adaptive re-simulation of the optimal controls reproduces the optimiser's
        trajectory within the problem's tolerance (False if it does not, or was not run)."""
        return self.resimulation_check()[0] is True

    @property
    def altitude_lost_m(self) -> float:
        return float(self.x[0, IX["altitude"]] - np.min(self.x[:, IX["altitude"]]))

    def time_to_stop_rotation_s(self, stop_rate=None):
        """First node time after which the yaw rate |r| stays below ``stop_rate``."""
        stop_rate = self.problem.baselines.standard_stop_rate if stop_rate is None else stop_rate
        above = np.nonzero(np.abs(self.x[:, IX["r"]]) >= stop_rate)[0]
        if above.size == 0:
            return 0.0
        k = int(above[-1]) + 1
        return float(self.t[min(k, len(self.t) - 1)])

    def summary(self) -> dict:
        pr = self.problem
        out = {
            "problem": pr.name, "aircraft": pr.aircraft.label,
            "data": pr.aircraft.data_statement,
            "objective": pr.objective, "altitude_lost_m": self.altitude_lost_m,
            "time_to_stop_rotation_s": self.time_to_stop_rotation_s(),
            "time_to_stop_rotation_definition": f"yaw rate |r| < {pr.baselines.standard_stop_rate:g} rad/s from then on",
            "time_to_level_s": self.T, "time_to_level_definition": "final time: terminal conditions met "
            "(alpha, body rates, gamma >= gamma_min)",
            "peak_nz": float(np.max(self.y[:, IY["nz"]])), "min_nz": float(np.min(self.y[:, IY["nz"]])),
            "peak_speed_mps": float(np.max(self.x[:, 0])), "peak_speed_kt": float(np.max(self.x[:, 0]) / KT),
            "final_alpha_deg": float(self.x[-1, 1] / DEG), "final_gamma_deg": float(self.y[-1, IY["gamma"]] / DEG),
            "final_rates_radps": self.x[-1, 3:6].tolist(), "final_speed_mps": float(self.x[-1, 0]),
            "ipopt_status": self.ipopt_status, "iterations": self.iterations, "solve_time_s": self.solve_time_s,
            "hessian": self.hessian, "solver": self.solver_kind,
            "stages": [s.__dict__ for s in self.stages],
            "resimulation_mismatch": self.mismatch,
            "resimulation_tolerance": pr.resimulation_tolerance(),
            "resimulation_ok": self.resimulation_check()[0],
            "resimulation_exceeded": self.resimulation_check()[1],
            "initial_spin": self.spin.describe(),
            "formulation": pr.describe(),
        }
        for name, b in self.baselines.items():
            out[f"baseline_{name}_altitude_lost_m"] = b.altitude_lost_m
            out[f"baseline_{name}"] = b.summary()
        return out


# ---- initial guess ----------------------------------------------------------------------------
def _resample(traj_t, traj_x, knots_t, knots_u, T, N):
    t = np.linspace(0.0, T, N + 1)
    X = np.column_stack([np.interp(t, traj_t, traj_x[:, j]) for j in range(NX)])
    X[:, 6:10] /= np.linalg.norm(X[:, 6:10], axis=1)[:, None]
    C = np.column_stack([np.interp(t, knots_t, knots_u[:, j]) for j in range(NC)])
    R = np.diff(C, axis=0) / (T / N)
    return t, X, C, R


def guess_from_baseline(nlp, base, problem):
    """A baseline recovery resampled on the grid, final time = its time to level flight."""
    T = float(np.clip(base.time_to_level_s, problem.T_min_s, problem.T_max_s))
    tr = base.sim
    if tr.t[-1] < T:  # hold the last state (only when T was clipped upwards)
        T = float(tr.t[-1])
    _, X, C, R = _resample(tr.t, tr.x, base.knots_t, base.knots_u, T, nlp.N)
    return X, C, R, T


def guess_spin_held(model, nlp, spin, problem):
    """Fallback guess when no baseline recovers: the spin simulated with its controls held."""
    T = float(np.clip(10.0, problem.T_min_s, problem.T_max_s))
    kt, ku = np.array([0.0, T]), np.vstack([spin.u, spin.u])
    tr = bl.simulate_piecewise_linear(model, spin.x, kt, ku, T, T / nlp.N, "spin held")
    _, X, C, R = _resample(tr.t, tr.x, kt, ku, T, nlp.N)
    return X, C, R, T


# ---- solve ------------------------------------------------------------------------------------
def _controls_on_limits(nlp, sol, problem):
    lim, rl = problem.control_limits(), problem.control_rate_limits()
    msgs = []
    for j, n in enumerate(("de", "dr", "da")):
        c, r = sol["C"][:, j], sol["R"][:, j]
        lo, hi = lim[n]
        f_lim = np.mean((np.abs(c - lo) < 1e-3 * (hi - lo)) | (np.abs(c - hi) < 1e-3 * (hi - lo)))
        f_rate = np.mean(np.abs(np.abs(r) - rl[n]) < 1e-3 * rl[n])
        if f_lim > 0.2:
            msgs.append(f"{n} on its travel limit [{lo / DEG:.3g}, {hi / DEG:.3g}] deg for {100 * f_lim:.0f}% of the nodes")
        if f_rate > 0.2:
            msgs.append(f"{n} on its rate limit {rl[n] / DEG:.3g} deg/s for {100 * f_rate:.0f}% of the intervals")
    if abs(sol["T"] - problem.T_max_s) < 1e-3 * problem.T_max_s:
        msgs.append(f"final time on its upper bound T_max_s = {problem.T_max_s:g} s")
    return msgs


def _run(nlp, w0, lbw, ubw, rho, lam_x0=None, lam_g0=None):
    args = dict(x0=w0, lbx=lbw, ubx=ubw, lbg=nlp.lbg, ubg=nlp.ubg, p=nlp.parameters(rho))
    if lam_x0 is not None:
        args.update(lam_x0=lam_x0, lam_g0=lam_g0)
    t0 = time.perf_counter()
    sol = nlp.solver(**args)
    dt = time.perf_counter() - t0
    st = nlp.solver.stats()
    return sol, str(st["return_status"]), int(st.get("iter_count", 0)), dt


def solve_recovery(problem, model=None, progress=print, resimulate=True, with_baselines=True,
                   dt_out=None) -> RecoveryResult:
    """Solve ``problem``; returns a :class:`RecoveryResult` or raises :class:`RecoveryInfeasibleError`."""
    full = model or SpinModel(problem.aircraft)
    say = progress or (lambda *a, **k: None)
    spin = bl.initial_spin_state(full, problem.initial)
    say(f"recovery: spin alpha {spin.x[1] / DEG:.1f} deg, V {spin.x[0]:.1f} m/s, Omega* "
        f"{spin.outputs.get('omega_star', float('nan')):.3f}, altitude {spin.x[12]:.0f} m ({spin.source})")
    bases = {}
    try:
        std = bl.standard_recovery(full, problem, spin)
        bases["standard"] = std
    except SpinOcpError as exc:  # e.g. rate limits so slow that the standard recovery never ends
        std = None
        say(f"baseline standard: unavailable ({exc})")
    if with_baselines:
        try:
            bases["report"] = bl.report_recovery(full, problem, spin)
        except SpinOcpError as exc:
            say(f"baseline report: unavailable ({exc})")
    guess = std if std is not None else bases.get("report")
    say("initial guess: " + ("the standard recovery" if std is not None else
                             "the report's recovery" if guess is not None else "the spin held (no baseline recovers)"))
    for n, b in bases.items():
        say(f"baseline {n}: altitude lost {b.altitude_lost_m:.1f} m, level after {b.time_to_level_s:.2f} s")
    t_build = time.perf_counter()
    bar = {"now": None}  # the progress bar of the stage being solved (Ipopt iterations)
    on_iteration = (lambda: bar["now"].update(1)) if bars_on() else None
    nlp = build_nlp(problem, spin.x, spin.u, nlp_model(problem), on_iteration=on_iteration, say=say)
    say(f"NLP built: N = {nlp.N}, {nlp.n_w} variables, {len(nlp.lbg)} constraints, Hessian {nlp.hessian}, "
        f"{_solver_kind(nlp.build)} ({time.perf_counter() - t_build:.2f} s)")
    if guess is not None:
        X, C, R, T = guess_from_baseline(nlp, guess, problem)
    else:
        X, C, R, T = guess_spin_held(full, nlp, spin, problem)
    lim = problem.control_limits()
    lo = np.array([lim["de"][0], lim["dr"][0], lim["da"][0], -np.inf])
    hi = np.array([lim["de"][1], lim["dr"][1], lim["da"][1], np.inf])
    C = np.clip(C, lo, hi)
    rl = problem.control_rate_limits()
    rmax = np.array([rl["de"], rl["dr"], rl["da"], 0.0 if problem.thrust == "fixed" else problem.thrust_rate_Nps])
    R = np.clip(np.diff(C, axis=0) / (T / nlp.N), -rmax, rmax)
    C = C[0] + np.vstack([np.zeros(NC), np.cumsum(R * (T / nlp.N), axis=0)])  # consistent with the rates
    w0 = nlp.pack(X, C, R, T)
    w0 = np.clip(w0, nlp.lbw, nlp.ubw)
    stages = []
    # stage 1: soft terminal conditions
    with progress_bar(desc="recovery stage 1 (soft terminal), Ipopt", unit="it") as bar["now"]:
        sol, status, it, dt = _run(nlp, w0, nlp.lbw, nlp.ubw, RHO_SOFT)
    s1 = nlp.unpack(sol["x"])
    stages.append(Stage("soft terminal (L1 slacks)", status, it, dt, float(sol["f"]), float(np.max(s1["s"]))))
    say(f"stage 1 soft terminal: {status}, {it} iterations, {dt:.1f} s, T {s1['T']:.2f} s, "
        f"altitude lost {spin.x[12] - s1['X'][:, IX['altitude']].min():.1f} m, max slack {np.max(s1['s']):.2e}")
    w_last = np.asarray(sol["x"], float).ravel()
    unmet = [(SLACK_NAMES[i], float(v)) for i, v in enumerate(s1["s"]) if v > SLACK_TOL]
    if unmet or status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        _raise_infeasible(nlp, problem, w_last, s1, status, unmet, stages)
    # stage 2: hard terminal conditions (slacks fixed to 0). The L1 penalty is exact, so when
    # stage 1 already met every terminal condition (slacks below HARD_SKIP_TOL) it *is* the
    # hard solution and stage 2 is skipped.
    if float(np.max(s1["s"])) <= HARD_SKIP_TOL:
        s2 = dict(s1)
        s2["s"] = np.zeros_like(s1["s"])
        stages.append(Stage("hard terminal (skipped: stage 1 slacks already 0)", status, 0, 0.0,
                            float(sol["f"]), 0.0))
        say("stage 2 hard terminal: skipped, stage 1 met every terminal condition exactly")
    else:
        ubw = nlp.ubw.copy()
        ubw[nlp.idx_s] = 0.0
        w1 = w_last.copy()
        w1[nlp.idx_s] = 0.0
        with progress_bar(desc="recovery stage 2 (hard terminal), Ipopt", unit="it") as bar["now"]:
            sol, status, it, dt = _run(nlp, w1, nlp.lbw, ubw, RHO_SOFT, sol["lam_x"], sol["lam_g"])
        s2 = nlp.unpack(sol["x"])
        stages.append(Stage("hard terminal", status, it, dt, float(sol["f"]), 0.0))
        say(f"stage 2 hard terminal: {status}, {it} iterations, {dt:.1f} s, T {s2['T']:.2f} s, "
            f"altitude lost {spin.x[12] - s2['X'][:, IX['altitude']].min():.1f} m")
        w_last = np.asarray(sol["x"], float).ravel()
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            _raise_infeasible(nlp, problem, w_last, s2, status, [], stages)
    t = np.linspace(0.0, s2["T"], nlp.N + 1)
    Y = np.array([np.asarray(full.outputs(xk, ck), float).ravel() for xk, ck in zip(s2["X"], s2["C"])])
    res = RecoveryResult(problem, t, s2["X"], s2["C"], s2["R"], s2["T"], Y, spin, tuple(stages), status,
                         sum(s.iterations for s in stages), sum(s.solve_time_s for s in stages), nlp.hessian,
                         _solver_kind(nlp.build), baselines=bases)
    if resimulate:
        traj, mm = resimulate_result(full, res, dt_out)
        res = RecoveryResult(**{**res.__dict__, "resim": traj, "mismatch": mm})
        say("re-simulation mismatch (adaptive CVODES, full model): " +
            ", ".join(f"{k} {v:.3g}" for k, v in mm.items() if k.startswith("max_")))
        ok, exceeded = res.resimulation_check()
        if not ok:
            say("WARNING: the re-simulated optimal controls do not reproduce the optimiser's trajectory ("
                + "; ".join(exceeded) + "); the result is not trusted: raise [transcription] N or substeps, "
                "or use integrator = \"cvodes\"")
    return res


def _solver_kind(build) -> str:
    """How the NLP's functions run, for messages and the summary."""
    if build is None or not build.compiled:
        return "virtual machine" + (f" ({build.message})" if build is not None and build.message else "")
    if build.cache_hit:
        return "compiled C (from the cache)"
    return f"compiled C (compiled now in {build.compile_time_s:.1f} s)"


def _raise_infeasible(nlp, problem, w, sol, status, unmet, stages):
    viol = nlp.violations(w)
    bounds = _controls_on_limits(nlp, sol, problem)
    parts = []
    if status in ("Maximum_Iterations_Exceeded", "Maximum_CpuTime_Exceeded", "Maximum_WallTime_Exceeded"):
        parts.append(f"Ipopt stopped at its limit (max_iter = {problem.options.max_iter}) before converging, "
                     "so this may also be slow convergence: raise [transcription] max_iter or N")
    if unmet:
        parts.append("terminal conditions not met at the best compromise: " +
                     ", ".join(f"{n} (violated by {v:.3g})" for n, v in unmet))
    if viol:
        parts.append("largest constraint violations at Ipopt's last iterate: " +
                     "; ".join(f"{n}: {v:.3g}" for n, v in viol))
    if bounds:
        parts.append("likely binding: " + "; ".join(bounds))
    raise RecoveryInfeasibleError(
        f"no spin recovery of problem '{problem.name}' found (Ipopt: {status}). " + ". ".join(parts) +
        ". Try wider control travel or faster rate limits, a larger T_max_s, or looser terminal conditions "
        "([terminal] alpha_max_deg, rate_tol_radps)",
        closest={"solution": sol, "stages": stages}, violations=viol + unmet)


# ---- honesty check ----------------------------------------------------------------------------
def resimulate_result(model, res, dt_out=None):
    """Re-integrate the optimal piecewise-linear controls adaptively; mismatch per state group."""
    h = res.T / (len(res.t) - 1)
    traj = bl.simulate_piecewise_linear(model, res.x[0], res.t, res.u, res.T, dt_out or h, "optimal (re-simulated)")
    Xs = np.column_stack([np.interp(res.t, traj.t, traj.x[:, j]) for j in range(NX)])
    d = np.abs(Xs - res.x)
    mm = {}
    for name, idx in STATE_GROUPS.items():
        v = d[:, idx].max()
        mm[f"max_{name}"] = float(v / DEG if name == "angles_deg" else v)
    # attitude: angle of the relative rotation between the two quaternions
    qa, qb = Xs[:, 6:10], res.x[:, 6:10] / np.linalg.norm(res.x[:, 6:10], axis=1)[:, None]
    dots = np.clip(np.abs(np.sum(qa * qb, axis=1)), 0, 1)
    mm["max_attitude_deg"] = float(np.max(2 * np.arccos(dots)) / DEG)
    mm["compared_at"] = "the N+1 shooting nodes"
    # terminal conditions on the re-simulated trajectory
    yN = np.asarray(model.outputs(traj.x[-1], traj.u[-1]), float).ravel()
    mm["resim_final_alpha_deg"] = float(traj.x[-1, 1] / DEG)
    mm["resim_final_rates_radps"] = traj.x[-1, 3:6].tolist()
    mm["resim_final_gamma_deg"] = float(yN[IY["gamma"]] / DEG)
    mm["resim_altitude_lost_m"] = float(traj.x[0, 12] - np.min(traj.x[:, 12]))
    return traj, mm
