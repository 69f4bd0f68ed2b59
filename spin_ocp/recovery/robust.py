"""Robust spin recovery: one control schedule optimised over K perturbed table sets at once.

Multi-scenario direct multiple shooting. The K scenarios are table sets drawn from an uncertainty
model (:mod:`spin_ocp.uncertainty.model`); each is an ordinary :class:`~spin_ocp.aero.TableAero`
built from the perturbed data base, with its own steady spin to start from. Decision variables
(scaled as in :mod:`.transcription`):

    w = (C_0..C_N, R_0..R_{N-1}, T,  X^1_0..X^1_N, ..., X^K_0..X^K_N,  z_1..z_K, tau, s^1..s^K)

controls C (as states) and their rates R and the final time T are shared; states X^s, lowest
altitudes z_s and terminal slacks s^s are per scenario. Constraints per scenario are those of
the nominal transcription (continuity through that scenario's RK4 interval Function mapped over
N, load factor, altitude >= z_s, terminal conditions with slacks); the controls obey
C_{k+1} = C_k + h R_k. Objective: ``worst`` minimises tau >= (h0_s - z_s) for all s (epigraph),
``mean`` the mean of (h0_s - z_s); plus the nominal problem's time weight, control-rate
regulariser and (soft stage) slack penalty. The soft/hard homotopy is that of :mod:`.solve`.

Validation (:func:`validate_schedules`): fresh draws (another seed stream), each with its own
spin, re-simulated by adaptive CVODES on the full model under each schedule (open-loop schedules
hold their final controls afterwards; the standard recovery is re-planned per draw, as a pilot
flies it). A draw is *recovered* when, before ``t_max_s``, gamma >= gamma_min with alpha <=
alpha_max and yaw rate |r| below the standard stop rate; altitude lost is measured to then.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import time

import casadi as ca
import numpy as np

from ..dynamics import BETA_BOUND, IX, SpinModel, altitude_rate
from ..errors import DepartureError, SpinOcpError
from . import baselines as bl
from .transcription import (ALT_SCALE, C_SCALE, NC, NX, R_SCALE, SLACK_NAMES, SLACK_SCALE, STATE_BOX, T_SCALE,
                            X_SCALE, Z_SCALE, interval_function, nlp_iterations, shoot_nodes,
                            thrust_as_constant)

RHO_SOFT = 100.0
SLACK_TOL = 1e-4
MAX_REDRAWS = 5  #: per scenario: draws without a spin are replaced, at most this many times


def make_nlp_solver(name, nlp, options, compile=None):
    """The one place the robust problem's Ipopt solver is created: compiled C from the cache
    where ``compile`` allows (:func:`spin_ocp.compiled.make_nlpsol`), else the virtual machine."""
    from ..compiled import make_nlpsol

    return make_nlpsol(name, nlp, options, compile=compile)


# ---- scenarios --------------------------------------------------------------------------------
@dataclasses.dataclass
class Scenario:
    """One perturbed table set: full model (simulation), NLP model, and its spin."""

    model: object
    nlp_model: object
    spin: object
    seed: int


def perturbed_database(database, tables, values):
    """The data base with node values replaced (dict table -> node array of ParametricTables)."""
    damping = np.array(database.damping, float)
    from ..aerodata.tables import DAMPING_FULL

    idx = [DAMPING_FULL.index(n) for n in tables.damping_names]
    damping[..., idx] = values["damping"]
    return dataclasses.replace(database, base=values["base"], aileron=values["aileron"], damping=damping)


class ScenarioFactory:
    """Builds scenario models from seeds: draw -> perturbed data base -> TableAero -> SpinModel."""

    def __init__(self, problem, model_file, sigma_scale=1.0):
        from ..uncertainty.model import FieldSampler, load_uncertainty_model
        from ..uncertainty.parametric import ParametricTables

        ac = problem.aircraft
        self.problem = problem
        self.tables = ParametricTables(ac.database, full_damping=(ac.damping == "full"))
        self.umodel = load_uncertainty_model(model_file, self.tables).scaled(sigma_scale)
        self.sampler = FieldSampler(self.umodel, self.tables)
        self._iterations = nlp_iterations(problem)

    def models(self, seed):
        from ..aero import TableAero

        ac = self.problem.aircraft
        vals = self.sampler.draw(np.random.default_rng(seed))
        aero = TableAero(perturbed_database(ac.database, self.tables, vals), full_damping=(ac.damping == "full"))
        return SpinModel(ac, aero=aero), SpinModel(ac, aero=aero, iterations=self._iterations)

    def scenario(self, seed):
        """A :class:`Scenario`, or None when the perturbed tables have no spin at the initial controls."""
        full, nlpm = self.models(seed)
        try:
            spin = bl.initial_spin_state(full, self.problem.initial)
        except SpinOcpError:
            return None
        return Scenario(full, nlpm, spin, int(seed))


def draw_scenarios(factory, k, seed):
    """``k`` scenarios with a spin (draws without one are replaced); returns (scenarios, skipped seeds)."""
    seeds = iter(np.random.SeedSequence(seed).generate_state(k * (MAX_REDRAWS + 1)).tolist())
    out, skipped = [], []
    while len(out) < k:
        s = next(seeds, None)
        if s is None:
            raise SpinOcpError(f"robust recovery: only {len(out)} of {k} scenario draws have a steady spin at the "
                               "initial controls; lower [robust] sigma_scale or scenarios")
        sc = factory.scenario(s)
        (out.append(sc) if sc is not None else skipped.append(s))
    return out, skipped


# ---- the multi-scenario NLP -------------------------------------------------------------------
@dataclasses.dataclass
class RobustNLP:
    solver: ca.Function
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    scale_w: np.ndarray
    N: int
    K: int
    idx: dict  #: slices of the blocks in w

    def unpack(self, w):
        w = np.asarray(w, float).ravel() * self.scale_w
        i = self.idx
        return {"C": w[i["C"]].reshape(self.N + 1, NC), "R": w[i["R"]].reshape(self.N, NC), "T": float(w[i["T"]]),
                "X": w[i["X"]].reshape(self.K, self.N + 1, NX), "z": w[i["z"]], "tau": float(w[i["tau"]]),
                "s": w[i["s"]].reshape(self.K, len(SLACK_NAMES))}

    def pack(self, C, R, T, X, z, tau, s=None):
        s = np.zeros((self.K, len(SLACK_NAMES))) if s is None else s
        w = np.concatenate([np.ravel(C), np.ravel(R), [T], np.ravel(X), np.ravel(z), [tau], np.ravel(s)])
        return w / self.scale_w


def _blocks(N, K):
    ns = len(SLACK_NAMES)
    sizes = [("C", (N + 1) * NC), ("R", N * NC), ("T", 1), ("X", K * (N + 1) * NX), ("z", K), ("tau", 1), ("s", K * ns)]
    idx, o = {}, 0
    for n, m in sizes:
        idx[n] = slice(o, o + m) if n not in ("T", "tau") else o
        o += m
    return idx, o


def build_robust_nlp(problem, scenarios) -> RobustNLP:
    """Transcribe the multi-scenario problem (see module docstring)."""
    opt, rob = problem.options, problem.robust
    N, K, ns = opt.N, len(scenarios), len(SLACK_NAMES)
    idx, n_w = _blocks(N, K)
    scale_w = np.concatenate([np.tile(C_SCALE, N + 1), np.tile(R_SCALE, N), [T_SCALE], np.tile(X_SCALE, K * (N + 1)),
                              np.full(K, Z_SCALE), [ALT_SCALE], np.tile(SLACK_SCALE, K)])
    w = ca.MX.sym("w", n_w)
    wp = w * ca.DM(scale_w)
    C = ca.reshape(wp[idx["C"]], NC, N + 1)
    R = ca.reshape(wp[idx["R"]], NC, N)
    T = wp[idx["T"]]
    Xall = ca.reshape(wp[idx["X"]], NX, K * (N + 1))
    z, tau = wp[idx["z"]], wp[idx["tau"]]
    S = ca.reshape(wp[idx["s"]], ns, K)
    h = T / N
    u0 = scenarios[0].spin.u
    Cdyn, Rdyn = thrust_as_constant(problem, u0, C, R)  # a [robust] problem's thrust is fixed
    g, lbg, ubg = [], [], []

    def add(expr, lo, hi):
        e = ca.vec(expr)
        g.append(e)
        lbg.extend(np.broadcast_to(lo, e.numel()).tolist())
        ubg.extend(np.broadcast_to(hi, e.numel()).tolist())

    add((C[:, 1:] - C[:, :N] - h * R) / ca.DM(C_SCALE), 0.0, 0.0)
    n_min, n_max, v_max = problem.envelope()
    tc = problem.terminal
    lost = []
    for k, sc in enumerate(scenarios):
        X = Xall[:, k * (N + 1):(k + 1) * (N + 1)]
        phi = interval_function(sc.nlp_model, opt.substeps, "rk4")
        Xn, _, nz_nodes, w_dot_N = shoot_nodes(phi, X, Cdyn, Rdyn, h)
        add((Xn - X[:, 1:]) / ca.DM(X_SCALE), 0.0, 0.0)
        add(nz_nodes, n_min, n_max)
        add((X[IX["altitude"], :] - z[k]) / ALT_SCALE, 0.0, np.inf)
        xN, s = X[:, N], S[:, k]
        hdot = altitude_rate(xN)
        add(xN[IX["alpha"]] - s[0], -np.inf, tc.alpha_max)
        for j, nm in enumerate(("p", "q", "r")):
            add(ca.vertcat(xN[IX[nm]] - s[1 + j], -xN[IX[nm]] - s[1 + j]), -np.inf, tc.rate_tol)
        add((hdot - xN[IX["V"]] * np.sin(tc.gamma_min)) / 10 + s[4], 0.0, np.inf)
        if tc.accel_tol is not None:
            add(w_dot_N, -tc.accel_tol, tc.accel_tol)
        lost.append((sc.spin.x[IX["altitude"]] - z[k]) / ALT_SCALE)
        if rob.objective == "worst":
            add(tau / ALT_SCALE - lost[-1], 0.0, np.inf)
    rl = problem.control_rate_limits()
    rate_ref = np.array([rl["de"], rl["dr"], rl["da"], max(problem.thrust_rate_Nps, 1.0)])
    reg = problem.control_rate_weight * h * ca.sumsqr(R / ca.DM(rate_ref))
    rho = ca.MX.sym("rho")
    penalty = rho * ca.sum1(ca.vec(S / ca.repmat(ca.DM(SLACK_SCALE), 1, K))) / K
    main = tau / ALT_SCALE if rob.objective == "worst" else sum(lost) / K
    J = main + problem.time_weight * T + reg + penalty
    # bounds
    lim, pl = problem.control_limits(), problem.path
    th = float(u0[3])
    c_lo = np.array([lim["de"][0], lim["dr"][0], lim["da"][0], th])
    c_hi = np.array([lim["de"][1], lim["dr"][1], lim["da"][1], th])
    r_hi = np.array([rl["de"], rl["dr"], rl["da"], 0.0])
    x_lo = np.array([10.0, pl.alpha_min, -pl.beta_max] + [-STATE_BOX["rate"]] * 3 + [-STATE_BOX["quat"]] * 4 + [-np.inf] * 3)
    x_hi = np.array([v_max, pl.alpha_max, pl.beta_max] + [STATE_BOX["rate"]] * 3 + [STATE_BOX["quat"]] * 4 + [np.inf] * 3)
    Cl, Ch = np.tile(c_lo, (N + 1, 1)), np.tile(c_hi, (N + 1, 1))
    Cl[0] = Ch[0] = u0
    Xl, Xh = np.tile(x_lo, (K, N + 1, 1)), np.tile(x_hi, (K, N + 1, 1))
    for k, sc in enumerate(scenarios):
        Xl[k, 0] = Xh[k, 0] = sc.spin.x
    lbw = np.concatenate([Cl.ravel(), np.tile(-r_hi, N), [problem.T_min_s], Xl.ravel(), np.full(K, -np.inf), [-np.inf],
                          np.zeros(K * ns)])
    ubw = np.concatenate([Ch.ravel(), np.tile(r_hi, N), [problem.T_max_s], Xh.ravel(), np.full(K, np.inf), [np.inf],
                          np.full(K * ns, np.inf)])
    if rob.objective != "worst":
        lbw[idx["tau"]] = ubw[idx["tau"]] = 0.0
    ipopt = {"max_iter": opt.max_iter, "tol": opt.tol, "print_level": opt.print_level, "sb": "yes",
             "hessian_approximation": opt.hessian, "mu_strategy": "adaptive", "constr_viol_tol": 1e-7,
             "acceptable_tol": 1e-4, "acceptable_iter": 10, "nlp_scaling_method": "gradient-based",
             "honor_original_bounds": "yes"}
    solver = make_nlp_solver("robust_recovery", {"x": w, "p": rho, "f": J, "g": ca.vertcat(*g)},
                             {"ipopt": ipopt, "print_time": False, "error_on_fail": False},
                             compile=opt.compile)
    return RobustNLP(solver, lbw / scale_w, ubw / scale_w, np.array(lbg), np.array(ubg), scale_w, N, K, idx)


# ---- solve ------------------------------------------------------------------------------------
@dataclasses.dataclass
class RobustResult:
    """The robust schedule (node times, controls), per-scenario trajectories and the solve record."""

    t: np.ndarray
    u: np.ndarray            #: (N+1, 4)
    T: float
    X: np.ndarray            #: (K, N+1, 13)
    altitude_lost_m: np.ndarray  #: per scenario (optimiser's nodes)
    scenario_seeds: list
    skipped_seeds: list
    stages: list
    status: str
    solve_time_s: float

    def summary(self):
        return {"T_s": self.T, "scenario_altitude_lost_m": self.altitude_lost_m.tolist(),
                "worst_altitude_lost_m": float(np.max(self.altitude_lost_m)),
                "mean_altitude_lost_m": float(np.mean(self.altitude_lost_m)),
                "scenario_seeds": self.scenario_seeds, "skipped_seeds_without_spin": self.skipped_seeds,
                "stages": self.stages, "ipopt_status": self.status, "solve_time_s": self.solve_time_s}


def _guess(nlp, scenarios, t_nom, u_nom, T):
    """Controls of the nominal optimum; each scenario's states by simulating them on its model."""
    N = nlp.N
    t = np.linspace(0.0, T, N + 1)
    C = np.column_stack([np.interp(t, t_nom, u_nom[:, j]) for j in range(NC)])
    R = np.diff(C, axis=0) / (T / N)
    X = []
    for sc in scenarios:
        tr = bl.simulate_piecewise_linear(sc.model, sc.spin.x, t_nom, u_nom, T, T / N, "guess")
        Xs = np.column_stack([np.interp(t, tr.t, tr.x[:, j]) for j in range(NX)])
        Xs[0] = sc.spin.x
        X.append(Xs)
    X = np.array(X)
    z = X[:, :, IX["altitude"]].min(axis=1)
    lost = np.array([sc.spin.x[IX["altitude"]] for sc in scenarios]) - z
    return nlp.pack(C, R, T, X, z, float(np.max(lost)))


def solve_robust(problem, t_nom, u_nom, T_nom, scenarios, skipped=(), progress=print) -> RobustResult:
    """Solve the multi-scenario problem warm-started from a nominal schedule (t, u (N+1 x 4), T)."""
    say = progress or (lambda *a: None)
    t0 = time.perf_counter()
    nlp = build_robust_nlp(problem, scenarios)
    say(f"robust NLP built: K = {nlp.K} scenarios, N = {nlp.N}, {len(nlp.lbw)} variables "
        f"({time.perf_counter() - t0:.1f} s)")
    w0 = np.clip(_guess(nlp, scenarios, t_nom, u_nom, T_nom), nlp.lbw, nlp.ubw)
    stages = []
    lbw, ubw = nlp.lbw, nlp.ubw
    lam = {}
    for stage in ("soft", "hard"):
        if stage == "hard":
            ubw = ubw.copy()
            ubw[nlp.idx["s"]] = 0.0
            w0 = w0.copy()
            w0[nlp.idx["s"]] = 0.0
        ts = time.perf_counter()
        sol = nlp.solver(x0=w0, lbx=lbw, ubx=ubw, lbg=nlp.lbg, ubg=nlp.ubg, p=RHO_SOFT, **lam)
        st = nlp.solver.stats()
        status = str(st["return_status"])
        w0 = np.asarray(sol["x"], float).ravel()
        lam = {"lam_x0": sol["lam_x"], "lam_g0": sol["lam_g"]}
        sl = nlp.unpack(w0)
        smax = float(np.max(sl["s"]))
        stages.append({"stage": stage, "status": status, "iterations": int(st.get("iter_count", 0)),
                       "solve_time_s": time.perf_counter() - ts, "max_slack": smax})
        say(f"robust stage {stage}: {status}, {stages[-1]['iterations']} iterations, "
            f"{stages[-1]['solve_time_s']:.1f} s, max slack {smax:.2e}")
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            raise SpinOcpError(f"robust recovery: Ipopt {status} in the {stage} stage; try fewer scenarios, "
                               "a smaller [robust] sigma_scale, or a larger [transcription] max_iter")
        if stage == "soft" and smax <= 1e-7:
            break
        if stage == "soft" and smax > SLACK_TOL:
            raise SpinOcpError(f"robust recovery: no schedule meets the terminal conditions in every scenario "
                               f"(largest slack {smax:.3g}); lower [robust] sigma_scale or scenarios, or relax [terminal]")
    sl = nlp.unpack(w0)
    h0 = np.array([sc.spin.x[IX["altitude"]] for sc in scenarios])
    return RobustResult(np.linspace(0.0, sl["T"], nlp.N + 1), sl["C"], sl["T"], sl["X"],
                        h0 - sl["X"][:, :, IX["altitude"]].min(axis=1), [sc.seed for sc in scenarios],
                        list(skipped), stages, status, time.perf_counter() - t0)


# ---- validation on fresh draws ----------------------------------------------------------------
def _recovered_stop(problem, t_min):
    from ..dynamics import IY

    tc, stop_rate = problem.terminal, problem.baselines.standard_stop_rate

    def stop(t, x, y):
        return (t > t_min and y[IY["gamma"]] >= tc.gamma_min and x[IX["alpha"]] <= tc.alpha_max
                and abs(x[IX["r"]]) < stop_rate)
    return stop


def _fly(problem, model, spin, kt, ku):
    """(recovered, altitude lost m, time s, departed) of a schedule (held after its last knot)
    from ``spin``. A flight that departs (|beta| > dynamics.BETA_BOUND, where the model stops
    being valid) ends there: not recovered, no altitude lost, the time of the departure."""
    t_max = problem.baselines.t_max_s
    stop = _recovered_stop(problem, 0.5)
    try:
        tr = bl.simulate_piecewise_linear(model, spin.x, kt, ku, t_max, 0.05, "validation", stop,
                                          beta_limit=BETA_BOUND)
    except SpinOcpError:
        return False, float("nan"), float("nan"), False
    if tr.metadata["departed_at_s"] is not None:
        return False, float("nan"), float(tr.metadata["departed_at_s"]), True
    x, y = tr.x[-1], tr.y[-1]
    ok = bool(stop(tr.t[-1] + 1.0, x, y))
    return ok, float(spin.x[IX["altitude"]] - tr.x[:, IX["altitude"]].min()), float(tr.t[-1]), False


def validation_chunk(problem_path, schedules, seeds):
    """Worker: per seed, per schedule (name -> (t, u) or 'standard'): (recovered, lost m, time s,
    departed) as :func:`_fly`; a draw without a spin gives None for every schedule."""
    from .problem import load_recovery_problem

    problem = load_recovery_problem(problem_path)
    fac = ScenarioFactory(problem, problem.robust.uncertainty_model, problem.robust.sigma_scale)
    out = []
    for seed in seeds:
        sc = fac.scenario(seed)
        if sc is None:
            out.append(None)
            continue
        row = {}
        for name, sched in schedules.items():
            if sched == "standard":
                try:  # the knots only: _fly flies them once, to the validation's own criterion
                    kt, ku, _ = bl.standard_recovery_knots(sc.model, problem, sc.spin, beta_limit=BETA_BOUND)
                    row[name] = _fly(problem, sc.model, sc.spin, kt, ku)
                except DepartureError as exc:
                    row[name] = (False, float("nan"), float(exc.t_s), True)
                except SpinOcpError:
                    row[name] = (False, float("nan"), float("nan"), False)
            else:
                row[name] = _fly(problem, sc.model, sc.spin, np.asarray(sched[0]), np.asarray(sched[1]))
        out.append(row)
    return out


def progress_bar(iterable, total, desc):
    """Progress display of long loops (spin_ocp.progress: a bar on a terminal, quiet otherwise)."""
    from ..progress import progress

    return progress(iterable, total=total, desc=desc)


def _progress_lines(say, chunks, draws, t0, every=0.1):
    """``after(k)``: after chunk k of ``chunks``, a line to ``say`` at each tenth of the draws
    (where no bar is drawn: pipes, logs, CI); a no-op without ``say``."""
    from ..progress import bars_on

    if say is None or bars_on():
        return lambda k: None
    marks = {min(len(chunks), max(1, round(f * len(chunks)))) for f in np.arange(every, 1.0 + 1e-9, every)}

    def after(k):
        if k in marks:
            done = min(draws, sum(len(c) for c in chunks[:k]))
            say(f"validation: {done}/{draws} draws ({time.perf_counter() - t0:.0f} s)")
    return after


def validate_schedules(problem_path, schedules, draws, seed, executor=None, chunk=5, progress=True, say=None):
    """Re-simulate ``draws`` fresh table draws for each schedule; returns per-schedule statistics and rows.
    ``progress``: a bar on a terminal; ``say(line)``, if given, hears the count at each tenth of
    the draws where no bar is drawn."""
    seeds = np.random.SeedSequence(seed).generate_state(draws).tolist()
    chunks = [seeds[i:i + chunk] for i in range(0, draws, chunk)]
    t0 = time.perf_counter()
    after = _progress_lines(say if progress else None, chunks, draws, t0)
    if executor is None:
        it = progress_bar(chunks, len(chunks), "validation") if progress else chunks
        parts = []
        for c in it:
            parts.append(validation_chunk(str(problem_path), schedules, c))
            after(len(parts))
    else:
        futs = {executor.submit(validation_chunk, str(problem_path), schedules, c): k for k, c in enumerate(chunks)}
        done = {}
        it = cf.as_completed(futs)
        for f in (progress_bar(it, len(futs), "validation") if progress else it):
            done[futs[f]] = f.result()
            after(len(done))
        parts = [done[k] for k in range(len(chunks))]
    rows = [r for p in parts for r in p]
    return {"rows": rows, "stats": validation_statistics(rows, list(schedules)), "draws": draws,
            "draws_without_spin": sum(r is None for r in rows), "wall_time_s": time.perf_counter() - t0}


def validation_statistics(rows, names):
    """Per schedule: recovered count and fraction, departures (flights that left |beta| <= 45 deg,
    among the unrecovered), altitude lost median / 95th percentile.

    Over the draws with a spin; ``*_all`` counts an unrecovered draw as an infinite loss, the plain
    quantiles use the recovered draws only."""
    valid = [r for r in rows if r is not None]
    out = {}
    for n in names:
        rec = np.array([r[n][0] for r in valid], bool)
        lost = np.array([r[n][1] for r in valid], float)
        lost_all = np.where(rec, lost, np.inf)
        departed = sum(bool(r[n][3]) for r in valid)
        out[n] = {"recovered": int(rec.sum()), "departed": departed, "draws": len(valid), "recovered_fraction": float(rec.mean()) if valid else None,
                  "altitude_lost_median_m": float(np.median(lost[rec])) if rec.any() else None,
                  "altitude_lost_p95_m": float(np.percentile(lost[rec], 95)) if rec.any() else None,
                  "altitude_lost_median_all_m": float(np.percentile(lost_all, 50, method="higher")) if valid else None,
                  "altitude_lost_p95_all_m": float(np.percentile(lost_all, 95, method="higher")) if valid else None}
    return out
