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
from ..results import OutputExistsError
from ..units import rad2deg
from .tables import (DAMPING_FULL, FORCE_MOMENT, MIN_BREAKPOINTS, assemble, check_breakpoints,
                     check_unique_names, config_tag, read_block, write_block)

BASE_AXES = ("de", "dr", "beta")
AILERON_AXES = ("da",)
DAMPING_DIAGONAL = ("Clp", "Cmq", "Cnr")
DAMPING_OFF_DIAGONAL = tuple(c for c in DAMPING_FULL if c not in DAMPING_DIAGONAL)
_NO_AILERON_HINT = (f"an aircraft without aileron data still needs all-zero aileron blocks at "
                    f"{MIN_BREAKPOINTS} or more da breakpoints spanning its da limits, e.g. "
                    "aileron_da-20.csv, aileron_da+00.csv, aileron_da+20.csv")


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
        raise TableError(folder, "aileron", "no aileron_*.csv block files", _NO_AILERON_HINT)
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
    check_breakpoints(folder, "base", BASE_AXES + ("alpha", "omega_star"), base_bp,
                      "the base table needs >= 3 breakpoints in de, dr and beta (write a block for "
                      "every combination) and >= 3 rows in alpha and omega_star")
    check_breakpoints(folder, "aileron", AILERON_AXES + ("alpha", "omega_star"), ail_bp, _NO_AILERON_HINT)
    damp_path = folder / "damping.csv"
    if not damp_path.exists():
        raise TableError(damp_path, "damping", "file not found")
    blk = read_block(damp_path, DAMPING_DIAGONAL, "damping")
    check_breakpoints(damp_path, "damping", ("alpha", "omega_star"), (blk.alpha, blk.omega_star))
    present = [c for c in DAMPING_OFF_DIAGONAL if c in blk.values]
    if present and len(present) != len(DAMPING_OFF_DIAGONAL):
        absent = [c for c in DAMPING_OFF_DIAGONAL if c not in blk.values]
        raise TableError(damp_path, "damping", f"some off-diagonal damping terms are given ({present}) "
                         f"but not {absent}", "give all six off-diagonal columns "
                         f"{list(DAMPING_OFF_DIAGONAL)} (full damping) or none (diagonal only)")
    full = len(present) == len(DAMPING_OFF_DIAGONAL)
    damping = np.stack([blk.values.get(c, np.zeros_like(blk.values["Clp"])) for c in DAMPING_FULL], -1)
    return AeroDatabase(tuple(base_bp), base, tuple(ail_bp), ail, (blk.alpha, blk.omega_star),
                        damping, full, source=str(folder))


def write_database(folder, db: AeroDatabase, comment, overwrite=False):
    """Write a processed data base to ``folder`` in the table format; returns the paths.

    File names carry the configuration in degrees (:func:`~.tables.config_tag`); they are checked
    to be distinct before anything is written.
    """
    folder = Path(folder)
    jobs = []  # (path, config in degrees, alpha, omega_star, values)
    de, dr, beta, alpha, om = db.base_breakpoints
    for i, j, k in np.ndindex(len(de), len(dr), len(beta)):
        cfg = {"de": rad2deg(de[i]), "dr": rad2deg(dr[j]), "beta": rad2deg(beta[k])}
        name = "base_de{}_dr{}_beta{}.csv".format(*(config_tag(v) for v in cfg.values()))
        vals = {c: db.base[i, j, k, :, :, n] for n, c in enumerate(FORCE_MOMENT)}
        jobs.append((folder / name, cfg, alpha, om, vals))
    da, a_al, o_al = db.aileron_breakpoints
    for i in range(len(da)):
        cfg = {"da": rad2deg(da[i])}
        vals = {c: db.aileron[i, :, :, n] for n, c in enumerate(FORCE_MOMENT)}
        jobs.append((folder / f"aileron_da{config_tag(cfg['da'])}.csv", cfg, a_al, o_al, vals))
    a_d, o_d = db.damping_breakpoints
    names = DAMPING_FULL if db.damping_full else DAMPING_DIAGONAL
    vals = {c: db.damping[:, :, DAMPING_FULL.index(c)] for c in names}
    jobs.append((folder / "damping.csv", {}, a_d, o_d, vals))
    check_unique_names([job[0] for job in jobs], "data base")
    if not overwrite:
        for job in jobs:
            if job[0].exists():
                raise OutputExistsError(f"{job[0]} exists; pass overwrite=True (CLI: --force) to replace it")
    return [write_block(path, cfg, a, o, vals, comment, overwrite) for path, cfg, a, o, vals in jobs]
