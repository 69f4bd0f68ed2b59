"""The processed aerodynamic data base (report eq. 6) as validated arrays.

Layout on disk, under ``tables/<aircraft>/<database>/``:

- ``base_*.csv``: rotary-balance base blocks, one per (de, dr, beta), columns
  ``de_deg, dr_deg, beta_deg, alpha_deg, omega_star, Cx, Cy, Cz, Cl, Cm, Cn``;
- ``aileron_*.csv``: aileron increments, one per da (da = 0 included, all zero), columns
  ``da_deg, alpha_deg, omega_star, Cx ... Cn``;
- ``damping.csv``: small-disturbance damping over (alpha, omega_star), columns
  ``alpha_deg, omega_star, Clp, Cmq, Cnr`` and optionally the off-diagonal terms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import TableError
from .tables import DAMPING_FULL, FORCE_MOMENT, assemble, read_block, write_block

BASE_AXES = ("de", "dr", "beta")
AILERON_AXES = ("da",)
DAMPING_DIAGONAL = ("Clp", "Cmq", "Cnr")


@dataclass(frozen=True)
class AeroDatabase:
    """Processed data base, SI/radians. Breakpoint lists end with (alpha, omega_star).

    ``base``: shape (n_de, n_dr, n_beta, n_alpha, n_omega, 6) in order Cx Cy Cz Cl Cm Cn.
    ``aileron``: shape (n_da, n_alpha, n_omega, 6). ``damping``: shape (n_alpha, n_omega, 9),
    rows Cl, Cm, Cn by columns p_hat, q_hat, r_hat (missing off-diagonal terms are zero only
    when the file omits them *and* ``damping_full`` is False).
    """

    base_breakpoints: tuple
    base: np.ndarray
    aileron_breakpoints: tuple
    aileron: np.ndarray
    damping_breakpoints: tuple
    damping: np.ndarray
    damping_full: bool
    source: str = ""
    notes: dict = field(default_factory=dict)


def load_database(folder) -> AeroDatabase:
    """Read and validate every block of a processed data base folder."""
    folder = Path(folder)
    if not folder.is_dir():
        raise TableError(folder, "data base", "folder not found",
                         "run 'spin-ocp tables build <aircraft>' or check aircraft.toml [aero] database")
    base_files = sorted(folder.glob("base_*.csv"))
    ail_files = sorted(folder.glob("aileron_*.csv"))
    if not base_files:
        raise TableError(folder, "base", "no base_*.csv block files")
    if not ail_files:
        raise TableError(folder, "aileron", "no aileron_*.csv block files",
                         "an aircraft without aileron data still needs aileron_da+00.csv (zeros)")
    base_bp, base = assemble([read_block(p, FORCE_MOMENT, "base") for p in base_files],
                             BASE_AXES, FORCE_MOMENT, "base")
    ail_bp, ail = assemble([read_block(p, FORCE_MOMENT, "aileron") for p in ail_files],
                           AILERON_AXES, FORCE_MOMENT, "aileron")
    zero = np.nonzero(np.abs(ail_bp[0]) < 1e-12)[0]
    if len(zero) != 1:
        raise TableError(ail_files[0].parent, "aileron", "no da = 0 block",
                         "the increment at da = 0 is zero by definition; write it explicitly")
    if np.any(ail[zero[0]] != 0.0):
        zfile = next((p for p in ail_files if abs(read_block(p, FORCE_MOMENT, "aileron").config["da"]) < 1e-12),
                     ail_files[0].parent)
        bad = [c for n, c in enumerate(FORCE_MOMENT) if np.any(ail[zero[0], ..., n] != 0.0)]
        raise TableError(zfile, "aileron", f"the da = 0 increment block is not zero (in {bad})",
                         "aileron increments are defined relative to da = 0")
    damp_path = folder / "damping.csv"
    if not damp_path.exists():
        raise TableError(damp_path, "damping", "file not found")
    blk = read_block(damp_path, DAMPING_DIAGONAL, "damping")
    full = all(c in blk.values for c in DAMPING_FULL)
    damping = np.stack([blk.values.get(c, np.zeros_like(blk.values["Clp"])) for c in DAMPING_FULL], -1)
    return AeroDatabase(tuple(base_bp), base, tuple(ail_bp), ail, (blk.alpha, blk.omega_star),
                        damping, full, source=str(folder))


def write_database(folder, db: AeroDatabase, comment, overwrite=False):
    """Write a processed data base to ``folder`` in the table format; returns the paths."""
    folder = Path(folder)
    paths = []
    de, dr, beta, alpha, om = db.base_breakpoints
    for i, j, k in np.ndindex(len(de), len(dr), len(beta)):
        cfg = {"de": np.degrees(de[i]), "dr": np.degrees(dr[j]), "beta": np.degrees(beta[k])}
        name = "base_de{de:+03.0f}_dr{dr:+03.0f}_beta{beta:+03.0f}.csv".format(**cfg)
        vals = {c: db.base[i, j, k, :, :, n] for n, c in enumerate(FORCE_MOMENT)}
        paths.append(write_block(folder / name, cfg, alpha, om, vals, comment, overwrite))
    da, a_al, o_al = db.aileron_breakpoints
    for i in range(len(da)):
        cfg = {"da": np.degrees(da[i])}
        vals = {c: db.aileron[i, :, :, n] for n, c in enumerate(FORCE_MOMENT)}
        paths.append(write_block(folder / "aileron_da{da:+03.0f}.csv".format(**cfg), cfg, a_al, o_al,
                                 vals, comment, overwrite))
    a_d, o_d = db.damping_breakpoints
    names = DAMPING_FULL if db.damping_full else DAMPING_DIAGONAL
    vals = {c: db.damping[:, :, DAMPING_FULL.index(c)] for c in names}
    paths.append(write_block(folder / "damping.csv", {}, a_d, o_d, vals, comment, overwrite))
    return paths
