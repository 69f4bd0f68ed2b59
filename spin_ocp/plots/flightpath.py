"""3-D flight path with oriented aircraft images, after the report's figures 17-20.

``plot_flightpath_3d(traj, out_dir, label=None, events=None, every_s=2.5)`` writes

- ``flightpath_3d_full.png`` (fig. 17): the whole manoeuvre, an aircraft image every ``every_s``;
- ``flightpath_3d_entry.png`` (fig. 18): stall and the first turns;
- ``flightpath_3d_spin.png`` (fig. 19): a few turns of the developed spin;
- ``flightpath_3d_recovery.png`` (fig. 20): anti-spin rudder to the pull-out;

and returns their paths. The zoomed windows come from ``events`` (names containing "stall",
"anti-spin", "trim"; see :data:`spin_ocp.plots.style.EVENT_KEYS`) or, without them, from fixed
fractions of the time span. The image at the anti-spin instant is drawn in red (the report's
black-outlined image), so the recovery time can be read off.

The plot axes are east, north, altitude (a right-handed frame, so the images are not mirrored);
the images are a simple polygon aircraft (fuselage profile, wing with dihedral, tailplane, fin,
red port / green starboard wing tips) scaled up a few times so they are visible, rotated from body
to NED axes by the attitude quaternion (:func:`aircraft_geometry`). Every axis has the same scale.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..dynamics import IX, IY
from ..frames import dcm_body_from_ned
from ..units import DEG, FT
from . import style

SPAN_M = 11.0  #: AAC A-10 Wamira public span, for the image proportions only
LENGTH_M = 10.3  #: public length
FIGURE_NAMES = ("flightpath_3d_full.png", "flightpath_3d_entry.png", "flightpath_3d_spin.png",
                "flightpath_3d_recovery.png")
PARTS = ("fuselage", "wing", "tailplane", "fin")


def aircraft_body_outline(span=SPAN_M, length=LENGTH_M):
    """Polygons (k, 3) of a simple low-wing trainer in body axes (x forward, y starboard,
    z down), metres, origin near the centre of gravity; plus marker points."""
    L, s = length, span / 2
    dih = np.tan(6 * DEG)
    zw = 0.035 * L  # low wing
    wing = np.array([[0.13 * L, 0, zw], [0.05 * L, s, zw - s * dih], [-0.05 * L, s, zw - s * dih],
                     [-0.12 * L, 0, zw], [-0.05 * L, -s, zw - s * dih], [0.05 * L, -s, zw - s * dih]])
    st = 0.19 * span
    tail = np.array([[-0.43 * L, 0, -0.01 * L], [-0.50 * L, st, -0.01 * L], [-0.57 * L, st, -0.01 * L],
                     [-0.57 * L, -st, -0.01 * L], [-0.50 * L, -st, -0.01 * L]])
    fin = np.array([[-0.40 * L, 0, -0.04 * L], [-0.52 * L, 0, -0.20 * L], [-0.585 * L, 0, -0.20 * L],
                    [-0.57 * L, 0, -0.02 * L]])
    fuselage = np.array([[0.43 * L, 0, 0.0], [0.30 * L, 0, -0.06 * L], [0.12 * L, 0, -0.10 * L],
                         [-0.05 * L, 0, -0.07 * L], [-0.57 * L, 0, -0.03 * L], [-0.57 * L, 0, 0.0],
                         [-0.05 * L, 0, 0.05 * L], [0.30 * L, 0, 0.05 * L]])
    points = {"nose": np.array([0.43 * L, 0, 0.0]), "tail": np.array([-0.57 * L, 0, 0.0]),
              "port_tip": (wing[4] + wing[5]) / 2, "starboard_tip": (wing[1] + wing[2]) / 2,
              "fin_top": fin[1]}
    return {"fuselage": fuselage, "wing": wing, "tailplane": tail, "fin": fin}, points


def ned_from_body(quat):
    """C_NB = C_BN^T (3x3) for a quaternion (q0..q3, scalar first, NED -> body), normalised."""
    q = np.asarray(quat, dtype=float)
    q = q / np.linalg.norm(q)
    return np.array(dcm_body_from_ned(*q), dtype=float).T


def aircraft_geometry(quat, position_ned=(0.0, 0.0, 0.0), scale=1.0, span=SPAN_M, length=LENGTH_M):
    """The aircraft image placed at ``position_ned`` [m] with attitude ``quat``, ``scale`` times
    life size: dict of part name -> (k, 3) NED points (north, east, down), and the marker points
    ("nose", "tail", "port_tip", "starboard_tip", "fin_top") as (3,) NED points."""
    C = ned_from_body(quat)
    pos = np.asarray(position_ned, dtype=float)
    polys, points = aircraft_body_outline(span, length)
    place = lambda pb: pos + scale * (np.atleast_2d(pb) @ C.T)  # noqa: E731
    out = {k: place(v) for k, v in polys.items()}
    out.update({k: place(v)[0] for k, v in points.items()})
    return out


def _plot_coords(ned):
    """NED [m] -> plot coordinates (east, north, altitude) [ft]."""
    ned = np.atleast_2d(ned)
    return np.column_stack([ned[:, 1], ned[:, 0], -ned[:, 2]]) / FT


def _windows(t, events, gamma):
    """(name, heading, t0, t1, every factor) of the four views."""
    t_a, t_b = float(t[0]), float(t[-1])
    span = t_b - t_a
    entry, stall = style.find_event(events, "entry"), style.find_event(events, "stall")
    anti, trim = style.find_event(events, "anti"), style.find_event(events, "trim")
    start = entry if entry is not None else stall
    if start is not None:
        e0 = start - 1.5
        e1 = (stall if stall is not None else start) + 9.0
    else:
        e0, e1 = t_a + 0.05 * span, t_a + 0.25 * span
    if anti is not None:
        s0, s1 = anti - 11.0, anti - 0.5
        r0 = anti - 1.0
        after = trim if trim is not None else anti + 3.0
        idx = np.nonzero((t > after + 1.0) & (gamma > -5 * DEG))[0]
        r1 = float(t[idx[0]]) + 2.0 if idx.size else t_b
        r1 = max(r1, anti + 8.0)
    else:
        s0, s1 = t_a + 0.45 * span, t_a + 0.6 * span
        r0, r1 = t_a + 0.62 * span, t_b
    if stall is not None:
        s0 = max(s0, stall + 6.0) if s1 - max(s0, stall + 6.0) > 4.0 else s0

    def clip(a, b):
        return max(t_a, a), min(t_b, b)

    return [
        ("full", "3-D flight path of the manoeuvre (report fig. 17)", t_a, t_b, 1.0),
        ("entry", "Spin entry: stall and first turns (report fig. 18)", *clip(e0, e1), 0.5),
        ("spin", "Steady spin (report fig. 19)", *clip(s0, s1), 0.4),
        ("recovery", "Spin recovery: anti-spin rudder to pull-out (report fig. 20)", *clip(r0, r1), 0.5),
    ]


def _image_indices(t, t0, t1, every, t_anti):
    times = list(np.arange(t0, t1 + 1e-9, every))
    idx = {int(np.argmin(np.abs(t - s))) for s in times}
    if t_anti is not None and t0 - 1e-9 <= t_anti <= t1 + 1e-9:
        ia = int(np.argmin(np.abs(t - t_anti)))
        idx = {i for i in idx if abs(t[i] - t[ia]) > 0.3 * every} | {ia}
    else:
        ia = None
    return sorted(idx), ia


def _box(pts, margin):
    """Limits with every axis at the same scale; thin directions padded to >= 1/3 of the largest."""
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    rng = hi - lo
    want = np.maximum(rng, rng.max() / 3.0)
    mid = (lo + hi) / 2
    return mid - want / 2, mid + want / 2


def _draw_aircraft(ax, geo, highlight):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces = [_plot_coords(geo[p]) for p in PARTS]
    if highlight:
        fc = [(1.0, 0.55, 0.55, 0.95), (1.0, 0.35, 0.35, 0.95), (1.0, 0.35, 0.35, 0.95), (0.85, 0.1, 0.1, 0.95)]
        ec, lw = style.HIGHLIGHT, 2.0
    else:
        fc = [(0.55, 0.55, 0.6, 0.95), (0.70, 0.80, 0.95, 0.95), (0.70, 0.80, 0.95, 0.95), (0.25, 0.35, 0.6, 0.95)]
        ec, lw = "k", 0.6
    ax.add_collection3d(Poly3DCollection(faces, facecolors=fc, edgecolors=ec, linewidths=lw))
    for key, colour in (("port_tip", "red"), ("starboard_tip", "green")):
        p = _plot_coords(geo[key])[0]
        ax.scatter(*p, color=colour, s=10, depthshade=False)


def _view(traj, t, pos_ft, quat, name, heading, t0, t1, every, label, events, out, span, length):
    from matplotlib.lines import Line2D

    t_anti = style.find_event(events, "anti")
    sel = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
    pts = pos_ft[sel]
    idx, ia = _image_indices(t, t0, t1, every, t_anti)
    extent = float(np.ptp(pts, axis=0).max()) or 1.0
    if len(idx) > 1:
        d = np.median(np.linalg.norm(np.diff(pos_ft[idx], axis=0), axis=1))
    else:
        d = extent
    size_ft = float(np.clip(1.0 * d, 0.05 * extent, 0.14 * extent))  # image length on the plot
    scale = max(1.0, size_ft / (max(span, length) / FT))
    lo, hi = _box(pts, 0.6 * size_ft)

    fig = style.new_figure(13.0, 10.0)
    ax = fig.add_axes((0.0, 0.07, 0.72, 0.83), projection="3d", computed_zorder=False)
    ax.plot(pts[:, 0], pts[:, 1], np.full(len(pts), lo[2]), color="0.7", lw=1.0, zorder=0)
    ax.plot(*pts.T, color="#1f3b73", lw=1.1, zorder=1)
    ned_m = np.column_stack([pos_ft[:, 1], pos_ft[:, 0], -pos_ft[:, 2]]) * FT
    for i in sorted(idx, key=lambda k: k == ia):  # the highlighted image last, on top
        geo = aircraft_geometry(quat[i], ned_m[i], scale, span, length)
        _draw_aircraft(ax, geo, highlight=(i == ia))
        if name != "full" or i == ia or abs(t[i] / 10.0 - round(t[i] / 10.0)) < 0.5 * every / 10.0:
            off = 0.45 * size_ft
            ax.text(pos_ft[i, 0] + off, pos_ft[i, 1] + off, pos_ft[i, 2], f"{t[i]:.1f} s", fontsize=8,
                    color=style.HIGHLIGHT if i == ia else "0.25", zorder=5)
    handles = [Line2D([], [], color="#1f3b73", lw=1.1, label="flight path"),
               Line2D([], [], color="0.7", lw=1.0, label="ground track (projected)"),
               Line2D([], [], marker="s", ls="none", color=(0.70, 0.80, 0.95), mec="k",
                      label=f"aircraft image every {every:g} s ({scale:.0f}x life size)"),
               Line2D([], [], marker="o", ls="none", color="red", ms=4, label="port wing tip"),
               Line2D([], [], marker="o", ls="none", color="green", ms=4, label="starboard wing tip")]
    if ia is not None:
        handles.append(Line2D([], [], marker="s", ls="none", color=(1.0, 0.45, 0.45), mec=style.HIGHLIGHT,
                              label=f"anti-spin rudder applied (t = {t[ia]:.1f} s)"))
    for k, (ename, te) in enumerate(style.sorted_events(events)):
        if t0 - 1e-9 <= te <= t1 + 1e-9:
            i = int(np.argmin(np.abs(t - te)))
            c = f"C{(k + 3) % 10}"
            ax.scatter(*pos_ft[i], s=40, facecolors="none", edgecolors=c, linewidths=1.6, depthshade=False,
                       zorder=6)
            handles.append(Line2D([], [], marker="o", ls="none", mfc="none", mec=c, mew=1.6,
                                  label=f"{ename} (t = {te:g} s)"))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.0)
    ax.set_xlabel("east (ft)", labelpad=8)
    ax.set_ylabel("north (ft)", labelpad=8)
    ax.set_zlabel("altitude (ft)", labelpad=14)
    ax.view_init(elev=18, azim=-55)
    fig.legend(handles=handles, loc="center left", fontsize=9.5, frameon=False, bbox_to_anchor=(0.71, 0.5))
    style.title(fig, f"{heading},  t = {t0:.1f} to {t1:.1f} s", label)
    fig.text(0.72, 0.30, "Same scale on every axis.\nAircraft images enlarged, oriented by the\n"
             "attitude quaternion (body to NED axes).", fontsize=9, color="0.3", va="top")
    return style.save(fig, out / f"flightpath_3d_{name}.png")


def plot_flightpath_3d(traj, out_dir, label=None, events=None, every_s=2.5, span=SPAN_M,
                       length=LENGTH_M) -> list[Path]:
    """Draw the report's figures 17-20 into ``out_dir``; return the PNG paths."""
    if every_s <= 0:
        raise ValueError(f"every_s must be positive, got {every_s}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    label = style.provenance(traj, label)
    t = np.asarray(traj.t, dtype=float)
    x = np.asarray(traj.x, dtype=float)
    pos_ft = np.column_stack([x[:, IX["east"]], x[:, IX["north"]], x[:, IX["altitude"]]]) / FT
    quat = x[:, IX["q0"]:IX["q3"] + 1]
    gamma = np.asarray(traj.y)[:, IY["gamma"]]
    paths = []
    with style.rc():
        for name, heading, t0, t1, factor in _windows(t, events, gamma):
            if t1 <= t0:
                t0, t1 = float(t[0]), float(t[-1])
            paths.append(_view(traj, t, pos_ft, quat, name, heading, t0, t1, every_s * factor, label,
                               events, out, span, length))
    return paths
