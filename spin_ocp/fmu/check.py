"""Fly an FMU with FMPy and compare it with :class:`~spin_ocp.dynamics.SpinModel` integrated by CVODES.

FMPy (a client spin_ocp did not write) sets continuous inputs only at communication/output
points and holds them in between, so a time-varying schedule is given to both sides as the
same explicit staircase (:func:`held_schedule`): the schedule sampled every output interval.
Errors are the largest absolute differences over the run, SI/rad (angles reported in degrees).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..dynamics import CONTROL_NAMES, STATE_NAMES
from ..simulate import ControlSchedule, simulate
from ..units import DEG
from .provenance import FmuError

KINDS = {"cs": "CoSimulation", "me": "ModelExchange"}
EULER = ("phi", "theta", "psi")


@dataclass(frozen=True)
class Comparison:
    """One FMPy run against the reference: time, FMU and reference states (N, 13), Euler angles."""

    kind: str
    t: np.ndarray
    x_fmu: np.ndarray
    x_ref: np.ndarray
    euler_fmu: np.ndarray
    euler_ref: np.ndarray
    wall_time_s: float

    def errors(self) -> dict:
        """Largest differences: V (m/s), alpha/beta/Euler angles (deg), body rates (rad/s), position (m)."""
        d = np.abs(self.x_fmu - self.x_ref)
        de = np.abs(np.angle(np.exp(1j * (self.euler_fmu - self.euler_ref))))  # psi wraps at +-pi
        return {"V_mps": float(d[:, 0].max()), "alpha_beta_deg": float(d[:, 1:3].max() / DEG),
                "euler_deg": float(de.max() / DEG), "rates_radps": float(d[:, 3:6].max()),
                "quaternion": float(d[:, 6:10].max()), "position_m": float(d[:, 10:].max()),
                "wall_time_s": self.wall_time_s}


def held_schedule(aircraft, schedule, t_final, dt):
    """``schedule`` sampled every ``dt`` and held (steps at the samples): (ControlSchedule, FMPy input)."""
    tk = np.arange(1, int(math.floor(t_final / dt + 1e-9)) + 1) * dt
    u_prev = schedule.value(0.0)
    times, values = [0.0], [u_prev]
    for t in tk:
        u = schedule.value(t)
        if np.any(u != u_prev):
            times += [t, t]
            values += [u_prev, u]
            u_prev = u
    held = ControlSchedule.build(aircraft, times, values, rate_limits=False)
    sig = np.zeros(len(times), dtype=[("time", float)] + [(n, float) for n in CONTROL_NAMES])
    sig["time"] = times
    for j, n in enumerate(CONTROL_NAMES):
        sig[n] = np.asarray(values)[:, j]
    return held, sig


def compare(fmu_path, model, x0, schedule, kind="cs", t_final=10.0, dt=1 / 60, rtol=1e-10, rk4_step=None) -> Comparison:
    """Fly ``fmu_path`` with FMPy from ``x0`` under ``schedule`` (held every ``dt``, see the module
    notes) and integrate ``model`` under the same input; ``kind`` 'cs' or 'me' (FMPy's CVODE at
    ``rtol``). The reference is CVODES at rtol = atol = ``rtol``."""
    import time

    try:
        import fmpy
    except ImportError:
        raise FmuError("checking an FMU needs FMPy: pip install fmpy") from None
    if kind not in KINDS:
        raise FmuError(f"unknown FMU kind {kind!r} to check; choose 'cs' or 'me'")
    held, sig = held_schedule(model.aircraft, schedule, t_final, dt)
    ref = simulate(model, x0, held, t_final, dt_out=dt, rtol=rtol, atol=rtol)
    start = {f"x0_{n}": float(v) for n, v in zip(STATE_NAMES, x0)}
    start.update({n: float(v) for n, v in zip(CONTROL_NAMES, schedule.value(0.0))})
    if rk4_step is not None:
        start["rk4_step"] = float(rk4_step)
    opts = {"relative_tolerance": rtol, "record_events": False} if kind == "me" else {}
    t0 = time.perf_counter()
    res = fmpy.simulate_fmu(str(fmu_path), fmi_type=KINDS[kind], stop_time=t_final, output_interval=dt,
                            start_values=start, output=list(STATE_NAMES) + list(EULER), input=sig, **opts)
    wall = time.perf_counter() - t0
    if res["time"].shape != ref.t.shape or np.abs(res["time"] - ref.t).max() > 1e-9:
        raise FmuError(f"FMPy returned {res['time'].size} output points, the reference {ref.t.size}; "
                       "choose t_final as a multiple of dt")
    return Comparison(kind, ref.t, np.column_stack([res[n] for n in STATE_NAMES]), ref.x,
                      np.column_stack([res[n] for n in EULER]), np.column_stack([ref.column(n) for n in EULER]),
                      wall)


def plot_comparison(comparisons, path, label="", t_mark=None, fmi_version="2"):
    """Time histories (V, alpha, r, theta) of FMU runs and SpinModel, and their differences; PNG."""
    from ..plots.style import new_figure, rc

    base = comparisons[0]
    rows = (("V", 0, 1.0, "V (m/s)"), ("alpha", 1, 1 / DEG, "alpha (deg)"), ("r", 5, 1.0, "r (rad/s)"))
    with rc():
        fig = new_figure(11, 7.5)
        axes = fig.subplots(len(rows), 2, sharex=True)
        for i, (name, j, fac, ylabel) in enumerate(rows):
            ax, ax_d = axes[i]
            ax.plot(base.t, base.x_ref[:, j] * fac, color="k", lw=2.5, label="SpinModel (CasADi CVODES)")
            for c, style in zip(comparisons, ("--", ":")):
                ax.plot(c.t, c.x_fmu[:, j] * fac, style, lw=1.5, label=f"FMU via FMPy ({KINDS[c.kind]})")
                ax_d.plot(c.t, (c.x_fmu[:, j] - c.x_ref[:, j]) * fac, style, lw=1.2, label=KINDS[c.kind])
            ax.set_ylabel(ylabel)
            ax_d.set_ylabel(f"FMU - SpinModel {ylabel.split(' ', 1)[1]}")
            if t_mark is not None:
                for a in (ax, ax_d):
                    a.axvline(t_mark, color="0.4", lw=0.8, ls="-.")
            ax_d.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        axes[0, 0].legend(loc="best")
        axes[0, 1].legend(loc="best")
        for ax in axes[-1]:
            ax.set_xlabel("t (s)")
        fig.suptitle(f"FMU (FMI {fmi_version}.0) flown by FMPy vs SpinModel" + (f"\n{label}" if label else ""))
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    return path


def spin_start(model, u, altitude_m):
    """The stable spin mode with the largest alpha at controls ``u`` (the Table-1 spin for the
    report's controls), as (x0, u); FmuError if there is no stable mode."""
    from ..spin.modes import find_spin_modes

    u = np.append(np.asarray(u, float).ravel()[:3], 0.0)
    modes = [m for m in find_spin_modes(model, u, altitude_m) if m.stable]
    if not modes:
        raise FmuError(f"no stable spin mode at de, dr, da = {np.round(u[:3] / DEG, 3).tolist()} deg, "
                       f"{altitude_m:g} m to check the FMU from; choose other controls")
    return max(modes, key=lambda m: m.alpha).x, u


#: s: the recovery case centres rudder and elevator this long after the anti-spin rudder (the report
#: returns the controls to trim 3.5 s after it; held full rudder and full up elevator would, once the
#: spin stops, yaw the aircraft into a tumble where the two integrations' last bits grow without bound)
CENTRE_AFTER_S = 3.5


def recovery_schedule(aircraft, u, t_anti=1.0):
    """From the spin at ``u``: anti-spin rudder (dr to -dr at its rate limit) at ``t_anti``, then
    rudder and elevator centred :data:`CENTRE_AFTER_S` later."""
    return ControlSchedule.from_events(aircraft, u, [(t_anti, {"dr": -u[1]}),
                                                     (t_anti + CENTRE_AFTER_S, {"dr": 0.0, "de": 0.0})])


def check_fmu(fmu_path, aircraft, u, altitude_m, kinds=("cs", "me"), t_final=10.0, dt=1 / 60, t_anti=1.0):
    """Fly the spin at ``u`` held for ``t_final`` and the recovery of :func:`recovery_schedule`
    through the FMU, each ``kind``; returns {case: {kind: Comparison}}."""
    from ..dynamics import SpinModel

    model = SpinModel(aircraft)
    x0, u = spin_start(model, u, altitude_m)
    cases = {"spin": ControlSchedule.build(aircraft, [0.0], [u]),
             "anti_spin_rudder": recovery_schedule(aircraft, u, t_anti)}
    return {case: {k: compare(fmu_path, model, x0, sched, k, t_final, dt) for k in kinds}
            for case, sched in cases.items()}
