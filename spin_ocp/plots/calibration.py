"""Figure of a calibration search: ``calibration_history.png``, the objective of every evaluation
and the best so far (log scale), with the per-target violations of the best set as bars."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import style


def plot_history(objectives, targets, path, label=""):
    """``objectives``: per-evaluation objective values in order; ``targets``: {name: violation} of
    the best set. Writes ``path`` (PNG) and returns it."""
    obj = np.asarray(objectives, float)
    with style.rc():
        fig = style.new_figure(11, 4.5)
        ax1, ax2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        k = np.arange(obj.size)
        ax1.semilogy(k, obj, ".", color="0.6", label="evaluation")
        ax1.semilogy(k, np.minimum.accumulate(obj), "-", color=style.HIGHLIGHT, label="best so far")
        ax1.set_xlabel("evaluation")
        ax1.set_ylabel("objective (sum of squared band violations)")
        ax1.legend()
        names = [n for n, v in targets.items() if v > 0]
        vals = [targets[n] for n in names]
        ax2.barh(np.arange(len(names)), vals, color="0.4")
        ax2.set_yticks(np.arange(len(names)), names, fontsize=7)
        ax2.invert_yaxis()
        ax2.set_xlabel("violation of the best set (band widths)")
        ax2.set_title(f"{len(targets) - len(names)} of {len(targets)} targets met")
        fig.suptitle("calibration search" + (f" - {label}" if label else ""))
        fig.tight_layout()
        return style.save(fig, Path(path))
