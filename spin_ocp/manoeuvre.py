"""Time-history manoeuvres from a declarative problem file (TOML), report section 6.2.

A problem file names the aircraft, the initial rectilinear trim and a list of control events::

    aircraft = "wamira_like"
    t_final_s = 70.0
    dt_out_s = 0.05
    rate_limits = true                 # steps become ramps at the aircraft's rate limits

    [trim]                             # initial steady rectilinear trim (spin_ocp.trim)
    speed_kt = 90.0                    # TRUE airspeed
    altitude_ft = 10000.0
    thrust_N = 0.0

    [stall]                            # what "at = 'stall'" means
    definition = "alpha_CLmax"         # or "alpha", with stall_alpha_deg = ...
    # stall_alpha_deg = 18.0

    [[events]]
    t_s = 5.0                          # either a time ...
    de_deg = -25.0
    [[events]]
    at = "stall"                       # ... or the stall
    dr_deg = -25.0
    [[events]]
    t_s = 48.5
    de_deg = "trim"                    # back to the trim value
    label = "controls to trim"

The stall. With ``definition = "alpha_CLmax"`` the stall angle is the angle of attack of the first
(local) maximum of C_L of the aircraft's tables, the stall break (beta = 0,
Omega* = 0, no damping) at the controls set by the trim and the events listed before the stall
event in the file, found on a 0.05 deg grid over 0..60 deg; with ``definition = "alpha"``
it is ``stall_alpha_deg``. The stall time is the first output point (resolution ``STALL_DT_S``)
at which alpha exceeds the stall angle, found by a first simulation that stops there; the
manoeuvre is then simulated from t = 0 with the complete schedule (identical up to the stall).

The anti-spin rudder. The pro-spin rudder sign is that of the rudder set at the stall (or, with
no rudder at the stall, of the first rudder event beyond ANTI_SPIN_MIN_DR); the anti-spin time is
that of the first later event that moves the rudder beyond ANTI_SPIN_MIN_DR the other way. So a
port spin (dr > 0 pro-spin) is handled like a starboard one.

Errors: unknown keys or malformed values (including a trim altitude above the atmosphere model's
11 000 m) raise :class:`ProblemFileError`, deflections beyond
the aircraft's limits :class:`ControlLimitError`, an unknown aircraft :class:`AircraftError`.
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from .atmosphere import check_altitude
from .errors import ProblemFileError, SpinOcpError
from .units import DEG, FT, KT
from .validation import airspeed as check_speed

STALL_DT_S = 0.01  #: output step of the simulation that locates the stall
RECOVERY_RATE = 0.2  #: rad/s: the spin has stopped once |Omega| (rate about the flight path) ...
RECOVERY_HOLD_S = 1.0  #: ... stays below RECOVERY_RATE for this long
ANTI_SPIN_MIN_DR = 5 * DEG  #: rad: smallest rudder deflection counted as pro- or anti-spin
ENTRY_AFTER_STALL_S = 5.0  #: s: the entry window ends this long after the stall
TOP_KEYS = {"aircraft", "title", "description", "t_final_s", "dt_out_s", "rate_limits", "rtol", "trim",
            "stall", "events"}
TRIM_KEYS = {"speed_kt", "altitude_ft", "thrust_N"}
STALL_KEYS = {"definition", "stall_alpha_deg"}
EVENT_KEYS = {"t_s", "at", "label", "de_deg", "dr_deg", "da_deg", "thrust_N"}
EVENT_CONTROLS = {"de_deg": "de", "dr_deg": "dr", "da_deg": "da", "thrust_N": "thrust"}

#: the report's manoeuvre (REFERENCE section 6, report section 6.2), for comparison
REPORT_MANOEUVRE = {"spin_alpha_deg": 48.0, "spin_omega_star": 0.36, "period_s": 2.3,
                    "spin_yaw_rate_radps": 2.1, "peak_speed_kt": 225.0, "altitude_lost_ft": 9000.0,
                    "heading_change_deg": 45.0, "recovery_time_s": 3.0, "stall_time_s": 6.0,
                    "entry_min_speed_kt": 75.0, "min_gamma_deg": -90.0}


@dataclass(frozen=True)
class Event:
    """One control event: at time ``t`` [s] or at the stall (``at == 'stall'``), set controls."""

    t: float | None
    at: str | None
    controls: dict  #: name -> value (rad / N) or the string "trim"
    label: str


@dataclass(frozen=True)
class ManoeuvreProblem:
    """A validated problem file (SI/rad inside)."""

    path: Path | None
    aircraft: str
    t_final: float
    dt_out: float
    rate_limits: bool
    rtol: float
    speed: float  #: m/s TRUE airspeed
    altitude: float  #: m
    thrust: float  #: N
    stall_definition: str
    stall_alpha: float | None
    events: tuple
    title: str = ""
    raw: dict = field(default_factory=dict)


def _err(where, msg):
    return ProblemFileError(f"{where}: {msg}")


def _number(d, key, where, positive=False, nonneg=False):
    """``d[key]`` as a finite float (positive / non-negative if asked), via :mod:`spin_ocp.validation`."""
    from . import validation as check

    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(where, f"'{key}' must be a number, got {v!r}")
    return check.number(f"{where}: {key}", v, 0.0 if (positive or nonneg) else -math.inf, open_lo=positive,
                        error=ProblemFileError)


def _unknown(d, allowed, where):
    bad = sorted(set(d) - set(allowed))
    if bad:
        raise _err(where, f"unknown key(s) {bad}; allowed: {sorted(allowed)}")


def load_manoeuvre(path) -> ManoeuvreProblem:
    """Read and validate a manoeuvre problem file (see the module notes for the format)."""
    path = Path(path)
    if not path.is_file():
        raise ProblemFileError(f"{path}: no such problem file; give the path of a .toml file")
    try:
        cfg = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ProblemFileError(f"{path}: not valid TOML ({exc})") from None
    return parse_manoeuvre(cfg, str(path))


def parse_manoeuvre(cfg: dict, where="problem") -> ManoeuvreProblem:
    """Validate a problem dict (as read from TOML)."""
    _unknown(cfg, TOP_KEYS, where)
    for key in ("aircraft", "t_final_s", "trim", "events"):
        if key not in cfg:
            raise _err(where, f"missing key '{key}'")
    if not isinstance(cfg["aircraft"], str):
        raise _err(where, f"'aircraft' must be a name or a folder path (string), got {cfg['aircraft']!r}")
    t_final = _number(cfg, "t_final_s", where, positive=True)
    dt_out = _number(cfg, "dt_out_s", where, positive=True) if "dt_out_s" in cfg else 0.05
    rtol = _number(cfg, "rtol", where, positive=True) if "rtol" in cfg else 1e-8
    rate_limits = cfg.get("rate_limits", True)
    if not isinstance(rate_limits, bool):
        raise _err(where, f"'rate_limits' must be true or false, got {rate_limits!r}")
    trim = cfg["trim"]
    if not isinstance(trim, dict):
        raise _err(where, "[trim] must be a table")
    _unknown(trim, TRIM_KEYS, where + " [trim]")
    for key in ("speed_kt", "altitude_ft"):
        if key not in trim:
            raise _err(where + " [trim]", f"missing key '{key}'")
    speed = _number(trim, "speed_kt", where + " [trim]", positive=True) * KT
    check_speed(where + " [trim]: speed_kt", speed / KT, "kt", error=ProblemFileError)
    altitude = _number(trim, "altitude_ft", where + " [trim]") * FT
    check_altitude(altitude, where + " [trim] altitude_ft", ProblemFileError)
    thrust = _number(trim, "thrust_N", where + " [trim]", nonneg=True) if "thrust_N" in trim else 0.0
    stall = cfg.get("stall", {})
    if not isinstance(stall, dict):
        raise _err(where, "[stall] must be a table")
    _unknown(stall, STALL_KEYS, where + " [stall]")
    definition = stall.get("definition", "alpha_CLmax")
    if definition not in ("alpha_CLmax", "alpha"):
        raise _err(where + " [stall]", f"definition must be 'alpha_CLmax' or 'alpha', got {definition!r}")
    stall_alpha = None
    if definition == "alpha":
        if "stall_alpha_deg" not in stall:
            raise _err(where + " [stall]", "definition 'alpha' needs stall_alpha_deg")
        stall_alpha = _number(stall, "stall_alpha_deg", where + " [stall]", positive=True) * DEG
    elif "stall_alpha_deg" in stall:
        raise _err(where + " [stall]", "stall_alpha_deg is only used with definition = 'alpha'")
    events_raw = cfg["events"]
    if not isinstance(events_raw, list) or not all(isinstance(e, dict) for e in events_raw):
        raise _err(where, "'events' must be an array of tables ([[events]])")
    events = []
    for k, e in enumerate(events_raw):
        w = f"{where} [[events]] #{k + 1}"
        _unknown(e, EVENT_KEYS, w)
        if ("t_s" in e) == ("at" in e):
            raise _err(w, "give exactly one of 't_s' (time, s) or 'at' (\"stall\")")
        t = None
        if "t_s" in e:
            t = _number(e, "t_s", w)
            if t < 0:
                raise _err(w, f"t_s = {t:g} s is negative; event times start at 0")
            if t > t_final:
                raise _err(w, f"t_s = {t:g} s is after t_final_s = {t_final:g} s")
        elif e["at"] != "stall":
            raise _err(w, f"'at' must be \"stall\", got {e['at']!r}")
        controls = {}
        for key, name in EVENT_CONTROLS.items():
            if key in e:
                v = e[key]
                if v == "trim":
                    controls[name] = "trim"
                elif isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise _err(w, f"'{key}' = {v!r}: not a finite number; allowed: a finite number or \"trim\"")
                else:
                    controls[name] = float(v) * (DEG if key.endswith("_deg") else 1.0)
        if not controls:
            raise _err(w, f"the event sets no control; give one of {sorted(EVENT_CONTROLS)}")
        label = str(e.get("label", _default_label(t, e.get("at"), controls)))
        events.append(Event(t, e.get("at"), controls, label))
    if sum(1 for e in events if e.at == "stall") > 1:
        raise _err(where, "at most one event may be 'at = \"stall\"'")
    return ManoeuvreProblem(None if where == "problem" else Path(where), cfg["aircraft"], t_final,
                            dt_out, rate_limits, rtol, speed, altitude, thrust, definition,
                            stall_alpha, tuple(events), str(cfg.get("title", "")), dict(cfg))


def _default_label(t, at, controls):
    parts = [f"{n} -> {'trim' if v == 'trim' else (f'{v / DEG:.3g} deg' if n != 'thrust' else f'{v:.4g} N')}"
             for n, v in controls.items()]
    return ("stall: " if at == "stall" else "") + ", ".join(parts)


def stall_alpha_clmax(model, de, dr, da, lo=0.0, hi=60 * DEG, step=0.05 * DEG):
    """Stall angle (rad) and C_L there: the FIRST maximum of C_L(alpha) in the tables at these
    controls, beta = Omega* = 0, scanning alpha upwards from ``lo`` (the stall break).

    The first local maximum, not the global one: the synthetic tables' post-stall normal-force
    "plateau" lets C_L rise again beyond the break (to a second, higher maximum near 30 deg for
    the wamira_like tables), which is not the stall. If C_L rises all the way, ``hi`` is returned.
    """
    alphas = np.arange(lo, hi + step / 2, step)
    a = ca.MX.sym("a")
    c = model.aero.rotary(de, dr, da, 0, a, 0)
    cl = ca.Function("cl_alpha", [a], [c[0] * ca.sin(a) - c[2] * ca.cos(a)]).map(alphas.size)
    CL = np.asarray(cl(alphas.reshape(1, -1)), float).ravel()
    falling = np.nonzero(np.diff(CL) < 0)[0]
    k = int(falling[0]) if falling.size else alphas.size - 1
    return float(alphas[k]), float(CL[k])


def _resolve(controls, trim_u):
    """Event controls with "trim" replaced by the trim value (rad / N)."""
    from .dynamics import IU

    out = {}
    for name, v in controls.items():
        out[name] = float(trim_u[IU[name]]) if v == "trim" else v
    return out


def run_manoeuvre(problem: ManoeuvreProblem, progress=None, aircraft=None, max_num_steps=200000):
    """Trim, locate the stall, simulate; returns ``(Trajectory, summary dict)``.

    ``progress(t, x)`` is called during the main simulation (every <= 10 simulated seconds).
    ``aircraft`` (an :class:`~spin_ocp.aircraft.Aircraft`) flies instead of ``problem.aircraft``
    (used by the synthetic model's calibration, which builds tables in memory); ``max_num_steps``
    is CVODES' step limit per output chunk (a search lowers it to give up early on tumbling cases).
    """
    from .aircraft import load_aircraft
    from .dynamics import IU, IX, SpinModel
    from .simulate import ControlSchedule, simulate
    from .trim import rectilinear_trim

    wall0 = time.perf_counter()
    ac = load_aircraft(problem.aircraft) if aircraft is None else aircraft
    check_event_limits(problem, ac)
    model = SpinModel(ac)
    trim = rectilinear_trim(model, problem.speed, problem.altitude, problem.thrust)
    timed = [(e.t, _resolve(e.controls, trim.u), e.label) for e in problem.events if e.t is not None]
    stall_ev = [e for e in problem.events if e.at == "stall"]
    event_times = {"trim": 0.0}
    stall_info = {"definition": problem.stall_definition}
    t_first = min((t for t, _, _ in timed), default=None)  # first timed event (the entry input)
    # the timed part of the schedule: validated at once (limits, rates), and flown up to the stall
    sched0 = ControlSchedule.from_events(ac, trim.u, [(t, c) for t, c, _ in timed], problem.rate_limits)
    t_stall = None
    if stall_ev:
        if problem.stall_definition == "alpha":
            a_stall = problem.stall_alpha
        else:
            # controls in effect once the events listed before the stall event in the file have
            # been applied (in the report's manoeuvre: trim with de = -25 deg)
            u_pre = np.array(trim.u, float)
            for e in problem.events[:problem.events.index(stall_ev[0])]:
                for name, v in _resolve(e.controls, trim.u).items():
                    u_pre[IU[name]] = v
            a_stall, clmax = stall_alpha_clmax(model, u_pre[IU["de"]], u_pre[IU["dr"]], u_pre[IU["da"]])
            stall_info["CL_max"] = clmax
        stall_info["stall_alpha_deg"] = a_stall / DEG
        pre = simulate(model, trim.x, sched0, problem.t_final, dt_out=STALL_DT_S, rtol=problem.rtol,
                       stop=lambda t, x, y: x[:, IX["alpha"]] > a_stall, max_num_steps=max_num_steps)
        if pre.metadata["stopped_at_s"] is None:
            raise SpinOcpError(
                f"the aircraft never stalls: alpha stays below {a_stall / DEG:.3g} deg (max "
                f"{pre.column('alpha').max() / DEG:.3g} deg) until t = {problem.t_final:g} s, so the "
                "event 'at = \"stall\"' never happens; give it a time (t_s) or a lower stall_alpha_deg")
        t_stall = pre.metadata["stopped_at_s"]
        stall_info["stall_time_s"] = t_stall
        timed.append((t_stall, _resolve(stall_ev[0].controls, trim.u), stall_ev[0].label))
    sched = ControlSchedule.from_events(ac, trim.u, [(t, c) for t, c, _ in timed], problem.rate_limits)
    traj = simulate(model, trim.x, sched, problem.t_final, dt_out=problem.dt_out, rtol=problem.rtol,
                    progress=progress, max_num_steps=max_num_steps)
    for t, _, label in sorted(timed, key=lambda e: e[0]):
        event_times[label] = t
    summary = summarise(traj, trim, t_stall, _anti_spin_time(problem, timed), stall_info,
                        t_first_event=t_first)
    summary["events_s"] = event_times
    summary["trim"] = trim.to_json()
    summary["simulation"] = {k: v for k, v in traj.metadata.items()}
    summary["wall_time_s"] = time.perf_counter() - wall0
    summary["aircraft"] = ac.label
    summary["provenance"] = ac.provenance
    return traj, summary


def check_event_limits(problem, aircraft):
    """Raise :class:`ControlLimitError` for an event deflection or thrust beyond the aircraft's."""
    from .errors import ControlLimitError

    for e in problem.events:
        when = f"t = {e.t:g} s" if e.t is not None else "the stall"
        for name, v in e.controls.items():
            if v == "trim":
                continue
            if name == "thrust":
                if not 0.0 <= v <= aircraft.thrust.max_N:
                    raise ControlLimitError(
                        f"event '{e.label}' at {when}: thrust {v:.5g} N is outside [0, "
                        f"{aircraft.thrust.max_N:.5g}] N of {aircraft.name}")
                continue
            lo, hi = aircraft.controls.limits[name]
            if not lo - 1e-9 <= v <= hi + 1e-9:
                raise ControlLimitError(
                    f"event '{e.label}' at {when}: {name} = {v / DEG:.4g} deg is outside its limits "
                    f"[{lo / DEG:.4g}, {hi / DEG:.4g}] deg of {aircraft.name}; choose a deflection "
                    "inside them")


def _pro_spin_sign(problem, timed):
    """Sign (+1 / -1) of the pro-spin rudder: that of the rudder set at the stall, else of the
    first rudder event (in time) beyond ANTI_SPIN_MIN_DR; 0 if there is none."""
    stall_dr = [e.controls.get("dr") for e in problem.events if e.at == "stall"]
    if stall_dr and isinstance(stall_dr[0], float) and abs(stall_dr[0]) > ANTI_SPIN_MIN_DR:
        return float(np.sign(stall_dr[0]))
    for _, c, _ in sorted(timed, key=lambda e: e[0]):
        dr = c.get("dr")
        if dr is not None and abs(dr) > ANTI_SPIN_MIN_DR:
            return float(np.sign(dr))
    return 0.0


def _anti_spin_time(problem, timed):
    """Time of the first event that moves the rudder beyond ANTI_SPIN_MIN_DR against the
    pro-spin sign (:func:`_pro_spin_sign`: dr < 0 for the report's starboard spin, dr > 0 for a
    port one) after a pro-spin deflection, else None."""
    sgn = _pro_spin_sign(problem, timed)
    if sgn == 0.0:
        return None
    seen_pro = False
    for t, c, _ in sorted(timed, key=lambda e: e[0]):
        dr = c.get("dr")
        if dr is None or abs(dr) <= ANTI_SPIN_MIN_DR:
            continue
        if np.sign(dr) == sgn:
            seen_pro = True
        elif seen_pro:
            return t
    return None


def summarise(traj, trim, t_stall, t_anti, stall_info=None, t_first_event=None) -> dict:
    """Spin and recovery numbers of a manoeuvre, with units in the keys, beside the report's.

    Definitions: the developed spin is the last (up to) three whole turns of heading (psi,
    unwrapped) before the anti-spin rudder; its alpha, Omega*, yaw rate, V are means over those
    turns and the period the mean time per turn. Recovery time: from the anti-spin rudder to the
    first time after which |Omega| (rotation rate about the flight path) stays below
    RECOVERY_RATE (rad/s) for RECOVERY_HOLD_S. Altitude lost: initial minus final altitude.
    Entry minimum speed: the least V from ``t_first_event`` (the first timed control event, the
    entry input; 0 if None) to ENTRY_AFTER_STALL_S after the stall (after that event if no stall).
    """
    t = traj.t
    alpha, V, r = traj.column("alpha"), traj.column("V"), traj.column("r")
    psi = np.unwrap(traj.column("psi"))
    h, gamma = traj.column("altitude"), traj.column("gamma")
    om_star = traj.column("omega_star")
    out = {"stall": stall_info or {}, "stall_time_s": t_stall, "anti_spin_time_s": t_anti,
           "recovery_Omega_threshold_radps": RECOVERY_RATE,
           "recovery_hold_s": RECOVERY_HOLD_S}
    t_end_spin = t_anti if t_anti is not None else t[-1]
    t_start = t_stall if t_stall is not None else 0.0
    win = (t >= t_start) & (t <= t_end_spin)
    turns = float((psi[win][-1] - psi[win][0]) / (2 * np.pi)) if win.any() else 0.0
    out["turns"] = turns
    out["spin_direction"] = "starboard (clockwise from above)" if turns > 0 else "port" if turns < 0 else "none"
    spin = {"spin_developed": False, "spin_alpha_deg": None, "spin_omega_star": None, "period_s": None,
            "spin_yaw_rate_radps": None, "spin_V_mps": None, "spin_beta_deg": None, "turns_averaged": 0}
    if abs(turns) >= 2.0:
        sgn = np.sign(turns)
        rel = sgn * (psi - psi[win][0])
        tw = t[win]
        levels = np.arange(1, int(abs(turns)) + 1) * 2 * np.pi
        crossings = np.interp(levels, rel[win], tw)  # rel is monotone in a developed spin (checked below)
        n_avg = min(3, len(crossings) - 1)
        t_a, t_b = crossings[-1 - n_avg], crossings[-1]
        sel = (t >= t_a) & (t <= t_b)
        spin.update({"spin_developed": True, "spin_alpha_deg": float(np.mean(alpha[sel]) / DEG),
                     "spin_omega_star": float(np.mean(om_star[sel])),
                     "period_s": float((t_b - t_a) / n_avg),
                     "spin_yaw_rate_radps": float(np.mean(r[sel])), "spin_V_mps": float(np.mean(V[sel])),
                     "spin_beta_deg": float(np.mean(traj.column("beta")[sel]) / DEG),
                     "turns_averaged": int(n_avg),
                     "heading_monotone": bool(np.all(np.diff(rel[win]) > -0.05))})
    out.update(spin)
    rec = None
    Omega = np.abs(traj.column("Omega"))
    if t_anti is not None:
        below = (t >= t_anti) & (Omega < RECOVERY_RATE)
        for k in np.nonzero(below)[0]:
            hold = (t >= t[k]) & (t <= t[k] + RECOVERY_HOLD_S)
            if t[k] + RECOVERY_HOLD_S <= t[-1] and np.all(Omega[hold] < RECOVERY_RATE):
                rec = float(t[k] - t_anti)
                break
    out["recovery_time_s"] = rec
    out["recovered"] = rec is not None
    out["altitude_lost_m"] = float(h[0] - h[-1])
    out["altitude_lost_ft"] = float((h[0] - h[-1]) / FT)
    out["max_altitude_lost_m"] = float(h[0] - h.min())
    out["peak_speed_kt"] = float(V.max() / KT)
    out["peak_speed_time_s"] = float(t[int(np.argmax(V))])
    t_entry = float(t_first_event) if t_first_event is not None else 0.0
    t_entry_end = (t_stall if t_stall is not None else t_entry) + ENTRY_AFTER_STALL_S
    entry = (t >= t_entry) & (t <= t_entry_end)
    out["entry_window_s"] = [t_entry, float(t_entry_end)]
    out["entry_min_speed_kt"] = float(V[entry].min() / KT) if entry.any() else None
    out["max_alpha_deg"] = float(alpha.max() / DEG)
    out["min_gamma_deg"] = float(gamma.min() / DEG)
    out["final_gamma_deg"] = float(gamma[-1] / DEG)
    out["final_speed_kt"] = float(V[-1] / KT)
    dpsi = (psi[-1] - psi[0]) / DEG
    out["heading_change_deg"] = float((dpsi + 180.0) % 360.0 - 180.0)
    out["heading_change_unwrapped_deg"] = float(dpsi)
    out["max_nz_g"] = float(traj.column("nz").max())
    out["report"] = dict(REPORT_MANOEUVRE)
    out["report_source"] = "Hill & Martin (1990) section 6.2, figs 11-20 (REFERENCE section 6)"
    return out


__all__ = ["load_manoeuvre", "parse_manoeuvre", "run_manoeuvre", "summarise", "ManoeuvreProblem",
           "Event", "REPORT_MANOEUVRE", "stall_alpha_clmax"]
