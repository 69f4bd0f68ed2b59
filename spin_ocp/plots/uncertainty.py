"""Monte Carlo histograms of the spin-mode quantities with the first-order normal density."""

from __future__ import annotations

import numpy as np

from ..units import rad2deg
from .style import new_figure, save

SHOW = (("alpha", "alpha (deg)", True), ("omega_star", "Omega*", False), ("V", "V (m/s)", False),
        ("eig_re", "Re(lambda) least damped (1/s)", False))


def plot_propagation(samples, nominal, sigma1, stats, path, label):
    """One row per mode: histograms of the persisting draws, first-order normal, nominal line."""
    from ..uncertainty.sensitivity import QUANTITY_NAMES

    nm = samples.shape[1]
    fig = new_figure(3.2 * len(SHOW), 2.6 * nm + 1.0)
    axs = fig.subplots(nm, len(SHOW), squeeze=False)
    for j in range(nm):
        keep = samples[:, j, -2] == 1.0
        for c, (q, name, deg) in enumerate(SHOW):
            k = QUANTITY_NAMES.index(q)
            f = rad2deg(1.0) if deg else 1.0
            ax = axs[j, c]
            x = samples[keep, j, k] * f
            if x.size:
                ax.hist(x, bins=30, density=True, color="0.7")
            mu, sg = nominal[j][q] * f, sigma1[j][q] * f
            if sg > 0:
                t = np.linspace(mu - 4 * sg, mu + 4 * sg, 200)
                ax.plot(t, np.exp(-0.5 * ((t - mu) / sg) ** 2) / (sg * np.sqrt(2 * np.pi)), "C0", label="first order")
            ax.axvline(mu, color="k", lw=1)
            if q == "eig_re":
                ax.axvline(0.0, color="C3", lw=1, ls="--")
            ax.set_xlabel(name)
            if c == 0:
                ax.set_ylabel(f"mode at {rad2deg(nominal[j]['alpha']):.1f} deg\ndensity")
            ax.set_title(f"persists {100 * stats[j]['persist_fraction']:.0f} %, stable "
                         f"{100 * stats[j]['stable_fraction']:.0f} %" if c == 0 else "", fontsize=9)
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"Monte Carlo over perturbed tables ({samples.shape[0]} draws) and first-order sigma\n{label}",
                 fontsize=10)
    fig.tight_layout()
    return save(fig, path)
