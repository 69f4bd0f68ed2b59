"""Figures of a calibration search: ``calibration_history.png``, the objective of every evaluation
and the best so far (log scale, linear near 0), with the per-target violations of the best set as
bars; and ``recovery_windows.png``, |Omega| through the recovery of the start and the best set, both
ways."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import style


OBJECTIVE_LINTHRESH = 1e-4  #: the history's objective axis is logarithmic above this, linear below


def plot_history(objectives, targets, path, label=""):
    """``objectives``: per-evaluation objective values in order; ``targets``: {name: violation} of
    the best set. Writes ``path`` (PNG) and returns it."""
    obj = np.asarray(objectives, float)
    with style.rc():
        fig = style.new_figure(11, 4.5)
        ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        k = np.arange(obj.size)
        ax1.plot(k, obj, ".", color="0.6", label="evaluation")
        ax1.plot(k, np.minimum.accumulate(obj), "-", color=style.HIGHLIGHT, label="best so far")
        # logarithmic, but linear below LINTHRESH: a set that meets every band scores exactly 0
        ax1.set_yscale("symlog", linthresh=OBJECTIVE_LINTHRESH)
        ax1.set_ylim(bottom=0.0)
        ax1.set_xlabel("evaluation")
        ax1.set_ylabel(f"objective (sum of squared band violations; linear below {OBJECTIVE_LINTHRESH:g})")
        ax1.legend()
        names = [n for n, v in targets.items() if v > 0]
        vals = [targets[n] for n in names]
        ax2.barh(np.arange(len(names)), vals, color="0.4")
        ax2.set_yticks(np.arange(len(names)), names, fontsize=7)
        ax2.invert_yaxis()
        ax2.set_xlabel("violation of the best set (band widths)")
        ax2.set_title(f"{len(targets) - len(names)} of {len(targets)} targets met")
        if not names:
            ax2.text(0.5, 0.5, "every target met", transform=ax2.transAxes, ha="center", va="center")
        fig.suptitle("calibration search" + (f" - {label}" if label else ""))
        fig.tight_layout()
        return style.save(fig, Path(path))


def plot_recovery_windows(histories, path, label=""):
    """``histories``: {set name: :func:`spin_ocp.synthetic.targets.recovery_histories` result}.
    One panel per direction: |Omega| from 1 s before the anti-spin rudder to 11 s after it, the
    recovery threshold and the band's time limit. Writes ``path`` (PNG) and returns it."""
    colours = ("0.45", style.HIGHLIGHT, "C0", "C2")
    with style.rc():
        fig = style.new_figure(11, 4.5)
        for i, direction in enumerate(("stbd", "port")):
            ax = fig.add_subplot(1, 2, i + 1)
            for (name, hist), colour in zip(histories.items(), colours):
                h = hist[direction]
                t_anti, q, rec = h["anti_spin_time_s"], h["recovery_quiet_Omega_radps"], h["recovery_time_s"]
                quiet = "none" if q is None else f"{q:.2f} rad/s"
                after = "not recovered" if rec is None else f"recovered after {rec:.2f} s"
                ax.plot(h["t_s"] - t_anti, h["Omega_abs_radps"], color=colour,
                        label=f"{name}: quiet-window rate {quiet}, {after}")
            h = next(iter(histories.values()))[direction]
            ax.axhline(h["recovery_Omega_threshold_radps"], color="k", lw=0.8, ls="--")
            ax.axvline(h["recovery_limit_s"], color="k", lw=0.8)
            ax.set_xlim(-1.0, 11.0)
            ax.set_xlabel("time after the anti-spin rudder (s)")
            ax.set_ylabel("|Omega| about the flight path (rad/s)")
            ax.set_title("starboard" if direction == "stbd" else "port (rudder signs swapped)")
            ax.legend(fontsize=7, loc="upper right")
        fig.suptitle("recovery: |Omega| below the dashed rate, held 1 s, by the solid line"
                     + (f" - {label}" if label else ""))
        fig.tight_layout()
        return style.save(fig, Path(path))
