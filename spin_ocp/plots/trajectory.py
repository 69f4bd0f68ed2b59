"""Time histories of a manoeuvre, after the report's figures 11-16 (section 6.2).

``plot_manoeuvre(traj, out_dir, label=None, events=None)`` writes, into ``out_dir``:

- ``manoeuvre_a_controls.png`` (fig. 11): de, dr, da (deg) and thrust;
- ``manoeuvre_b_speed_alpha_gamma.png`` (fig. 12): V (kt), alpha, gamma (deg);
- ``manoeuvre_c_beta_spin_euler.png`` (fig. 13): beta, Omega* and the Euler angles phi, theta, psi;
- ``manoeuvre_d_rates_nz.png`` (fig. 14): p, q, r total (solid) and rotary part (dashed), nz;
- ``manoeuvre_e_position.png`` (fig. 15): altitude, north, east against time and the ground track;
- ``manoeuvre_f_trajectory.png`` (fig. 16): altitude against north and against horizontal distance;

then the 3-D flight path figures of :func:`spin_ocp.plots.flightpath.plot_flightpath_3d`, and
returns all the paths. ``traj`` has ``t`` (N,), ``x`` (N, 13), ``u`` (N, 4), ``y`` (N, outputs) in
SI/rad (``spin_ocp.dynamics`` layouts) and ``label``; ``events`` maps names to times [s] and is
drawn as dashed vertical lines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..dynamics import IU, IX, IY
from ..units import DEG, FT, KT
from . import style
from .flightpath import plot_flightpath_3d

FIGURE_NAMES = (
    "manoeuvre_a_controls.png",
    "manoeuvre_b_speed_alpha_gamma.png",
    "manoeuvre_c_beta_spin_euler.png",
    "manoeuvre_d_rates_nz.png",
    "manoeuvre_e_position.png",
    "manoeuvre_f_trajectory.png",
)


def _column(fig, traj, rows, heading, label, events, height_ratios=None, min_span=None):
    """Stacked time-history panels sharing the time axis.

    ``rows``: list of (ylabel, [(values, kwargs), ...]) per panel; ``min_span``: smallest y range
    shown (so that a constant control does not fill its panel with round-off).
    """
    axes = fig.subplots(len(rows), 1, sharex=True, squeeze=False,
                        gridspec_kw={"height_ratios": height_ratios} if height_ratios else None)[:, 0]
    t = np.asarray(traj.t)
    for ax, (ylabel, lines) in zip(axes, rows):
        for values, kw in lines:
            ax.plot(t, values, **{"lw": 1.5, **kw})
        ax.set_ylabel(ylabel)
        ax.set_xlim(t[0], t[-1])
        if min_span:
            data = np.concatenate([np.ravel(v) for v, _ in lines])
            data = data[np.isfinite(data)]
            if data.size and np.ptp(data) < min_span:
                mid = 0.5 * (data.max() + data.min())
                ax.set_ylim(mid - 0.6 * min_span, mid + 0.6 * min_span)
        if any("label" in kw for _, kw in lines):
            ax.legend(loc="best", ncol=3, framealpha=0.85)
    for k, ax in enumerate(axes):
        style.event_lines(ax, events, labelled=(k == 0))
    axes[-1].set_xlabel("time (s)")
    fig.align_ylabels(axes)
    style.title(fig, heading, label)
    return axes


def plot_manoeuvre(traj, out_dir, label=None, events=None) -> list[Path]:
    """Draw figures 11-16 and the 3-D flight path figures 17-20; return the PNG paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    label = style.provenance(traj, label)
    t = np.asarray(traj.t, dtype=float)
    x, u, y = np.asarray(traj.x), np.asarray(traj.u), np.asarray(traj.y)
    X = lambda n: x[:, IX[n]]  # noqa: E731
    Y = lambda n: y[:, IY[n]]  # noqa: E731
    paths = []

    with style.rc():
        # (a) controls, figure 11
        fig = style.new_figure(11.0, 8.5)
        _column(fig, traj, [
            ("de (deg)", [(u[:, IU["de"]] / DEG, {"color": "C0"})]),
            ("dr (deg)", [(u[:, IU["dr"]] / DEG, {"color": "C1"})]),
            ("da (deg)", [(u[:, IU["da"]] / DEG, {"color": "C2"})]),
            ("thrust (kN)", [(u[:, IU["thrust"]] / 1000.0, {"color": "C3"})]),
        ], "Manoeuvre control inputs: elevator de, rudder dr, aileron da, thrust (report fig. 11)", label, events,
            height_ratios=(1, 1, 1, 0.7), min_span=2.0)
        _layout(fig, 0.0)
        paths.append(style.save(fig, out / FIGURE_NAMES[0]))

        # (b) V, alpha, gamma, figure 12
        fig = style.new_figure(11.0, 8.0)
        _column(fig, traj, [
            ("V (kt)", [(X("V") / KT, {"color": "C0"})]),
            ("alpha (deg)", [(X("alpha") / DEG, {"color": "C1"})]),
            ("gamma (deg)", [(Y("gamma") / DEG, {"color": "C2"})]),
        ], "Manoeuvre time histories: speed, incidence, flight path (report fig. 12)", label, events)
        _layout(fig, 0.0)
        paths.append(style.save(fig, out / FIGURE_NAMES[1]))

        # (c) beta, Omega*, Euler angles, figure 13
        fig = style.new_figure(11.0, 9.5)
        _column(fig, traj, [
            ("beta (deg)", [(X("beta") / DEG, {"color": "C0"})]),
            ("Omega* = Omega b/2V", [(Y("omega_star"), {"color": "C1"})]),
            ("phi (deg)", [(style.break_wraps(Y("phi") / DEG), {"color": "C2"})]),
            ("theta (deg)", [(Y("theta") / DEG, {"color": "C3"})]),
            ("psi (deg)", [(style.break_wraps(Y("psi") / DEG), {"color": "C4"})]),
        ], "Manoeuvre time histories: sideslip, spin rate, attitude (report fig. 13)", label, events)
        _layout(fig, 0.0)
        paths.append(style.save(fig, out / FIGURE_NAMES[2]))

        # (d) p, q, r total and rotary, nz, figure 14
        fig = style.new_figure(11.0, 9.0)
        rows = []
        for n, c in (("p", "C0"), ("q", "C1"), ("r", "C2")):
            rows.append((f"{n} (rad/s)", [(X(n), {"color": c, "label": f"{n} total"}),
                                         (Y(f"{n}_rot"), {"color": c, "ls": "--", "lw": 1.3,
                                                          "label": f"{n} rotary (about flight path)"})]))
        rows.append(("nz (g)", [(Y("nz"), {"color": "C3"})]))
        _column(fig, traj, rows, "Manoeuvre time histories: body rates and normal load factor (report fig. 14)",
                label, events)
        style.caption(fig, "solid: total body rates; dashed: rotary part Omega x_w (rotation about the "
                           "flight path); the difference is the disturbance rate (report section 5)")
        _layout(fig, 0.025)
        paths.append(style.save(fig, out / FIGURE_NAMES[3]))

        # (e) position against time and ground track, figure 15
        north, east, alt = X("north") / FT, X("east") / FT, X("altitude") / FT
        fig = style.new_figure(13.0, 8.0)
        gs = fig.add_gridspec(3, 2, width_ratios=(1.6, 1.0))
        ax0 = fig.add_subplot(gs[0, 0])
        axes = [ax0, fig.add_subplot(gs[1, 0], sharex=ax0), fig.add_subplot(gs[2, 0], sharex=ax0)]
        for ax, v, name, c in zip(axes, (alt, north, east), ("altitude (ft)", "north (ft)", "east (ft)"),
                                  ("C0", "C1", "C2")):
            ax.plot(t, v, color=c, lw=1.5)
            ax.set_ylabel(name)
            ax.set_xlim(t[0], t[-1])
        for k, ax in enumerate(axes):
            style.event_lines(ax, events, labelled=(k == 0))
            if k < 2:
                ax.tick_params(labelbottom=False)
        axes[-1].set_xlabel("time (s)")
        axg = fig.add_subplot(gs[:, 1])
        _ground_track(axg, t, north, east, events)
        style.title(fig, "Aircraft position (report fig. 15)", label)
        _layout(fig, 0.0)
        paths.append(style.save(fig, out / FIGURE_NAMES[4]))

        # (f) trajectory, figure 16
        fig = style.new_figure(13.0, 6.2)
        a1, a2 = fig.subplots(1, 2)
        a1.plot(north, alt, color="C0", lw=1.5)
        a1.set_xlabel("north (ft)")
        a1.set_ylabel("altitude (ft)")
        a1.set_title("altitude against displacement north")
        horiz = np.hypot(north - north[0], east - east[0])
        a2.plot(horiz, alt, color="C1", lw=1.5)
        a2.set_xlabel("horizontal distance from the start (ft)")
        a2.set_ylabel("altitude (ft)")
        a2.set_title("altitude against horizontal distance")
        for ax, h in ((a1, north), (a2, horiz)):
            _mark_events(ax, t, h, alt, events)
            ax.plot(h[0], alt[0], "o", color="k", ms=6)
            ax.annotate("start", (h[0], alt[0]), xytext=(6, 4), textcoords="offset points", fontsize=9)
            ax.set_aspect("equal", adjustable="datalim")
        style.title(fig, "Manoeuvre trajectory (report fig. 16), equal scales", label)
        _layout(fig, 0.0, head_in=0.95)
        paths.append(style.save(fig, out / FIGURE_NAMES[5]))

    paths += plot_flightpath_3d(traj, out, label=label, events=events)
    return paths


def _layout(fig, bottom=0.0, head_in=1.15):
    """tight_layout below a fixed band of ``head_in`` inches for the heading and event names."""
    fig.tight_layout(rect=(0, bottom, 1, 1))
    fig.subplots_adjust(top=1.0 - head_in / fig.get_figheight())


def _mark_events(ax, t, h, v, events):
    """Event markers (numbered dots, names in the legend) on a path plotted against h, v."""
    for k, (name, te) in enumerate(style.sorted_events(events)):
        if not t[0] <= te <= t[-1]:
            continue
        i = int(np.argmin(np.abs(t - te)))
        ax.plot(h[i], v[i], "o", ms=7, mfc="none", mew=1.6, color=f"C{(k + 3) % 10}",
                label=f"{name} (t = {te:g} s)")
    if events:
        ax.legend(loc="best", framealpha=0.85)


def _ground_track(ax, t, north, east, events):
    ax.plot(east, north, color="C2", lw=1.3)
    ax.plot(east[0], north[0], "o", color="k", ms=6)
    ax.annotate("start", (east[0], north[0]), xytext=(6, 4), textcoords="offset points", fontsize=9)
    _mark_events(ax, t, east, north, events)
    ax.set_xlabel("east (ft)")
    ax.set_ylabel("north (ft)")
    ax.set_title("ground track (equal scales)")
    ax.set_aspect("equal", adjustable="datalim")
