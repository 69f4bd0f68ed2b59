"""Initial spin state, adaptive re-simulation and the two conventional recoveries (baselines).

* :func:`initial_spin_state` — the developed spin the recovery starts from: the project's
  steady-spin trim :func:`spin_ocp.spin.trim.spin_trim` (REFERENCE section 4; unknowns V, alpha,
  beta, Omega, theta, phi; omega_B = Omega k_B); a failed trim raises :class:`TrimError`.
* :func:`simulate_piecewise_linear` — adaptive CVODES integration of the full model under a
  piecewise-linear control history (knots), which is what a controls-as-states transcription
  produces. The knots go through :meth:`spin_ocp.simulate.ControlSchedule.build` (checked
  against the aircraft's limits); the integrator restarts at each knot, so it never steps
  across a kink.
* :func:`standard_recovery` and :func:`report_recovery` — the two baselines, simulated until
  level flight (first time gamma >= 0 after the dive); :func:`standard_recovery_knots` is the
  standard recovery's schedule alone (what a validation flies on perturbed tables).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ControlLimitError, DepartureError, SpinOcpError, TrimError
from ..spin.trim import pro_spin_sign, spin_trim
from ..units import DEG

CONTROLS = ("de", "dr", "da")


# ---- steady spin ------------------------------------------------------------------------------
@dataclass(frozen=True)
class SpinStart:
    """The developed spin a recovery starts from (state, controls, and where it came from)."""

    x: np.ndarray
    u: np.ndarray
    source: str
    residual_norm: float
    outputs: dict = field(default_factory=dict)

    def describe(self) -> dict:
        y = self.outputs
        return {"source": self.source, "residual_norm": self.residual_norm,
                "V_mps": float(self.x[0]), "alpha_deg": float(self.x[1] / DEG),
                "beta_deg": float(self.x[2] / DEG), "p_radps": float(self.x[3]), "q_radps": float(self.x[4]),
                "r_radps": float(self.x[5]), "altitude_m": float(self.x[12]),
                "omega_star": y.get("omega_star"), "Omega_radps": y.get("Omega"),
                "gamma_deg": None if "gamma" not in y else y["gamma"] / DEG,
                "de_deg": float(self.u[0] / DEG), "dr_deg": float(self.u[1] / DEG),
                "da_deg": float(self.u[2] / DEG), "thrust_N": float(self.u[3])}


def initial_spin_state(model, initial) -> SpinStart:
    """The developed spin of ``initial`` (:class:`~spin_ocp.recovery.problem.InitialSpin`).

    An explicit ``initial.state`` is used as given; otherwise the steady spin at the pro-spin
    controls is trimmed by :func:`spin_ocp.spin.trim.spin_trim`, seeded with a typical developed
    spin (alpha 50 deg, Omega 2.7 rad/s in the pro-spin sense). Raises :class:`TrimError` when no
    steady spin is found there.
    """
    u = initial.u
    if initial.state is not None:
        x = np.asarray(initial.state, float)
        return SpinStart(x, u, "explicit state", float("nan"), model.output_dict(x, u))
    sgn = pro_spin_sign(u[1])
    guess = np.array([45.0, 50 * DEG, -5 * DEG * sgn, 2.7 * sgn, -40 * DEG, 0.0])
    try:
        mode = spin_trim(model, u, initial.altitude_m, guess)
    except TrimError as exc:
        raise TrimError(f"recovery: no steady spin found at de {u[0] / DEG:.3g}, dr {u[1] / DEG:.3g}, "
                        f"da {u[2] / DEG:.3g} deg, thrust {u[3]:.4g} N, altitude {initial.altitude_m:.5g} m "
                        f"from the seed alpha 50 deg, Omega {2.7 * sgn:+.1f} rad/s ({exc}); choose pro-spin "
                        "controls in [initial_spin] (de, dr near -25 deg), find the modes with "
                        "spin_ocp.spin.modes.find_spin_modes, or give [initial_spin] state explicitly",
                        closest=exc.closest) from exc
    x = np.asarray(mode.x, float).ravel()
    return SpinStart(x, u, "spin_ocp.spin.trim.spin_trim", float(mode.residual_norm), model.output_dict(x, u))


# ---- adaptive simulation under piecewise-linear controls ---------------------------------------
def simulate_piecewise_linear(model, x0, knots_t, knots_u, t_final, dt_out=0.05, label="",
                              stop=None, rtol=1e-8, atol=1e-8, beta_limit=None):
    """Integrate the full model (adaptive CVODES, :func:`spin_ocp.simulate.simulate`) under
    controls linear between knots (``knots_u`` k x 4 at ``knots_t``; held after the last).

    The knots are used as given (no further rate limiting: callers build them rate-limited).
    ``stop(t, x, y)`` (per output point, scalars) may end the run early, and so does a departure
    past ``beta_limit`` rad (``metadata['departed_at_s']``; see :func:`spin_ocp.simulate.simulate`).
    Returns the :class:`spin_ocp.simulate.Trajectory` (t, x, u, y).
    """
    from ..simulate import ControlSchedule, simulate

    kt = np.asarray(knots_t, float)
    ku = np.asarray(knots_u, float)
    # validated against the aircraft's travel and thrust limits (ControlLimitError otherwise); the
    # knots' slopes are the caller's (rate limited against the problem's limits), so no ramps here
    sched = ControlSchedule.build(model.aircraft, kt, ku, rate_limits=False)
    def vstop(t, X, Y):
        return np.array([bool(stop(ti, xi, yi)) for ti, xi, yi in zip(np.atleast_1d(t), X, Y)])

    traj = simulate(model, x0, sched, t_final, dt_out=dt_out, rtol=rtol, atol=atol,
                    stop=None if stop is None else vstop, beta_limit=beta_limit)
    traj.metadata["label"] = label
    return traj


def _per_control_knots(events, u0, rate_limits):
    """Piecewise-linear knots from step commands [(t, {'dr': value, ...}), ...] at the rate limits."""
    # each control moves at its own rate limit; build per-control knot lists then merge
    per = {}
    for j, n in enumerate(CONTROLS):
        ts, vs = [0.0], [u0[j]]
        for t, cmd in events:
            if n not in cmd:
                continue
            cur = float(np.interp(t, ts, vs)) if t >= ts[-1] else vs[-1]
            if t > ts[-1]:
                ts.append(t), vs.append(cur)
            ts.append(t + max(abs(cmd[n] - cur) / rate_limits[n], 1e-3)), vs.append(cmd[n])
        per[n] = (np.array(ts), np.array(vs))
    allt = np.unique(np.concatenate([per[n][0] for n in CONTROLS]))
    ku = np.column_stack([np.interp(allt, *per[n]) for n in CONTROLS] + [np.full(allt.size, u0[3])])
    return allt, ku


def level_index(sim, gamma_min=0.0):
    """Index and interpolated time of the first crossing gamma >= gamma_min (None if none)."""
    from ..dynamics import IY

    g = sim.y[:, IY["gamma"]]
    idx = np.nonzero(g >= gamma_min)[0]
    idx = idx[idx > 0]
    if idx.size == 0:
        return None, None
    i = int(idx[0])
    f = (gamma_min - g[i - 1]) / (g[i] - g[i - 1])
    return i, float(sim.t[i - 1] + f * (sim.t[i] - sim.t[i - 1]))


@dataclass(frozen=True)
class Baseline:
    """A conventional recovery simulated on the model: time history, schedule and its numbers."""

    name: str
    sim: object  #: spin_ocp.simulate.Trajectory
    knots_t: np.ndarray
    knots_u: np.ndarray
    altitude_lost_m: float
    time_to_level_s: float
    time_to_stop_rotation_s: float
    description: str

    def summary(self) -> dict:
        from ..dynamics import IY

        i = int(np.searchsorted(self.sim.t, self.time_to_level_s)) + 1
        return {"name": self.name, "description": self.description, "altitude_lost_m": self.altitude_lost_m,
                "time_to_level_s": self.time_to_level_s, "time_to_stop_rotation_s": self.time_to_stop_rotation_s,
                "peak_nz": float(np.max(self.sim.y[:i, IY["nz"]])),
                "peak_speed_mps": float(np.max(self.sim.x[:i, 0]))}


def _finish(name, sim, kt, ku, stop_rate, gamma_min, description):
    rates = np.abs(sim.x[:, 5])
    i_lvl, t_lvl = level_index(sim, gamma_min=gamma_min)
    if i_lvl is None:
        raise SpinOcpError(f"baseline '{name}' did not reach level flight (gamma >= {gamma_min / DEG:.3g} deg) "
                           f"within {sim.t[-1]:.3g} s; lengthen [baselines] t_max_s or change its controls")
    h = np.interp(t_lvl, sim.t, sim.x[:, 12])
    # same definition as the optimum's: the yaw rate stays below stop_rate from then on (to level)
    upto = sim.t <= t_lvl
    above = np.nonzero(rates[upto] >= stop_rate)[0]
    t_stop = 0.0 if above.size == 0 else (float(sim.t[above[-1] + 1]) if above[-1] + 1 < upto.sum()
                                          else float("nan"))
    return Baseline(name, sim, np.asarray(kt), np.asarray(ku), float(sim.x[0, 12] - h), t_lvl, t_stop, description)


def _stop_when_level(gamma_min, t_min=0.5):
    from ..dynamics import IY

    def stop(t, x, y):
        return t > t_min and y[IY["gamma"]] >= gamma_min + 0.02  # a little past the crossing
    return stop


def _baseline_control(value, name, lim, key):
    """A user-given baseline deflection (rad), checked against the problem's limits of ``name``."""
    lo, hi = lim[name]
    if not (lo - 1e-9 <= value <= hi + 1e-9):
        raise ControlLimitError(f"[baselines] {key} = {value / DEG:.4g} deg is outside the {name} limits "
                                f"[{lo / DEG:.4g}, {hi / DEG:.4g}] deg of this problem; choose a value inside them")
    return float(value)


def _anti_spin_rudder(lim, u0):
    """Full rudder against the spin of controls ``u0`` (rad)."""
    return lim["dr"][1] if pro_spin_sign(u0[1]) > 0 else lim["dr"][0]


def standard_recovery_knots(model, problem, spin: SpinStart, dt_out=0.05, beta_limit=None):
    """The standard recovery's schedule as a pilot flies it from ``spin``: ``(knots_t, knots_u,
    t_stop)``, t_stop the time the rotation stops (|r| < standard_stop_rate), found by simulating
    the spin-stop phase. With ``beta_limit`` (rad), a spin-stop phase whose |beta| passes it
    raises :class:`DepartureError`. See :func:`standard_recovery`."""
    bo, rl = problem.baselines, problem.control_rate_limits()
    lim = problem.control_limits()
    u0 = spin.u
    anti = _anti_spin_rudder(lim, u0)
    de_fwd = _baseline_control(bo.standard_de_forward, "de", lim, "standard_de_forward_deg")
    de_pull = _baseline_control(bo.standard_pull_de, "de", lim, "standard_pull_de_deg")
    kt, ku = _per_control_knots([(0.0, {"dr": anti, "da": 0.0}), (bo.standard_de_delay_s, {"de": de_fwd})], u0, rl)
    t_min = bo.standard_de_delay_s + 0.5

    def stopped(t, x, y):
        return t > t_min and abs(float(x[5])) < bo.standard_stop_rate
    sim1 = simulate_piecewise_linear(model, spin.x, kt, ku, bo.t_max_s, dt_out, "standard (spin stop)", stopped,
                                     beta_limit=beta_limit)
    t_dep = sim1.metadata["departed_at_s"]
    if t_dep is not None:
        raise DepartureError(f"standard recovery (spin stop): departed at t = {t_dep:.2f} s (|beta| above "
                             f"{sim1.metadata['beta_limit_deg']:.0f} deg, the model's sideslip envelope)", t_dep)
    if abs(sim1.x[-1, 5]) >= bo.standard_stop_rate:
        raise SpinOcpError(f"standard recovery: rotation did not stop (yaw rate |r| < {bo.standard_stop_rate} rad/s) within "
                           f"{bo.t_max_s} s; the spin may be unrecoverable with these controls")
    t_stop = float(sim1.t[-1])
    u_stop = sim1.u[-1]
    neutral = {"de": 0.0, "dr": 0.0, "da": 0.0}
    kt2, ku2 = _per_control_knots([(0.0, neutral), (0.5, {"de": de_pull})],
                                  u_stop, rl)
    keep = kt < t_stop
    kt_all = np.concatenate([kt[keep], [t_stop], t_stop + kt2[1:]])
    ku_all = np.vstack([ku[keep], [u_stop], ku2[1:]])
    return kt_all, ku_all, t_stop


def standard_recovery(model, problem, spin: SpinStart, dt_out=0.05) -> Baseline:
    """Standard recovery (PARE): ailerons neutral and full anti-spin rudder at once, stick forward
    ``standard_de_delay_s`` later, controls neutral once the rotation stops (yaw rate |r| < standard_stop_rate), then pull out with
    ``standard_pull_de`` until level flight. Controls move at the rate limits."""
    bo = problem.baselines
    kt_all, ku_all, t_stop = standard_recovery_knots(model, problem, spin, dt_out)
    # one trajectory from one schedule: re-simulate the whole recovery from the spin
    sim = simulate_piecewise_linear(model, spin.x, kt_all, ku_all, bo.t_max_s, dt_out, "standard recovery",
                                    _stop_when_level(problem.terminal.gamma_min, t_stop))
    anti = _anti_spin_rudder(problem.control_limits(), spin.u)
    desc = (f"da -> 0 and dr -> {anti / DEG:+.0f} deg at t=0, de -> {bo.standard_de_forward / DEG:+.0f} deg at "
            f"{bo.standard_de_delay_s:g} s, neutral when yaw rate |r| < {bo.standard_stop_rate:g} rad/s "
            f"(t={t_stop:.2f} s), pull de -> {bo.standard_pull_de / DEG:+.0f} deg 0.5 s later, until gamma >= 0; "
            "rate-limited")
    return _finish("standard", sim, kt_all, ku_all, bo.standard_stop_rate, problem.terminal.gamma_min, desc)


def glide_trim_controls(model, problem, altitude):
    """Controls of the steady glide the report returns to (rectilinear trim, zero thrust)."""
    from ..trim import rectilinear_trim

    tr = rectilinear_trim(model, problem.baselines.report_trim_speed_mps, altitude, 0.0)
    return np.array([tr.de, tr.dr, tr.da, 0.0])


def report_recovery(model, problem, spin: SpinStart, dt_out=0.05) -> Baseline:
    """The report's manoeuvre (section 6.2): dr -> +25 deg (anti-spin) at t=0 (45 s in the report),
    de and dr back to the 90 kt glide-trim values ``report_neutral_delay_s`` later (48.5 s), then
    hands off until level flight (gamma >= 0)."""
    bo, rl = problem.baselines, problem.control_rate_limits()
    lim = problem.control_limits()
    u0 = spin.u
    anti = lim["dr"][1] if u0[1] < 0 else lim["dr"][0]
    ut = glide_trim_controls(model, problem, spin.x[12])
    kt, ku = _per_control_knots([(0.0, {"dr": anti}),
                                 (bo.report_neutral_delay_s, {"de": ut[0], "dr": ut[1], "da": ut[2]})], u0, rl)
    sim = simulate_piecewise_linear(model, spin.x, kt, ku, bo.t_max_s, dt_out, "report sequence",
                                    _stop_when_level(problem.terminal.gamma_min, bo.report_neutral_delay_s))
    desc = (f"report section 6.2: dr -> {anti / DEG:+.0f} deg at t=0, de/dr/da -> glide trim "
            f"({ut[0] / DEG:+.1f}, {ut[1] / DEG:+.1f}, {ut[2] / DEG:+.1f} deg) at {bo.report_neutral_delay_s:g} s; rate-limited")
    return _finish("report", sim, kt, ku, bo.standard_stop_rate, problem.terminal.gamma_min, desc)
