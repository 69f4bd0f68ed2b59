"""Figure of the robust-recovery validation: control schedules and the altitude lost over fresh draws."""

from __future__ import annotations

import numpy as np

from ..units import rad2deg
from .style import new_figure, save

COLOURS = {"nominal_optimum": "C0", "robust_optimum": "C3", "standard": "0.4"}


def plot_robust_validation(schedules, validation, path, label):
    """Left: elevator and rudder of the open-loop schedules; right: empirical CDF of altitude lost."""
    fig = new_figure(13, 4.6)
    ax1, ax2, ax3 = fig.subplots(1, 3)
    for name, (t, u) in schedules.items():
        u = np.asarray(u)
        ax1.plot(t, rad2deg(u[:, 0]), color=COLOURS.get(name), label=name.replace("_", " "))
        ax2.plot(t, rad2deg(u[:, 1]), color=COLOURS.get(name))
    ax1.set(xlabel="time (s)", ylabel="elevator de (deg)", title="schedules: elevator")
    ax2.set(xlabel="time (s)", ylabel="rudder dr (deg)", title="schedules: rudder")
    ax1.legend(fontsize=8)
    rows = [r for r in validation["rows"] if r is not None]
    for name, st in validation["stats"].items():
        lost = np.sort([r[name][1] for r in rows if r[name][0]])
        if lost.size:
            p95 = st["altitude_lost_p95_all_m"]
            p95 = f", p95 {p95:.0f} m" if p95 is not None and np.isfinite(p95) else ""
            departed = f", {st['departed']} departed" if st.get("departed") else ""
            ax3.step(lost, np.arange(1, lost.size + 1) / len(rows), where="post", color=COLOURS.get(name),
                     label=f"{name.replace('_', ' ')}: {100 * st['recovered_fraction']:.0f} % recovered{departed}{p95}")
    ax3.axhline(0.95, color="k", lw=0.8, ls=":")
    ax3.set(xlabel="altitude lost (m)", ylabel="fraction of draws recovered within",
            title=f"{len(rows)} fresh table draws")
    ax3.legend(fontsize=7, loc="lower right")
    fig.suptitle(f"Robust spin recovery re-simulated on perturbed tables\n{label}", fontsize=10)
    fig.tight_layout()
    return save(fig, path)
