"""Control schedules and time-history simulation: ``simulate(model, x0, schedule, t_final)``.

Controls. A :class:`ControlSchedule` is piecewise linear in time: breakpoints ``times`` [s] and
``values`` [n, 4] of u = (de, dr, da [rad], thrust [N]); it holds its last value after the last
breakpoint. Two equal consecutive times make a *step*. With rate limits on (the aircraft's
deflection-rate limits, rad/s), every step of a surface becomes a *ramp* that starts at the step
time and runs at the rate limit until it reaches the new value (so the schedule is explicit about
when a deflection is reached); a ramp that would run past that control's next breakpoint, or a
given linear segment faster than the limit, is an error (:class:`ControlLimitError`), never
silently altered. Thrust has no rate limit. Values are checked against the aircraft's control
limits and thrust against [0, max] at every breakpoint (enough: the schedule is linear between).

Integration. CVODES (BDF, error control, ``rtol`` 1e-8 by default) integrates the model between
consecutive breakpoints, where the controls are exactly u(t) = u_k + (t - t_k) s_k (u_k, s_k,
t_k passed as parameters; ``t`` enters the right-hand side). One CasADi DAE Function is built
per run and shared by the per-segment integrators (so its derivatives are generated once); long
segments are split into chunks of at most ``chunk_s`` for progress reports, and the integrator is
restarted at each breakpoint (where u may have a kink or a step). Output at multiples of
``dt_out`` (plus ``t_final``). The quaternion is renormalised at each restart and in the stored
output (the model's own correction term keeps it on the unit sphere meanwhile; the largest
deviation seen is recorded in ``metadata['quat_norm_max_dev']``).

Stopping. ``stop`` is an optional callable ``(t, x, y) -> bool array`` evaluated at the output
points of each chunk; the simulation ends at the first output point where it is true (the event
is located to the output resolution ``dt_out``; use a small ``dt_out`` for a sharp event time).
``beta_limit`` (rad) ends the run the same way at the first output point with |beta| above it: a
*departure* from the sideslip envelope the model is built for (``dynamics.BETA_BOUND``), recorded
in ``metadata['departed_at_s']``; the chunks are then at most :data:`DEPARTURE_CHUNK_S` long, so a
tumbling flight, which CVODES can take minutes to follow, ends within that of leaving.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .dynamics import CONTROL_NAMES, IU, IX, IY, OUTPUT_NAMES, STATE_NAMES
from .errors import ControlLimitError, SpinOcpError
from .units import DEG, FT, KT

_SURFACES = ("de", "dr", "da")
DEPARTURE_CHUNK_S = 1.0  #: longest chunk, s, between the departure checks of a run with ``beta_limit``


# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ControlSchedule:
    """Piecewise-linear control history u(t) = (de, dr, da, thrust); build with :meth:`build`."""

    times: np.ndarray  #: (n,) s, non-decreasing (a repeated time is a step)
    values: np.ndarray  #: (n, 4) SI/rad
    rate_limited: bool = False

    @classmethod
    def build(cls, aircraft, times, values, rate_limits=True) -> "ControlSchedule":
        """Validate breakpoints against ``aircraft`` limits; convert steps to ramps if rate limited."""
        times = np.asarray(times, float).ravel()
        values = np.atleast_2d(np.asarray(values, float))
        if values.shape != (times.size, 4):
            raise ControlLimitError(f"control schedule: values must have shape ({times.size}, 4) "
                                    f"for {times.size} times, got {values.shape}")
        if times.size == 0:
            raise ControlLimitError("control schedule: needs at least one breakpoint")
        if not np.all(np.isfinite(times)) or not np.all(np.isfinite(values)):
            raise ControlLimitError("control schedule: times and values must be finite numbers")
        if times[0] < 0:
            raise ControlLimitError(f"control schedule: time {times[0]:g} s is negative; "
                                    "schedules start at t >= 0")
        if np.any(np.diff(times) < 0):
            k = int(np.nonzero(np.diff(times) < 0)[0][0])
            raise ControlLimitError(f"control schedule: times must increase, but {times[k + 1]:g} s "
                                    f"follows {times[k]:g} s")
        check_controls(aircraft, times, values)
        if not rate_limits:
            return cls(times, values, False)
        per_control = []
        for j, name in enumerate(CONTROL_NAMES):
            t_j, v_j = _simplify(times, values[:, j])
            if name in _SURFACES:
                t_j, v_j = _ramp_steps(t_j, v_j, aircraft.controls.rate_limits[name], name)
            per_control.append((t_j, v_j))
        grid = np.unique(np.concatenate([t for t, _ in per_control]))
        # thrust steps survive: keep them as repeated times
        t_thr, v_thr = per_control[3]
        steps = [t_thr[k] for k in range(len(t_thr) - 1) if t_thr[k + 1] == t_thr[k]]
        out_t, out_v = [], []
        for tg in grid:
            reps = 2 if tg in steps else 1
            for rep in range(reps):
                row = [_pl_eval(t_c, v_c, tg, left=(reps == 2 and rep == 0)) for t_c, v_c in per_control]
                out_t.append(tg)
                out_v.append(row)
        return cls(np.array(out_t), np.array(out_v), True)

    @classmethod
    def from_events(cls, aircraft, u0, events, rate_limits=True) -> "ControlSchedule":
        """Hold ``u0`` from t = 0; each event ``(t, {name: value})`` steps the named controls.

        Names are 'de', 'dr', 'da' (rad) and 'thrust' (N). With rate limits the steps become
        ramps at the aircraft's rate limits (see the module notes).
        """
        u = np.array(u0, float)
        times, values = [0.0], [u.copy()]
        for t, change in sorted(events, key=lambda e: e[0]):
            unknown = set(change) - set(CONTROL_NAMES)
            if unknown:
                raise ControlLimitError(f"control event at t = {t:g} s: unknown control(s) "
                                        f"{sorted(unknown)}; known: {list(CONTROL_NAMES)}")
            times.append(float(t))
            values.append(u.copy())
            for name, v in change.items():
                u[IU[name]] = float(v)
            times.append(float(t))
            values.append(u.copy())
        return cls.build(aircraft, times, values, rate_limits)

    def value(self, t):
        """u at time(s) t: shape (4,) for a scalar, (N, 4) for an array (right limit at a step)."""
        scalar = np.ndim(t) == 0
        tt = np.atleast_1d(np.asarray(t, float))
        out = np.empty((tt.size, 4))
        for j in range(4):
            out[:, j] = [_pl_eval(self.times, self.values[:, j], ti) for ti in tt]
        return out[0] if scalar else out

    def segments(self, t_final):
        """[(t0, t1, u0, slope)] covering [0, t_final]: u = u0 + (t - t0) * slope inside."""
        ts = list(self.times[self.times < t_final])
        bounds = sorted(set([0.0] + [t for t in ts if t > 0] + [float(t_final)]))
        segs = []
        for a, b in zip(bounds[:-1], bounds[1:]):
            ua = self.value_right(a)
            ub = self.value_left(b)
            segs.append((a, b, ua, (ub - ua) / (b - a)))
        return segs

    def value_right(self, t):
        """u just after t (after any step at t)."""
        return np.array([_pl_eval(self.times, self.values[:, j], t) for j in range(4)])

    def value_left(self, t):
        """u just before t (before any step at t)."""
        return np.array([_pl_eval(self.times, self.values[:, j], t, left=True) for j in range(4)])


def check_controls(aircraft, times, values):
    """Raise :class:`ControlLimitError` naming control, time and limit for any value out of range."""
    lim = aircraft.controls.limits
    for k, (t, row) in enumerate(zip(times, values)):
        for j, name in enumerate(_SURFACES):
            lo, hi = lim[name]
            if not (lo - 1e-9 <= row[j] <= hi + 1e-9):
                raise ControlLimitError(
                    f"control schedule: {name} = {row[j] / DEG:.4g} deg at t = {t:g} s is outside its "
                    f"limits [{lo / DEG:.4g}, {hi / DEG:.4g}] deg of {aircraft.name}; choose a "
                    "deflection inside them")
        if not (0.0 <= row[3] <= aircraft.thrust.max_N):
            raise ControlLimitError(
                f"control schedule: thrust = {row[3]:.5g} N at t = {t:g} s is outside [0, "
                f"{aircraft.thrust.max_N:.5g}] N of {aircraft.name}; choose a thrust inside it")


def _pl_eval(times, vals, t, left=False):
    """Piecewise-linear value, steps at repeated times (right limit, or left limit if ``left``);
    constant before the first and after the last breakpoint."""
    n = len(times)
    k = int(np.searchsorted(times, t, side="left" if left else "right"))
    if k == 0:
        return float(vals[0])
    if k == n:
        return float(vals[-1])
    t0, t1 = times[k - 1], times[k]
    return float(vals[k - 1] + (vals[k] - vals[k - 1]) * (t - t0) / (t1 - t0))


def _simplify(times, vals):
    """Drop breakpoints through which one control is linear (keeps steps and kinks)."""
    t, v = list(times), list(vals)
    keep_t, keep_v = [t[0]], [v[0]]
    for k in range(1, len(t) - 1):
        t0, v0, t1, v1, t2, v2 = keep_t[-1], keep_v[-1], t[k], v[k], t[k + 1], v[k + 1]
        if t1 == t0 or t2 == t1:
            if t1 == t0 and v1 == v0:
                continue  # repeated point without a step
            keep_t.append(t1)
            keep_v.append(v1)
            continue
        s01, s12 = (v1 - v0) / (t1 - t0), (v2 - v1) / (t2 - t1)
        if abs(s01 - s12) > 1e-12 * max(1.0, abs(s01), abs(s12)):
            keep_t.append(t1)
            keep_v.append(v1)
    if len(t) > 1 and not (t[-1] == keep_t[-1] and v[-1] == keep_v[-1]):
        keep_t.append(t[-1])
        keep_v.append(v[-1])
    return np.array(keep_t), np.array(keep_v)


def _ramp_steps(t, v, rate, name):
    """Replace each step of one surface by a ramp at ``rate`` (rad/s); check the given slopes."""
    out_t, out_v = [t[0]], [v[0]]
    k = 1
    while k < len(t):
        if t[k] == out_t[-1] or (t[k] == t[k - 1]):
            jump = v[k] - out_v[-1]
            t_end = t[k] + abs(jump) / rate
            nxt = t[k + 1] if k + 1 < len(t) else np.inf
            if t_end > nxt + 1e-12:
                raise ControlLimitError(
                    f"control schedule: the {name} step of {jump / DEG:.4g} deg at t = {t[k]:g} s needs "
                    f"{abs(jump) / rate:.3g} s at the rate limit {rate / DEG:.3g} deg/s but the next "
                    f"{name} breakpoint is at t = {nxt:g} s; space the events further apart")
            out_t.append(t_end)
            out_v.append(v[k])
        else:
            slope = (v[k] - out_v[-1]) / (t[k] - out_t[-1])
            if abs(slope) > rate * (1 + 1e-9):
                raise ControlLimitError(
                    f"control schedule: {name} moves at {slope / DEG:.4g} deg/s between t = "
                    f"{out_t[-1]:g} s and {t[k]:g} s, beyond its rate limit {rate / DEG:.3g} deg/s; "
                    "slow the segment down or give it as a step (which becomes a rate-limited ramp)")
            out_t.append(t[k])
            out_v.append(v[k])
        k += 1
    return np.array(out_t), np.array(out_v)


# ------------------------------------------------------------------------------------------------
#: column name and factor for :meth:`Trajectory.to_columns` (value_in_column = value_SI / factor)
_ANGLE = {"alpha", "beta", "phi", "theta", "psi", "gamma", "track", "de", "dr", "da"}
_RATE = {"p", "q", "r", "Omega", "alpha_dot", "beta_dot", "p_rot", "q_rot", "r_rot",
         "p_dist", "q_dist", "r_dist", "omega_residual"}


def _column_spec(name):
    if name in _ANGLE:
        return f"{name}_deg", DEG
    if name in _RATE:
        return f"{name}_radps", 1.0
    if name in ("nz", "ny", "nx"):
        return f"{name}_g", 1.0
    special = {"V": ("V_mps", 1.0), "north": ("north_m", 1.0), "east": ("east_m", 1.0),
               "altitude": ("altitude_m", 1.0), "thrust": ("thrust_N", 1.0), "qbar": ("qbar_Pa", 1.0),
               "sink_rate": ("sink_rate_mps", 1.0)}
    return special.get(name, (name, 1.0))


@dataclass(frozen=True)
class Trajectory:
    """A simulated time history: t (N,), x (N, 13), u (N, 4), y (N, len(OUTPUT_NAMES)), SI/rad."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    aircraft_label: str = ""
    provenance: str = ""
    metadata: dict = field(default_factory=dict)

    def column(self, name) -> np.ndarray:
        """Any state, control or output by name (SI/rad), or 't'."""
        if name == "t":
            return self.t
        if name in IX:
            return self.x[:, IX[name]]
        if name in IU:
            return self.u[:, IU[name]]
        if name in IY:
            return self.y[:, IY[name]]
        raise KeyError(f"unknown trajectory column '{name}'; states {list(STATE_NAMES)}, controls "
                       f"{list(CONTROL_NAMES)}, outputs {list(OUTPUT_NAMES)}")

    def to_columns(self) -> dict:
        """Columns with unit-suffixed names (degrees, m, m/s, rad/s, g) for CSV."""
        cols = {"t_s": self.t}
        for name in STATE_NAMES + CONTROL_NAMES + OUTPUT_NAMES:
            if name in ("quat_norm",) or (name in cols):
                continue
            key, fac = _column_spec(name)
            if key in cols:
                continue
            cols[key] = self.column(name) / fac
        cols["speed_kt"] = self.column("V") / KT
        cols["altitude_ft"] = self.column("altitude") / FT
        cols["quat_norm"] = self.column("quat_norm")
        return cols

    def sample(self, t):
        """State interpolated linearly at time t (for quick looks; not for accurate work)."""
        return np.array([np.interp(t, self.t, self.x[:, j]) for j in range(self.x.shape[1])])


# ------------------------------------------------------------------------------------------------
def _dae_function(model):
    """The DAE Function (t, x, z, p, u) -> ode with p = (u0[4], slope[4], t0) shared per run."""
    t, x, p = ca.MX.sym("t"), ca.MX.sym("x", 13), ca.MX.sym("p", 9)
    z, u = ca.MX.sym("z", 0), ca.MX.sym("u", 0)
    uu = p[0:4] + (t - p[8]) * p[4:8]
    empty = ca.MX(0, 1)
    return ca.Function("spin_dae", [t, x, z, p, u], [model.f(x, uu), empty, empty, empty],
                       ca.dyn_in(), ca.dyn_out())


def simulate(model, x0, schedule, t_final, dt_out=0.05, rtol=1e-8, atol=1e-8, chunk_s=10.0,
             stop=None, progress=None, max_num_steps=200000, beta_limit=None) -> Trajectory:
    """Integrate ``model`` from ``x0`` under ``schedule`` (a :class:`ControlSchedule`) to t_final.

    Returns a :class:`Trajectory` sampled at multiples of ``dt_out`` and at ``t_final`` (or at the
    stop or departure point: ``stop`` and ``beta_limit`` rad, see the module). ``progress(t, x)`` is
    called after each chunk (at most ``chunk_s`` simulated seconds). Raises :class:`SpinOcpError`
    if CVODES fails, with the time reached.
    """
    from . import validation as check

    t_final = check.number("t_final", t_final, 0.0, unit="s", open_lo=True)
    dt_out = check.number("dt_out", dt_out, 0.0, unit="s", open_lo=True)
    rtol = check.number("rtol", rtol, 0.0, 1e-2, open_lo=True)
    if beta_limit is not None:
        beta_limit = check.number("beta_limit", beta_limit, 0.0, np.pi / 2, unit="rad", open_lo=True)
        chunk_s = min(chunk_s, DEPARTURE_CHUNK_S)
    x0 = check.state("x0", x0).copy()
    if not np.linalg.norm(x0[6:10]) > 0:
        raise check.InputError("x0[6:10] = 0: the attitude quaternion is zero; allowed: a non-zero quaternion")
    x0[6:10] /= np.linalg.norm(x0[6:10])
    dae = _dae_function(model)
    # SUNDIALS' own warnings (e.g. "t + h = t on the next step", repeated per step of a diverging
    # draw) stay out of the output: a failure raises SpinOcpError below, with CVODES's flag
    opts = {"reltol": rtol, "abstol": atol, "max_num_steps": max_num_steps, "disable_internal_warnings": True}
    wall0 = time.perf_counter()
    ts, xs = [0.0], [x0.copy()]
    xk, qdev, stopped_at, departed_at = x0.copy(), 0.0, None, None
    n_out = dt_out
    for a, b, ua, slope in schedule.segments(t_final):
        cur = a
        while cur < b - 1e-12 and stopped_at is None:
            end = min(b, cur + chunk_s)
            if b - end < 1e-9:
                end = b
            k0 = int(np.floor(cur / n_out + 1e-9)) + 1
            grid = [k * n_out for k in range(k0, int(np.ceil(end / n_out - 1e-9)) + 1) if k * n_out < end - 1e-9]
            grid.append(end)
            integ = ca.integrator("sim", "cvodes", dae, cur, grid, opts)
            try:
                res = integ(x0=xk, p=np.concatenate([ua, slope, [a]]))
            except RuntimeError as exc:
                raise SpinOcpError(f"simulate: CVODES failed between t = {cur:.4g} s and {end:.4g} s "
                                   f"({exc}); try a looser rtol or check the state for NaN") from None
            X = np.asarray(res["xf"], float).T
            qn = np.linalg.norm(X[:, 6:10], axis=1)
            qdev = max(qdev, float(np.max(np.abs(qn - 1))))
            X[:, 6:10] /= qn[:, None]
            is_out = np.array([abs(g / n_out - round(g / n_out)) < 1e-7 or abs(g - t_final) < 1e-12
                               for g in grid])
            g_arr = np.array(grid)
            if (stop is not None or beta_limit is not None) and is_out.any():
                gone = _departed(X[is_out], beta_limit)
                ends = gone.copy()
                if stop is not None:
                    y_chunk = _outputs(model, X[is_out], schedule.value(g_arr[is_out]))
                    ends |= np.asarray(stop(g_arr[is_out], X[is_out], y_chunk), bool)
                hit = np.nonzero(ends)[0]
                if hit.size:
                    last = np.nonzero(is_out)[0][hit[0]]
                    is_out[last + 1:] = False
                    stopped_at = float(g_arr[last])
                    departed_at = stopped_at if gone[hit[0]] else None
            ts.extend(g_arr[is_out].tolist())
            xs.extend(X[is_out])
            xk = X[-1].copy()
            cur = end
            if progress is not None:
                progress(cur if stopped_at is None else stopped_at, xk)
        if stopped_at is not None:
            break
    t_arr = np.array(ts)
    # de-duplicate (a segment end that is also an output point)
    keep = np.concatenate([[True], np.diff(t_arr) > 1e-9])
    t_arr, x_arr = t_arr[keep], np.array(xs)[keep]
    u_arr = schedule.value(t_arr)
    y_arr = _outputs(model, x_arr, u_arr)
    ac = model.aircraft
    meta = {"integrator": "cvodes", "rtol": rtol, "atol": atol, "dt_out_s": dt_out,
            "t_final_s": float(t_arr[-1]), "stopped_at_s": stopped_at, "departed_at_s": departed_at,
            "beta_limit_deg": None if beta_limit is None else beta_limit / DEG,
            "quat_norm_max_dev": qdev, "wall_time_s": time.perf_counter() - wall0,
            "rate_limited_controls": schedule.rate_limited, "aircraft": ac.name}
    return Trajectory(t_arr, x_arr, u_arr, y_arr, ac.label, ac.provenance, meta)


def _departed(X, beta_limit):
    """Per row of states X: |beta| above ``beta_limit`` rad (all False without a limit)."""
    if beta_limit is None:
        return np.zeros(X.shape[0], bool)
    return np.abs(X[:, IX["beta"]]) > beta_limit


def _outputs(model, X, U):
    """Model outputs at many points in one CasADi call (mapped), shape (N, n_outputs)."""
    n = X.shape[0]
    fm = model.outputs.map(n)
    return np.asarray(fm(X.T, U.T), float).T.reshape(n, -1)


__all__ = ["ControlSchedule", "Trajectory", "simulate", "check_controls"]
