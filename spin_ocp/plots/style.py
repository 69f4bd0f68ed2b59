"""Shared helpers of the manoeuvre figures (:mod:`.trajectory`, :mod:`.flightpath`).

Headless: bare :class:`matplotlib.figure.Figure` objects rendered with ``FigureCanvasAgg``; no
pyplot, no backend change. Matplotlib is imported only inside the functions.
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np

DPI = 110
EVENT_COLOUR = "0.35"
HIGHLIGHT = "#d62728"  #: the anti-spin instant (the report's black-outlined image)
RC = {"font.size": 11, "axes.titlesize": 11, "axes.labelsize": 11, "xtick.labelsize": 10,
      "ytick.labelsize": 10, "legend.fontsize": 9, "axes.grid": True, "grid.alpha": 0.3}

#: substrings (lower case) that identify the standard manoeuvre events in ``events`` keys
EVENT_KEYS = {
    "entry": ("pro-spin elevator", "elevator"),
    "stall": ("stall", "pro-spin rudder"),
    "anti": ("anti-spin", "antispin", "recovery"),
    "trim": ("to trim", "trim", "neutral"),
}


@contextlib.contextmanager
def rc():
    """Readable font sizes and light grids for the figures drawn inside the block."""
    import matplotlib

    with matplotlib.rc_context(RC):
        yield


def new_figure(width, height):
    """A bare Figure (not registered with pyplot)."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height))


def provenance(traj, label=None):
    """The label shown on every figure: ``label`` if given, else ``traj.label``, else
    ``traj.aircraft_label`` and ``traj.provenance`` (the fields of ``spin_ocp.simulate.Trajectory``)."""
    if label is None:
        label = getattr(traj, "label", "") or " - ".join(
            str(s) for s in (getattr(traj, "aircraft_label", ""), getattr(traj, "provenance", "")) if s)
    return str(label).strip() or "(no provenance label given)"


LABEL_GAP_IN = 0.26  #: inches from the top of the heading to the top of the provenance label


def title(fig, heading, label, y=0.995):
    """Figure heading, and the provenance label below it in smaller type (wrapped to the figure's
    width when it is longer)."""
    fig.suptitle(heading, fontsize=12, y=y, va="top")
    if label:
        fig.text(0.5, y - LABEL_GAP_IN / fig.get_figheight(), label, ha="center", va="top", fontsize=8,
                 color="0.3", wrap=True)


def caption(fig, text):
    if text:
        fig.text(0.5, 0.004, text, ha="center", va="bottom", fontsize=9, color="0.3", wrap=True)


def sorted_events(events):
    """[(name, time)] sorted by time; None or {} gives []."""
    return sorted(((str(k), float(v)) for k, v in (events or {}).items()), key=lambda kv: kv[1])


def find_event(events, kind):
    """Time of the first event whose name contains one of the substrings of ``EVENT_KEYS[kind]``."""
    for sub in EVENT_KEYS[kind]:
        for name, t in sorted_events(events):
            if sub in name.lower():
                return t
    return None


def event_lines(ax, events, labelled=False):
    """Vertical dashed lines at the event times; with ``labelled`` the names are written above
    the axes (use on the top panel of a column)."""
    lo, hi = ax.get_xlim()
    for k, (name, t) in enumerate(sorted_events(events)):
        ax.axvline(t, color=EVENT_COLOUR, ls="--", lw=1.0, zorder=1)
        if labelled and lo <= t <= hi:
            ax.annotate(name, xy=(t, 1.0), xycoords=("data", "axes fraction"), xytext=(2, 3 + 11 * (k % 2)),
                        textcoords="offset points", fontsize=8.5, color="0.2", rotation=0,
                        ha="left", va="bottom", annotation_clip=False)
    ax.set_xlim(lo, hi)


def break_wraps(angle_deg, jump=180.0):
    """Copy of an angle history with NaN where it wraps (no vertical lines across +-180)."""
    a = np.asarray(angle_deg, dtype=float).copy()
    if a.size > 1:
        a[1:][np.abs(np.diff(a)) > jump] = np.nan
    return a


def save(fig, path):
    """Render ``fig`` with Agg to the PNG ``path``; return it as a Path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI)
    fig.clear()
    return path
