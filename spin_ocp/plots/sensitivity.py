"""Heat maps of a spin mode's sensitivity to the table node values, over (alpha, Omega*).

One figure per mode and quantity: rows are the coefficients (Cx ... Cn), columns the control
blocks that matter (base blocks (de, dr, beta) and aileron blocks da with a non-zero
sensitivity, largest first) and the damping terms (columns p, q, r hat: Clp sits in row Cl,
column p). Colour: derivative of the quantity per unit of the node's coefficient, one symmetric
scale per row; the cross marks the mode's (alpha, Omega*).
"""

from __future__ import annotations

import numpy as np

from ..aerodata.tables import FORCE_MOMENT
from ..units import rad2deg
from .style import new_figure, save

MAX_BASE_BLOCKS = 4
MAX_AILERON_BLOCKS = 2
UNIT_LABELS = {"1ps": "1/s", "mps": "m/s", "1": "-"}
RELEVANT = 1e-9  #: a block is shown if its largest |derivative| exceeds this fraction of the overall largest


def _columns(derivs, excluded, tables):
    """[(title, table, block index tuple or damping rate letter)] of the columns to draw."""
    overall = max(float(np.abs(d).max()) for d in derivs.values()) or 1.0
    cols = []
    for table, cap in (("base", MAX_BASE_BLOCKS), ("aileron", MAX_AILERON_BLOCKS)):
        lay = tables.layouts[table]
        d = np.where(excluded[table], 0.0, derivs[table])
        lead = d.shape[:len(lay.axes) - 2]
        peak = np.abs(d).reshape(int(np.prod(lead)), -1).max(axis=1)
        for k in np.argsort(-peak)[:cap]:
            if peak[k] <= RELEVANT * overall:
                continue
            idx = np.unravel_index(k, lead)
            name = ", ".join(f"{a} {rad2deg(lay.breakpoints[j][i]):+.0f}" for j, (a, i) in enumerate(zip(lay.axes, idx)))
            cols.append((f"{table}\n{name} deg", table, idx))
    for rate in "pqr":
        if any(n[2] == rate for n in tables.layouts["damping"].outputs):
            cols.append((f"damping\n{rate}-hat", "damping", rate))
    return cols


def plot_mode_sensitivity(sens, tables, quantity, path, label, factor=1.0, unit=""):
    """Write the heat-map PNG of one mode's ``quantity`` (see module docstring); returns the path."""
    from ..uncertainty.sensitivity import excluded_mask

    derivs = {t: d * factor for t, d in sens.of(quantity).items()}
    excluded = {t: excluded_mask(tables, t) for t in derivs}
    cols = _columns(derivs, excluded, tables)
    nr, nc = len(FORCE_MOMENT), len(cols)
    fig = new_figure(2.3 * nc + 1.6, 1.55 * nr + 1.4)
    axs = fig.subplots(nr, nc, squeeze=False, sharex=True, sharey=True)
    a0, om0 = rad2deg(sens.values["alpha"]), sens.values["omega_star"]
    for r, coef in enumerate(FORCE_MOMENT):
        panels = []
        for c, (_, table, key) in enumerate(cols):
            lay = tables.layouts[table]
            if table == "damping":
                name = f"C{coef[1:]}{key}" if coef in ("Cl", "Cm", "Cn") else None
                field = derivs[table][..., lay.outputs.index(name)] if name in lay.outputs else None
            else:
                field = derivs[table][key][..., lay.outputs.index(coef)]
            panels.append((axs[r, c], lay, field, name if table == "damping" else coef))
        vmax = max([float(np.abs(f).max()) for _, _, f, _ in panels if f is not None] + [1e-300])
        mesh = None
        for ax, lay, f, name in panels:
            if f is None:
                ax.set_facecolor("0.93")
                continue
            mesh = ax.pcolormesh(rad2deg(lay.breakpoints[-2]), lay.breakpoints[-1], f.T, cmap="RdBu_r",
                                 vmin=-vmax, vmax=vmax, shading="nearest")
            ax.plot([a0], [om0], "k+", ms=9, mew=1.5)
            peak = f[np.unravel_index(np.argmax(np.abs(f)), f.shape)]
            ax.text(0.03, 0.95, f"{name}  peak {peak:+.3g}", transform=ax.transAxes, va="top", fontsize=7)
        if mesh is not None:
            cb = fig.colorbar(mesh, ax=list(axs[r, :]), fraction=0.025, pad=0.01)
            cb.ax.tick_params(labelsize=7)
            cb.set_label(f"{UNIT_LABELS.get(unit, unit)} per unit", fontsize=7)
    for c, (title, *_rest) in enumerate(cols):
        axs[0, c].set_title(title, fontsize=8)
        axs[-1, c].set_xlabel("alpha at node (deg)", fontsize=8)
    for r in range(nr):
        axs[r, 0].set_ylabel("Omega*", fontsize=8)
    for ax in axs.flat:
        ax.tick_params(labelsize=7)
        ax.grid(False)
    fig.suptitle(f"d {quantity} / d node value: mode at alpha {a0:.1f} deg, Omega* {om0:.3f}\n{label}", fontsize=10)
    return save(fig, path)
