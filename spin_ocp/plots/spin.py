"""Figures of the spin-mode analysis (report figures 7-9, continuation branches, the atlas).

matplotlib is imported inside the functions (``matplotlib.figure.Figure``, no pyplot), PNG output.
Every figure carries the data's provenance label (SYNTHETIC for the Wamira-like tables).
"""

from __future__ import annotations

import numpy as np

from ..units import rad2deg
from . import style

SYNTHETIC_LABEL = "SYNTHETIC tables (strip-theory model), not Wamira wind-tunnel data"


_HEAD_IN = 0.75  #: inches kept free at the top for the heading and the provenance label


def _fig(w=7.0, h=4.8):
    """A bare figure (``style.new_figure``) at the resolution of ``style.save``."""
    return style.new_figure(w, h)


def _finish(fig, path, heading, label):
    """Heading and provenance label (``style.title``) above the axes, then the PNG (``style.save``)."""
    style.title(fig, heading, label)
    fig.tight_layout()
    fig.subplots_adjust(top=1.0 - _HEAD_IN / fig.get_figheight())
    return style.save(fig, path)


def _balance_plot(x, curves, aero_key, req_key, aero_labels, xlabel, ylabel, heading, path, label):
    """Shared body of figures 7 and 8: per alpha the aerodynamic (solid) and required (dashed) moment."""
    fig = _fig()
    ax = fig.add_subplot()
    for i, a in enumerate(curves["alpha_deg"]):
        c = f"C{i}"
        ax.plot(x, curves[aero_key][i], color=c, label=aero_labels[i])
        ax.plot(x, curves[req_key][i], color=c, ls="--", label=f"required (-inertial), alpha {a:g} deg")
    ax.axhline(0, color="k", lw=0.5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    return _finish(fig, path, heading, label)


def plot_pitch_balance(curves, path, label=SYNTHETIC_LABEL, title=""):
    """Report figure 7: aerodynamic Cm and the inertial term over Omega* for several alpha (beta = 0)."""
    return _balance_plot(curves["omega_star"], curves, "Cm_aero", "Cm_required",
                         [f"aero, alpha {a:g} deg" for a in curves["alpha_deg"]],
                         "spin coefficient Omega* = Omega b / 2V", "pitching moment coefficient Cm",
                         title or "Pitching-moment balance (beta = 0): equilibrium where aero = required",
                         path, label)


def plot_roll_balance(curves, path, label=SYNTHETIC_LABEL, title=""):
    """Report figure 8: aerodynamic Cl and the inertial term over beta along the pitch curve."""
    return _balance_plot(rad2deg(np.asarray(curves["beta"])), curves, "Cl_aero", "Cl_required",
                         [f"aero, alpha {a:g} deg (Om* {om:.3f})"
                          for a, om in zip(curves["alpha_deg"], curves["omega_star"])],
                         "sideslip beta (deg)", "rolling moment coefficient Cl",
                         title or "Rolling-moment balance along the pitch-equilibrium curve", path, label)


def plot_yaw_balance(result, path, label=SYNTHETIC_LABEL, title=""):
    """Report figure 9: aerodynamic vs required yawing moment over alpha, intersections marked."""
    fig = _fig(7.0, 6.4)
    ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    a = rad2deg(result.alpha)
    ax.plot(a, result.Cn_aero, "C0", label="aerodynamic Cn")
    ax.plot(a, result.Cn_req, "C3--", label="inertial (required) Cn")
    for n, p in enumerate(result.points):
        st = p.stable_candidate
        ax.plot(rad2deg(p.alpha), p.yaw_slope * 0 + np.interp(p.alpha, result.alpha, result.Cn_req),
                "o", mfc="C2" if st else "none", mec="C2" if st else "C1", ms=8)
        ax.annotate(f"{rad2deg(p.alpha):.1f} deg\n{'stable cand.' if st else 'unstable'}",
                    (rad2deg(p.alpha), np.interp(p.alpha, result.alpha, result.Cn_req)),
                    textcoords="offset points", xytext=(4, 8 + 22 * (n % 2)), fontsize=7,
                    arrowprops={"arrowstyle": "-", "color": "0.6"})
    ax.set_ylabel("yawing moment coefficient Cn")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.plot(a, result.omega_star, "C0", label="Omega* (pitch)")
    ax2.set_ylabel("Omega*")
    ax3 = ax2.twinx()
    ax3.plot(a, rad2deg(result.beta), "C1", label="beta (roll)")
    ax3.set_ylabel("beta (deg)", color="C1")
    ax2.set_xlabel("angle of attack alpha (deg)")
    ax2.grid(alpha=0.3)
    return _finish(fig, path, title or "Yawing-moment balance along the pitch/roll curve (phase 1)", label)


def plot_branches(branches, path, label=SYNTHETIC_LABEL, title=""):
    """alpha and Omega* over the continuation parameter: stable solid, unstable dashed, markers."""
    fig = _fig(7.0, 6.4)
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    for n, br in enumerate(branches):
        mu = rad2deg(br.mu)
        for y, a in ((rad2deg(br.z[:, 1]), ax), (br.omega_star, ax2)):
            st = br.stable
            for i in range(len(mu) - 1):
                ls = "-" if (st[i] and st[i + 1]) else "--"
                a.plot(mu[i:i + 2], y[i:i + 2], color=f"C{n}", ls=ls, lw=1.6)
        for tp in br.turning_points:
            j = tp["index"]
            ax.plot(mu[j], rad2deg(br.z[j, 1]), "kv", ms=7)
        for b in br.bifurcations:
            mk = "s" if b["type"] == "Hopf" else "D"
            ax.plot(b[f"{br.param}_deg"], b["alpha_deg"], mk, color="C3", mfc="none", ms=8)
    ax.plot([], [], "k-", label="stable")
    ax.plot([], [], "k--", label="unstable")
    ax.plot([], [], "kv", label="turning point")
    ax.plot([], [], "s", color="C3", mfc="none", label="Hopf")
    ax.plot([], [], "D", color="C3", mfc="none", label="fold/branch (real eig.)")
    ax.legend(fontsize=7)
    ax.set_ylabel("alpha (deg)")
    ax2.set_ylabel("Omega*")
    p = branches[0].param if branches else "dr"
    ax2.set_xlabel({"dr": "rudder dr", "de": "elevator de", "da": "aileron da"}[p] + " (deg)")
    ax.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    return _finish(fig, path, title or "Steady spin branches (pseudo-arclength continuation)", label)


def plot_atlas(atlas, path, label=SYNTHETIC_LABEL, title=""):
    """Map over de x dr: colour = alpha of the flattest stable spin, text = number of modes (stable)."""
    n, ns, a = atlas.grids()
    fig = _fig(6.4, 5.0)
    ax = fig.add_subplot()
    de, dr = np.asarray(atlas.de_deg), np.asarray(atlas.dr_deg)
    im = ax.imshow(np.ma.masked_invalid(a), origin="lower", aspect="auto", cmap="viridis", vmin=10, vmax=80,
                   extent=None)
    ax.set_xticks(range(len(dr)), [f"{v:g}" for v in dr])
    ax.set_yticks(range(len(de)), [f"{v:g}" for v in de])
    for i in range(len(de)):
        for j in range(len(dr)):
            txt = f"{n[i, j]} ({ns[i, j]})" + ("" if np.isfinite(a[i, j]) else "\nno stable")
            ax.text(j, i, txt, ha="center", va="center", fontsize=8, color="w" if np.isfinite(a[i, j]) else "k")
    ax.set_xlabel("rudder dr (deg)")
    ax.set_ylabel("elevator de (deg)")
    fig.colorbar(im, ax=ax, label="alpha of flattest stable spin (deg)")
    return _finish(fig, path, title or f"Spin-mode atlas, da = {atlas.da_deg:g} deg: modes (stable)", label)
