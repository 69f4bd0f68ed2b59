"""Figures of the processed aerodynamic data base, after the report's figures 3, 4 and 7-9.

``plot_tables(database, out_dir, label)`` writes PNGs and returns their paths:

- ``base_de<..>_dr<..>.png``: each coefficient against Omega* for several alpha (one colour per
  alpha) and beta (line style), for a few control configurations including (-25, -25);
- ``beta_plus_measured_vs_mapped.png``: measured and spin-symmetry-mapped beta > 0 blocks of
  the all-zero configuration (needs ``database.notes["beta_positive_blocks"]``, which
  :func:`spin_ocp.aerodata.processing.process` fills in; skipped otherwise);
- ``aileron_increments.png``: the aileron increment blocks dC(da);
- ``damping.png``: Clp, Cmq, Cnr against alpha for several Omega*.

Every figure's title carries ``label`` (pass e.g. "Wamira-like trainer - SYNTHETIC data (not Wamira)").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..aerodata.tables import DAMPING_FULL, FORCE_MOMENT, config_tag
from ..units import DEG, rad2deg
from .style import new_figure, save

CONFIGS_DEG = ((-25.0, -25.0), (0.0, 0.0), (-25.0, 25.0), (23.0, -25.0))
ALPHA_SHOW_DEG = (0.0, 20.0, 40.0, 50.0, 60.0, 90.0)
OMEGA_SHOW = (-0.6, -0.3, 0.0, 0.3, 0.6)
COEF_TITLES = {"Cx": "Cx (axial, +fwd)", "Cy": "Cy (side, +stbd)", "Cz": "Cz (normal, +down)",
               "Cl": "Cl (roll)", "Cm": "Cm (pitch)", "Cn": "Cn (yaw)"}


def _nearest_indices(values, wanted):
    idx = []
    for w in wanted:
        i = int(np.argmin(np.abs(values - w)))
        if i not in idx:
            idx.append(i)
    return idx


def _index(bp, value):
    i = int(np.argmin(np.abs(bp - value)))
    return i if abs(bp[i] - value) < 1e-6 else None


def _figure(nrows, ncols, title, label, size=(13.0, 7.6)):
    fig = new_figure(*size)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.suptitle(f"{title}\n{label}", fontsize=11)
    return fig, axes


def _finish(fig, path, caption=None, right=0.83):
    if caption:
        fig.text(0.5, 0.005, caption, ha="center", va="bottom", fontsize=8, color="0.3")
    fig.tight_layout(rect=(0, 0.03 if caption else 0, right, 1))
    return save(fig, path)


def _cmap(name):
    import matplotlib

    return matplotlib.colormaps[name]


def _alpha_colours(n):
    cmap = _cmap("viridis")
    return [cmap(x) for x in np.linspace(0.0, 0.9, n)]


def figure_names(database):
    """File names :func:`plot_tables` writes for ``database`` (for an output clash check)."""
    de, dr = database.base_breakpoints[:2]
    names = [f"base_de{config_tag(de_d)}_dr{config_tag(dr_d)}.png" for de_d, dr_d in CONFIGS_DEG
             if _index(de, de_d * DEG) is not None and _index(dr, dr_d * DEG) is not None]
    blocks = (database.notes or {}).get("beta_positive_blocks") or {}
    names += [f"beta_plus_measured_vs_mapped_{_beta_tag(k)}.png" for k in sorted(blocks)]
    if any(abs(d) > 1e-12 for d in database.aileron_breakpoints[0]):
        names.append("aileron_increments.png")
    return names + ["damping.png"]


def _beta_tag(key):
    bde, bdr, bb = key
    return f"de{config_tag(rad2deg(bde))}_dr{config_tag(rad2deg(bdr))}_beta{config_tag(rad2deg(bb))}"


def plot_tables(database, out_dir, label, force=False) -> list[Path]:
    """Draw the data base figures into ``out_dir``; return the PNG paths.

    Refuses (:class:`spin_ocp.results.OutputExistsError`) if ``out_dir`` already holds any of
    the figures (:func:`figure_names`) unless ``force``.
    """
    from matplotlib.lines import Line2D

    from ..results import output_dir

    out = output_dir(out_dir, figure_names(database), force)
    de, dr, beta, alpha, om = database.base_breakpoints
    ia = _nearest_indices(alpha, np.array(ALPHA_SHOW_DEG) * DEG)
    colours = _alpha_colours(len(ia))
    styles = {-1: ("--", "beta < 0"), 0: ("-", "beta = 0"), 1: (":", "beta > 0")}
    paths = []

    def alpha_legend(ax, extra=()):
        handles = [Line2D([], [], color=c, lw=2, label=f"alpha {alpha[i] / DEG:g} deg")
                   for c, i in zip(colours, ia)] + list(extra)
        ax.figure.legend(handles=handles, fontsize=8, loc="center right", frameon=False,
                         bbox_to_anchor=(0.995, 0.5))

    # 1. base blocks against Omega*, per configuration
    for de_d, dr_d in CONFIGS_DEG:
        i, j = _index(de, de_d * DEG), _index(dr, dr_d * DEG)
        if i is None or j is None:
            continue
        fig, axes = _figure(2, 3, f"Rotary-balance base blocks, de = {de_d:g} deg, dr = {dr_d:g} deg, "
                            "da = 0", label)
        for n, c in enumerate(FORCE_MOMENT):
            ax = axes.flat[n]
            for k, b in enumerate(beta):
                ls = styles[int(np.sign(round(b / DEG, 6)))][0]
                for col, a in zip(colours, ia):
                    ax.plot(om, database.base[i, j, k, a, :, n], ls=ls, color=col, lw=1.3)
            ax.set_title(COEF_TITLES[c], fontsize=10)
            ax.set_xlabel("Omega* = Omega b / 2V")
            ax.grid(alpha=0.3)
        beta_handles = [Line2D([], [], color="k", ls=styles[int(np.sign(round(b / DEG, 6)))][0],
                               label=f"beta {b / DEG:+g} deg") for b in beta]
        alpha_legend(axes.flat[0], beta_handles)
        rep = (database.notes or {}).get("report") or {}
        cap = [f"beta < 0 and beta = 0 blocks rebuilt from the da = {r['from_da_deg']:+g} deg runs minus dC(da)"
               for r in rep.get("reconstructed_configs", []) if (r["de_deg"], r["dr_deg"]) == (de_d, dr_d)]
        if rep:
            cap.append("beta > 0 by spin symmetry from the mirrored rudder at -beta, -Omega*"
                       + (" (measured where chosen)" if rep.get("positive_beta") == "measured" else ""))
        name = f"base_de{config_tag(de_d)}_dr{config_tag(dr_d)}.png"
        paths.append(_finish(fig, out / name, caption="; ".join(cap) or None))

    # 2. measured vs mapped beta > 0, all-zero configuration
    blocks = (database.notes or {}).get("beta_positive_blocks") or {}
    for (bde, bdr, bb), pair in sorted(blocks.items()):
        fig, axes = _figure(2, 3, f"beta = {bb / DEG:+g} deg, de = {bde / DEG:g}, dr = {bdr / DEG:g}, "
                            "da = 0: measured vs spin-symmetry mapped", label)
        chosen = (database.notes.get("report") or {}).get("positive_beta", "mapped")
        for n, c in enumerate(FORCE_MOMENT):
            ax = axes.flat[n]
            for col, a in zip(colours, ia):
                ax.plot(om, pair["mapped"][a, :, n], "-", color=col, lw=1.3)
                ax.plot(om, pair["measured"][a, :, n], "o", color=col, ms=3.5, mfc="none")
            dmax = float(np.max(np.abs(pair["measured"][..., n] - pair["mapped"][..., n])))
            ax.set_title(f"{c}   max|meas - mapped| = {dmax:.2g}", fontsize=10)
            ax.set_xlabel("Omega*")
            ax.grid(alpha=0.3)
        alpha_legend(axes.flat[0], [Line2D([], [], color="k", ls="-", label="mapped (beta < 0, -Omega*)"),
                                    Line2D([], [], color="k", ls="none", marker="o", mfc="none",
                                           label="measured")])
        tag = _beta_tag((bde, bdr, bb))
        paths.append(_finish(fig, out / f"beta_plus_measured_vs_mapped_{tag}.png",
                             caption=f"data base uses the {chosen} block; mapping: C_lon(+beta, Omega*) = "
                                     "C_lon(-dr, -beta, -Omega*), C_lat = -C_lat(...)"))

    # 3. aileron increments
    da, a_al, o_al = database.aileron_breakpoints
    ia2 = _nearest_indices(a_al, np.array(ALPHA_SHOW_DEG) * DEG)
    nz = [m for m in range(len(da)) if abs(da[m]) > 1e-12]
    if nz:
        fig, axes = _figure(2, 3, "Aileron increment blocks dC(da) (beta = 0, averaged over (de, dr))",
                            label)
        da_styles = ["--", "-", "-.", ":"]
        spread = ((database.notes or {}).get("report") or {}).get("aileron_pair_spread_max_abs", {})
        for n, c in enumerate(FORCE_MOMENT):
            ax = axes.flat[n]
            for s, m in enumerate(nz):
                for col, a in zip(colours, ia2):
                    ax.plot(o_al, database.aileron[m, a, :, n], ls=da_styles[s % 4], color=col, lw=1.3)
            sp = [spread.get(f"{da[m] / DEG:+g}", {}).get(c) for m in nz]
            extra = ("   pair spread " + ", ".join(f"{v:.2g}" for v in sp if v is not None)) if any(
                v is not None for v in sp) else ""
            ax.set_title(f"d{c}{extra}", fontsize=10)
            ax.set_xlabel("Omega*")
            ax.grid(alpha=0.3)
        alpha_legend(axes.flat[0], [Line2D([], [], color="k", ls=da_styles[s % 4], label=f"da {da[m] / DEG:+g} deg")
                                    for s, m in enumerate(nz)])
        paths.append(_finish(fig, out / "aileron_increments.png",
                             caption="dC(da = 0) = 0 by definition; 'pair spread': max difference between "
                                     "the individual (de, dr) increments averaged (coupling evidence)"))

    # 4. damping
    a_d, o_d = database.damping_breakpoints
    io = _nearest_indices(o_d, np.array(OMEGA_SHOW))
    # Clp, Cmq, Cnr are even in Omega*: +Omega* as lines, -Omega* as crosses on top of them
    io = [w for w in io if o_d[w] >= -1e-12]
    cmap = _cmap("plasma")
    ocol = [cmap(x) for x in np.linspace(0.0, 0.8, len(io))]
    fig, axes = _figure(1, 3, "Small-disturbance damping derivatives against alpha", label,
                        size=(13.0, 4.6))
    for n, c in enumerate(("Clp", "Cmq", "Cnr")):
        ax = axes.flat[n]
        k = DAMPING_FULL.index(c)
        for col, w in zip(ocol, io):
            ax.plot(a_d / DEG, database.damping[:, w, k], "-o", ms=3, color=col, label=f"Omega* {o_d[w]:+.2f}")
            m = _index(o_d, -o_d[w])
            if m is not None and m != w:
                ax.plot(a_d / DEG, database.damping[:, m, k], "x", ms=6, color=col,
                        label=f"Omega* {o_d[m]:+.2f}")
        ax.set_title(c, fontsize=10)
        ax.set_xlabel("alpha (deg)")
        ax.grid(alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    paths.append(_finish(fig, out / "damping.png", right=1.0,
                         caption="per unit p0 b/2V, q0 cbar/2V, r0 b/2V (disturbance rates about the rotary motion)"))
    return paths
