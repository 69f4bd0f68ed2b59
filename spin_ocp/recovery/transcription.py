"""Direct multiple shooting of a :class:`~spin_ocp.recovery.problem.RecoveryProblem` (rockit style).

Decision variables, interleaved and scaled (physical = scale * variable):

    w = (X_0, C_0, R_0,  X_1, C_1, R_1,  ...,  X_{N-1}, C_{N-1}, R_{N-1},  X_N, C_N,  T, z, s)

X_k the 13-state at node k, C_k the 4 controls (de, dr, da, thrust) *as states*, R_k their rates
held constant on interval k (so the controls are piecewise linear and the rate limits are simple
bounds on R_k; a fixed thrust keeps its variables, pinned by their bounds, while the dynamics
read the number itself), T the free final time (h = T/N), z the lowest altitude (epigraph of the
min-altitude-loss objective: h_k >= z at every node), s >= 0 five slacks of the terminal
conditions (alpha, |p|, |q|, |r|, gamma), used by the soft homotopy stage and fixed to 0 in the
hard one. The solver's parameters are p = (rho, h0): the slack penalty weight and the initial
altitude (:meth:`MultipleShootingNLP.parameters`), so one compiled solver serves both stages and
spins at any altitude; the solver runs from compiled, cached C when the problem's ``compile``
option allows (:mod:`spin_ocp.compiled`).

Each interval is integrated by one CasADi Function (explicit RK4 with M substeps, controls
linear inside, or CVODES) mapped over the N intervals with ``Function.map`` (one NLP graph,
no Python loop over Function calls at solve time). The NLP's model is a
:class:`~spin_ocp.dynamics.SpinModel` with the alpha-dot fixed point cut to the iterations its
contraction bound over the problem's sideslip limit needs for ``fixed_point_tol`` (the
re-simulation uses the full model).

Constraints (scaled): continuity (state / scale), node path limits (alpha, beta, V as variable
bounds; n_min <= nz <= n_max at nodes 1..N, from the first RK4 stage of the interval each node
starts: :func:`shoot_nodes`), h_k - z >= 0, terminal
alpha_N - s_a <= alpha_max, |p_N|, |q_N|, |r_N| <= rate_tol + s, and
hdot_N - V_N sin(gamma_min) + s_g >= 0 (gamma_N >= gamma_min, since hdot = V sin gamma), and,
with [terminal] accel_tol, |pdot_N|, |qdot_N|, |rdot_N| <= accel_tol (no slack).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..dynamics import IX, SpinModel, alpha_dot_gain_bound, altitude_rate, fixed_point_iterations
from ..errors import ConvergenceError
from ..units import DEG

NX, NC = 13, 4
#: state scales: V 50 m/s, angles 1 rad, rates 2 rad/s, quaternion 1, positions/altitude 1000 m
X_SCALE = np.array([50.0, 1, 1, 2, 2, 2, 1, 1, 1, 1, 1000, 1000, 1000])
C_SCALE = np.array([0.5, 0.5, 0.5, 1000.0])  #: control scales (rad, rad, rad, N)
R_SCALE = np.array([1.0, 1.0, 1.0, 1000.0])  #: control-rate scales (rad/s, N/s)
T_SCALE, Z_SCALE, ALT_SCALE = 10.0, 1000.0, 100.0
SLACK_NAMES = ("terminal alpha <= alpha_max", "terminal |p| <= rate_tol", "terminal |q| <= rate_tol",
               "terminal |r| <= rate_tol", "terminal gamma >= gamma_min")
SLACK_SCALE = np.array([1.0, 1.0, 1.0, 1.0, 1.0])  #: rad, rad/s x3, (m/s)/10 (hdot / 10)
STATE_BOX = {"rate": 10.0, "quat": 1.2}


def nlp_iterations(problem) -> int:
    """Alpha-dot iterations of the NLP's model: the contraction bound over the problem's own
    sideslip limit |beta| <= beta_max (the nodes' bound; the loop gain grows with tan beta),
    cut to ``fixed_point_tol`` (default 1e-2: 2 iterations on the shipped tables at 30 deg)."""
    ac = problem.aircraft
    k = alpha_dot_gain_bound(ac, ac.aero, beta_max=problem.path.beta_max)
    if not k < 1.0:
        raise ConvergenceError(f"alpha-dot fixed point of the NLP does not contract at [path] beta_max_deg = "
                               f"{problem.path.beta_max / DEG:g} (gain bound {k:.3g} >= 1): lower beta_max_deg")
    return fixed_point_iterations(k, problem.options.fixed_point_tol)


def nlp_model(problem) -> SpinModel:
    """The model inside the NLP: the alpha-dot loop cut to :func:`nlp_iterations`."""
    return SpinModel(problem.aircraft, iterations=nlp_iterations(problem))


def interval_function(model, substeps, integrator="rk4") -> ca.Function:
    """Phi(x, c, r, h) -> (x_next, c_next, nz, w_dot): one shooting interval with controls c + t r,
    and at its start (x, c) the load factor and the body angular accelerations (p, q, r dot).

    With RK4 these come from the first stage's model call (``SpinModel.f_load``), so the NLP
    carries no separate derivatives of the aerodynamics for them."""
    x, c, r, h = ca.MX.sym("x", NX), ca.MX.sym("c", NC), ca.MX.sym("r", NC), ca.MX.sym("h")
    names_in, names_out = ["x", "c", "r", "h"], ["xn", "cn", "nz", "w_dot"]
    f = model.f_load
    if integrator == "rk4":
        dt = h / substeps
        xk, ck = x, c
        for i in range(substeps):
            cm, c1 = ck + 0.5 * dt * r, ck + dt * r
            k1, nz = f(xk, ck)
            if i == 0:  # the interval's start: its node's load factor and angular accelerations
                start = (nz, k1[IX["p"]:IX["r"] + 1])
            k2 = f(xk + 0.5 * dt * k1, cm)[0]
            k3 = f(xk + 0.5 * dt * k2, cm)[0]
            k4 = f(xk + dt * k3, c1)[0]
            xk = xk + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            ck = c1
        return ca.Function("shoot_rk4", [x, c, r, h], [xk, ck, *start], names_in, names_out)
    z, p = ca.MX.sym("z", NX + NC), ca.MX.sym("p", NC + 1)
    ode = {"x": z, "p": p, "ode": p[NC] * ca.vertcat(model.f(z[:NX], z[NX:]), p[:NC])}
    integ = ca.integrator("shoot_cvodes", "cvodes", ode, 0.0, 1.0, {"abstol": 1e-8, "reltol": 1e-8})
    zf = integ(x0=ca.vertcat(x, c), p=ca.vertcat(r, h))["xf"]
    xdot0, nz0 = f(x, c)
    return ca.Function("shoot_cvodes", [x, c, r, h], [zf[:NX], zf[NX:], nz0, xdot0[IX["p"]:IX["r"] + 1]],
                       names_in, names_out)


def shoot_nodes(phi, X, C, R, h, threads=1):
    """``phi`` mapped over the N intervals and one zero-length interval from the last node, so
    every node's load factor and the last node's angular accelerations come from the map:
    (x at the interval ends [NX x N], controls there [NC x N], nz at nodes 1..N [1 x N],
    (pdot, qdot, rdot) at node N [3]). X, C are the nodes (N + 1 columns), R the rates (N), h
    the interval length; ``threads`` > 1 runs the map on that many threads."""
    N = R.shape[1]
    pmap = phi.map(N + 1, "thread", threads) if threads > 1 else phi.map(N + 1)
    rates, lengths = ca.horzcat(R, ca.DM.zeros(NC, 1)), ca.horzcat(ca.repmat(h, 1, N), ca.DM.zeros(1, 1))
    Xn, Cn, nz, w_dot = pmap(X, C, rates, lengths)
    return Xn[:, :N], Cn[:, :N], nz[:, 1:], w_dot[:, N]


def thrust_as_constant(problem, u0, C, R):
    """(controls at the nodes, rates) as the dynamics see them: with ``thrust = "fixed"`` the
    thrust row is the spin's thrust ``u0[3]`` and its rate 0 (the values its variables are pinned
    to), otherwise the variables themselves."""
    if problem.thrust != "fixed":
        return C, R
    thrust = float(u0[3])
    return (ca.vertcat(C[:NC - 1, :], ca.DM.ones(1, C.shape[1]) * thrust),
            ca.vertcat(R[:NC - 1, :], ca.DM.zeros(1, R.shape[1])))


@dataclass
class MultipleShootingNLP:
    """The NLP of one problem: solver (built once), bounds, scaling and unpacking helpers."""

    problem: object
    N: int
    solver: ca.Function
    n_w: int
    lbw: np.ndarray
    ubw: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    scale_w: np.ndarray
    g_labels: list
    g_fn: ca.Function
    idx_T: int
    idx_z: int
    idx_s: slice
    hessian: str
    iteration_callback: object = None  #: kept alive with the solver (see build_nlp's on_iteration)
    build: object = None  #: :class:`spin_ocp.compiled.Build`: compiled C or the virtual machine, cache hit
    h0: float = 0.0  #: initial altitude, m (an NLP parameter)

    def parameters(self, rho):
        """The solver's parameter vector p = (rho, initial altitude) for penalty weight ``rho``."""
        return np.array([rho, self.h0], float)

    # ---- packing -------------------------------------------------------------------------------
    def pack(self, X, C, R, T, z=None, s=None):
        """Physical trajectories (X (N+1)x13, C (N+1)x4, R Nx4, T) -> scaled vector w."""
        N = self.N
        body = np.hstack([X[:N], C[:N], R]).ravel()
        z = float(np.min(X[:, IX["altitude"]])) if z is None else z
        s = np.zeros(len(SLACK_NAMES)) if s is None else s
        w = np.concatenate([body, X[N], C[N], [T, z], s])
        return w / self.scale_w

    def unpack(self, w):
        """Scaled w -> dict of physical X, C, R, T, z, s."""
        w = np.asarray(w, float).ravel() * self.scale_w
        N = self.N
        body = w[: (NX + 2 * NC) * N].reshape(N, NX + 2 * NC)
        last = w[(NX + 2 * NC) * N:(NX + 2 * NC) * N + NX + NC]
        X = np.vstack([body[:, :NX], last[:NX]])
        C = np.vstack([body[:, NX:NX + NC], last[NX:]])
        return {"X": X, "C": C, "R": body[:, NX + NC:], "T": float(w[self.idx_T]), "z": float(w[self.idx_z]),
                "s": w[self.idx_s]}

    def violations(self, w, top=6):
        """Largest constraint and bound violations at w: [(label, amount)], worst first."""
        g = np.asarray(self.g_fn(w), float).ravel()
        v = np.maximum(self.lbg - g, 0) + np.maximum(g - self.ubg, 0)
        out = [(self.g_labels[i], float(v[i])) for i in np.argsort(-v)[:top] if v[i] > 1e-6]
        return out


def build_nlp(problem, x0, u0, model=None, on_iteration=None, say=None) -> MultipleShootingNLP:
    """Transcribe ``problem`` from the spin state ``x0`` (13) and controls ``u0`` (4).

    The solver runs compiled C from the cache when ``problem.options.compile`` allows
    (:func:`spin_ocp.compiled.build_nlpsol`); ``say`` receives its compile progress and messages.
    ``on_iteration()``, if given, is called once per Ipopt iteration (progress bars).
    """
    opt = problem.options
    N, M = opt.N, opt.substeps
    model = model or nlp_model(problem)
    phi = interval_function(model, M, opt.integrator)
    nb = NX + 2 * NC
    n_w = nb * N + NX + NC + 2 + len(SLACK_NAMES)
    scale_w = np.concatenate([np.tile(np.concatenate([X_SCALE, C_SCALE, R_SCALE]), N), X_SCALE, C_SCALE,
                              [T_SCALE, Z_SCALE], SLACK_SCALE])
    w = ca.MX.sym("w", n_w)
    wp = w * ca.DM(scale_w)
    body = ca.reshape(wp[: nb * N], nb, N)  # column k = (X_k, C_k, R_k)
    last = wp[nb * N: nb * N + NX + NC]
    idx_T, idx_z = nb * N + NX + NC, nb * N + NX + NC + 1
    idx_s = slice(idx_z + 1, idx_z + 1 + len(SLACK_NAMES))
    T, z, s = wp[idx_T], wp[idx_z], wp[idx_s]
    Xk, Ck, Rk = body[:NX, :], body[NX:NX + NC, :], body[NX + NC:, :]
    Xall = ca.horzcat(Xk, last[:NX])
    Call = ca.horzcat(Ck, last[NX:])
    h = T / N
    # a fixed thrust enters the dynamics as the number it is fixed to (its variables stay, pinned by
    # their bounds): the Hessian then carries no directions for it (18 instead of 20 per interval)
    Cdyn, Rdyn = thrust_as_constant(problem, u0, Call, Rk)
    # CasADi threads on the virtual machine; the generated C of a thread map runs its halves on
    # POSIX threads too, so the compiled solver uses the cores as well
    threads = opt.threads if opt.integrator == "rk4" else 1
    Xn, Cn, nz_nodes, w_dot_N = shoot_nodes(phi, Xall, Cdyn, Rdyn, h, threads)
    cont_x = (Xn - Xall[:, 1:]) / ca.DM(X_SCALE)
    cont_c = (Cn - Call[:, 1:]) / ca.DM(C_SCALE)
    g_parts, labels, lbg, ubg = [], [], [], []

    def add(expr, lab, lo, hi):
        n = expr.numel()
        g_parts.append(ca.vec(expr))
        labels.extend(lab if isinstance(lab, list) else [lab] * n)
        lbg.extend(np.broadcast_to(lo, n).tolist())
        ubg.extend(np.broadcast_to(hi, n).tolist())

    from ..dynamics import CONTROL_NAMES, STATE_NAMES

    cont = ca.vertcat(cont_x, cont_c)  # (17 x N), vec -> per interval
    add(cont, [f"continuity of {n} at interval {k}" for k in range(N)
               for n in STATE_NAMES + CONTROL_NAMES], 0.0, 0.0)
    # path: load factor at nodes 1..N (from the first stage of the interval each node starts)
    n_min, n_max, v_max = problem.envelope()
    add(nz_nodes, [f"load factor nz in [{n_min:g}, {n_max:g}] at node {k}" for k in range(1, N + 1)], n_min, n_max)
    if problem.objective == "min_altitude_loss":
        add((Xall[IX["altitude"], :] - z) / ALT_SCALE, [f"altitude >= lowest altitude at node {k}"
                                                        for k in range(N + 1)], 0.0, np.inf)
    tc = problem.terminal
    xN = last[:NX]
    hdot = altitude_rate(xN)  # kinematic: the NLP carries no derivatives of f for it
    add(xN[IX["alpha"]] - s[0], SLACK_NAMES[0], -np.inf, tc.alpha_max)
    for j, nm in enumerate(("p", "q", "r")):
        add(ca.vertcat(xN[IX[nm]] - s[1 + j], -xN[IX[nm]] - s[1 + j]), SLACK_NAMES[1 + j], -np.inf, tc.rate_tol)
    add((hdot - xN[IX["V"]] * np.sin(tc.gamma_min)) / 10 + s[4], SLACK_NAMES[4], 0.0, np.inf)
    if tc.accel_tol is not None:
        add(w_dot_N, [f"terminal |{n}dot| <= accel_tol" for n in "pqr"],
            -tc.accel_tol, tc.accel_tol)
    g = ca.vertcat(*g_parts)

    # objective
    rl = problem.control_rate_limits()
    rate_ref = np.array([rl["de"], rl["dr"], rl["da"], max(problem.thrust_rate_Nps, 1.0)])
    reg = problem.control_rate_weight * h * ca.sumsqr(Rk / ca.DM(rate_ref))
    # parameters: rho, the penalty weight of the slacks (homotopy), and the initial altitude (a
    # parameter rather than a constant, so one compiled solver serves spins at every altitude)
    par = ca.MX.sym("p", 2)
    rho, h0 = par[0], par[1]
    penalty = rho * ca.sum1(s / ca.DM(SLACK_SCALE))
    if problem.objective == "min_altitude_loss":
        J = (h0 - z) / ALT_SCALE + problem.time_weight * T + reg + penalty
    else:
        J = T / T_SCALE + reg + penalty

    # bounds
    lim = problem.control_limits()
    pl = problem.path
    x_lo = np.array([10.0, pl.alpha_min, -pl.beta_max] + [-STATE_BOX["rate"]] * 3 + [-STATE_BOX["quat"]] * 4
                    + [-np.inf, -np.inf, -np.inf])
    x_hi = np.array([v_max, pl.alpha_max, pl.beta_max] + [STATE_BOX["rate"]] * 3 + [STATE_BOX["quat"]] * 4
                    + [np.inf, np.inf, np.inf])
    if problem.thrust == "fixed":
        th_lo = th_hi = float(u0[3])
        thr_rate = 0.0
    else:
        th_lo, th_hi, thr_rate = 0.0, problem.aircraft.thrust.max_N, problem.thrust_rate_Nps
    c_lo = np.array([lim["de"][0], lim["dr"][0], lim["da"][0], th_lo])
    c_hi = np.array([lim["de"][1], lim["dr"][1], lim["da"][1], th_hi])
    r_hi = np.array([rl["de"], rl["dr"], rl["da"], thr_rate])
    lb_body = np.tile(np.concatenate([x_lo, c_lo, -r_hi]), (N, 1))
    ub_body = np.tile(np.concatenate([x_hi, c_hi, r_hi]), (N, 1))
    # node 0 fixed at the spin (its state may sit outside the path box only if the spin does)
    u0c = np.asarray(u0, float)
    lb_body[0, :NX + NC] = np.concatenate([x0, u0c])
    ub_body[0, :NX + NC] = np.concatenate([x0, u0c])
    lbw = np.concatenate([lb_body.ravel(), x_lo, c_lo, [problem.T_min_s, -np.inf], np.zeros(len(SLACK_NAMES))])
    ubw = np.concatenate([ub_body.ravel(), x_hi, c_hi, [problem.T_max_s, np.inf],
                          np.full(len(SLACK_NAMES), np.inf)])
    if problem.objective != "min_altitude_loss":  # z is unused: pin it (no free direction for Ipopt)
        lbw[idx_z] = ubw[idx_z] = float(x0[IX["altitude"]])
    hess = "limited-memory" if opt.integrator == "cvodes" else opt.hessian
    ipopt = {"max_iter": opt.max_iter, "tol": opt.tol, "print_level": opt.print_level, "sb": "yes",
             "hessian_approximation": hess, "mu_strategy": "adaptive", "constr_viol_tol": 1e-7,
             "acceptable_tol": 1e-4, "acceptable_iter": 10, "nlp_scaling_method": "gradient-based",
             # Ipopt relaxes bounds by ~1e-8 internally; project the answer back inside them, so
             # controls on their travel limits pass the re-simulation's limit check exactly
             "honor_original_bounds": "yes"}
    from ..compiled import build_nlpsol

    cb_opts, cb = {}, None
    if on_iteration is not None:
        from ..progress import ipopt_iteration_callback

        cb = ipopt_iteration_callback(w.numel(), g.numel(), par.numel(), on_iteration)
        cb_opts = {"iteration_callback": cb}
    kw = {} if say is None else {"say": say}
    built = build_nlpsol("spin_recovery", {"x": w, "p": par, "f": J, "g": g},
                         {"ipopt": ipopt, "print_time": False, "error_on_fail": False, **cb_opts},
                         compile=getattr(opt, "compile", None), **kw)
    solver = built.solver
    g_fn = ca.Function("recovery_g", [w], [g])
    return MultipleShootingNLP(problem, N, solver, n_w, lbw / scale_w, ubw / scale_w, np.array(lbg),
                               np.array(ubg), scale_w, labels, g_fn, idx_T, idx_z, idx_s, hess, cb, built,
                               float(x0[IX["altitude"]]))
