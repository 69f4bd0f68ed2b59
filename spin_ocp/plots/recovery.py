"""Figures of an optimal spin recovery beside the conventional recoveries (headless PNG).

``plot_recovery(result, out_dir, label)`` writes

- ``recovery_controls_states.png``: de, dr, da and V, alpha, beta, yaw rate r, altitude, nz,
  gamma of the optimum (piecewise-linear controls at the nodes; states re-simulated adaptively
  when available) beside the standard recovery and the report's sequence;
- ``recovery_flightpath_3d.png``: 3-D flight paths (east, north, altitude) of the three.

Matplotlib is imported only inside the functions; bare ``Figure`` objects, no pyplot.
"""

from __future__ import annotations

from pathlib import Path


from ..dynamics import IX, IY
from ..units import DEG, FT

COLOURS = {"optimal": "#1f77b4", "standard": "#ff7f0e", "report": "#2ca02c"}
NAMES = {"optimal": "optimal (multiple shooting)", "standard": "standard recovery",
         "report": "report's sequence (sec. 6.2)"}


def _series(result):
    """[(key, t, x, u, y)] of the optimum and the baselines (time from the start of recovery)."""
    out = [("optimal", result.t, result.x, result.u, result.y)]
    for k, b in result.baselines.items():
        s = b.sim
        keep = s.t <= b.time_to_level_s + 0.5
        out.append((k, s.t[keep], s.x[keep], s.u[keep], s.y[keep]))
    return out


def plot_recovery(result, out_dir, label="") -> list:
    """Write the recovery figures into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [plot_controls_states(result, out / "recovery_controls_states.png", label),
            plot_flightpath(result, out / "recovery_flightpath_3d.png", label)]


def _heading(fig, result, label, what):
    s = result.summary()
    lost = f"altitude lost: optimal {s['altitude_lost_m']:.0f} m"
    for k in result.baselines:
        lost += f", {k} {s[f'baseline_{k}_altitude_lost_m']:.0f} m"
    if s.get("resimulation_ok") is False:
        lost += " (NOT TRUSTED: re-simulation mismatch above tolerance)"
    label = label or result.problem.aircraft.label
    fig.suptitle(f"{what}\n{label}\n{lost}", fontsize=10)


def plot_controls_states(result, path, label="") -> Path:
    """Controls (left column) and states (right column), optimum vs baselines."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 11))
    axs = fig.subplots(5, 2, sharex=True)
    panels_left = [("de [deg]", lambda x, u, y: u[:, 0] / DEG), ("dr [deg]", lambda x, u, y: u[:, 1] / DEG),
                   ("da [deg]", lambda x, u, y: u[:, 2] / DEG), ("load factor nz [g]", lambda x, u, y: y[:, IY["nz"]]),
                   ("flight-path angle gamma [deg]", lambda x, u, y: y[:, IY["gamma"]] / DEG)]
    panels_right = [("V [m/s]", lambda x, u, y: x[:, IX["V"]]), ("alpha [deg]", lambda x, u, y: x[:, IX["alpha"]] / DEG),
                    ("beta [deg]", lambda x, u, y: x[:, IX["beta"]] / DEG),
                    ("yaw rate r [rad/s]", lambda x, u, y: x[:, IX["r"]]),
                    ("altitude [ft]", lambda x, u, y: x[:, IX["altitude"]] / FT)]
    for col, panels in enumerate((panels_left, panels_right)):
        for row, (name, fn) in enumerate(panels):
            ax = axs[row, col]
            for key, t, x, u, y in _series(result):
                ax.plot(t, fn(x, u, y), color=COLOURS.get(key), lw=1.8 if key == "optimal" else 1.2,
                        marker="." if key == "optimal" else None, ms=3, label=NAMES.get(key, key))
            ax.set_ylabel(name, fontsize=9)
            ax.grid(True, alpha=0.3)
    pr = result.problem
    lim = pr.control_limits()
    for row, n in enumerate(("de", "dr", "da")):
        for v in lim[n]:
            axs[row, 0].axhline(v / DEG, color="0.5", ls=":", lw=0.8)
    n_min, n_max, _ = pr.envelope()
    axs[3, 0].axhline(n_max, color="0.5", ls=":", lw=0.8)
    axs[4, 0].axhline(pr.terminal.gamma_min / DEG, color="0.5", ls=":", lw=0.8)
    axs[1, 1].axhline(pr.terminal.alpha_max / DEG, color="0.5", ls=":", lw=0.8)
    for ax in axs[-1]:
        ax.set_xlabel("time from start of recovery [s]")
    axs[0, 0].legend(loc="best", fontsize=8)
    _heading(fig, result, label, "Optimal spin recovery vs conventional recoveries (same model, same spin)")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=100)
    return Path(path)


def plot_flightpath(result, path, label="") -> Path:
    """A simple 3-D line plot (east, north, altitude) of the optimal and baseline recoveries."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 7.5))
    ax = fig.add_subplot(projection="3d")
    for key, t, x, u, y in _series(result):
        e, n, h = x[:, IX["east"]] / FT, x[:, IX["north"]] / FT, x[:, IX["altitude"]] / FT
        ax.plot(e, n, h, color=COLOURS.get(key), lw=2 if key == "optimal" else 1.3, label=NAMES.get(key, key))
        ax.scatter([e[-1]], [n[-1]], [h[-1]], color=COLOURS.get(key), s=20)
    x0 = result.x[0]
    ax.scatter([x0[IX["east"]] / FT], [x0[IX["north"]] / FT], [x0[IX["altitude"]] / FT], color="k", s=25,
               label="spin (start)")
    ax.set_xlabel("east [ft]")
    ax.set_ylabel("north [ft]")
    ax.set_zlabel("altitude [ft]")
    ax.legend(loc="upper left", fontsize=8)
    _heading(fig, result, label, "3-D flight path of the recovery (dots: level flight reached)")
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.savefig(path, dpi=100)
    return Path(path)
