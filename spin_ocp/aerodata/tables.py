"""Table files: read, validate and write the project's CSV table format.

A table file is a CSV with one header row of column names (comment lines start with ``#``).
Column names carry their unit: ``alpha_deg``, ``beta_deg``, ``de_deg``, ``dr_deg``, ``da_deg``
(angles, degrees), ``omega_star`` (Omega b / 2V, no unit), and coefficient names (``Cx`` ... ``Cn``,
damping ``Clp`` ... ``Cnr``, no unit). A file holds one *block*: its configuration columns
(controls, sideslip) are constant, and its grid columns (``alpha_deg``, ``omega_star``) cover
a full rectangular grid, one row per grid point.

Reading converts degrees to radians (the only unit conversion happens here and in ``units``).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import TableError
from ..results import OutputExistsError
from ..units import DEG, rad2deg

#: physical quantity -> {unit suffix: factor to SI}
AXIS_UNITS = {
    "alpha": {"deg": DEG, "rad": 1.0},
    "beta": {"deg": DEG, "rad": 1.0},
    "de": {"deg": DEG, "rad": 1.0},
    "dr": {"deg": DEG, "rad": 1.0},
    "da": {"deg": DEG, "rad": 1.0},
}
DIMENSIONLESS_AXES = ("omega_star",)
FORCE_MOMENT = ("Cx", "Cy", "Cz", "Cl", "Cm", "Cn")
DAMPING_FULL = ("Clp", "Clq", "Clr", "Cmp", "Cmq", "Cmr", "Cnp", "Cnq", "Cnr")
COEFFICIENTS = FORCE_MOMENT + DAMPING_FULL
GRID_AXES = ("alpha", "omega_star")
#: fewest breakpoints of any axis of a processed table (the smooth spline needs degree >= 2)
MIN_BREAKPOINTS = 3
#: decimals of degrees kept in file names (:func:`config_tag`)
NAME_DECIMALS = 6


def config_tag(value_deg):
    """File-name tag of a configuration value in degrees, e.g. ``+18``, ``-05``, ``+02.5``.

    Whole degrees keep the historical two-digit form (``{:+03.0f}``); any other value is written
    in full to ``NAME_DECIMALS`` decimals (1e-6 deg, the resolution of the processed configuration
    keys, which carry ~1e-8 deg of rounding noise), so that 2.5 and 3 deg do not share a name.
    Values closer than that give one name: writers check names are unique (:func:`check_unique_names`).
    """
    v = round(float(value_deg), NAME_DECIMALS) + 0.0
    if v == round(v):
        return f"{int(round(v)):+03d}"
    whole, _, frac = np.format_float_positional(abs(v), trim="-").partition(".")
    return ("-" if v < 0 else "+") + whole.zfill(2) + "." + frac


def check_unique_names(paths, what):
    """Raise :class:`TableError` if two blocks about to be written share a file name."""
    seen = set()
    for p in paths:
        p = Path(p)
        if p.name in seen:
            raise TableError(p, what, f"two blocks would be written to the same file name '{p.name}'",
                             "configuration breakpoints must give distinct file names; nothing was written")
        seen.add(p.name)
    return paths


def check_breakpoints(path, table, axes, breakpoints, hint=""):
    """Raise :class:`TableError` if any axis of a table has fewer than ``MIN_BREAKPOINTS``."""
    for a, bp in zip(axes, breakpoints):
        n = len(bp)
        if n < MIN_BREAKPOINTS:
            shown = ", ".join(f"{v:g}" for v in (np.asarray(bp) if a == "omega_star" else rad2deg(np.asarray(bp))))
            unit = "" if a == "omega_star" else " deg"
            raise TableError(path, table, f"axis '{a}' has {n} breakpoint{'s' if n != 1 else ''} "
                             f"({shown}{unit}); the smooth (degree >= 2) spline needs at least "
                             f"{MIN_BREAKPOINTS}",
                             hint or f"add blocks/rows so that '{a}' has {MIN_BREAKPOINTS} or more "
                             "breakpoints covering the aircraft's range")


@dataclass(frozen=True)
class Block:
    """One table block: constant configuration, values on an (alpha, omega_star) grid.

    ``config`` maps axis name (``de``, ``dr``, ``da``, ``beta``) to its value in radians;
    ``alpha`` (rad) and ``omega_star`` are strictly increasing breakpoints; ``values`` maps
    coefficient name to an array of shape ``(len(alpha), len(omega_star))``.
    """

    path: str
    config: dict
    alpha: np.ndarray
    omega_star: np.ndarray
    values: dict


def parse_column(name, path, table):
    """Split a column name into (quantity, factor to SI); raise on an unknown unit or name."""
    if name in COEFFICIENTS or name in DIMENSIONLESS_AXES:
        return name, 1.0
    quantity, _, unit = name.rpartition("_")
    if quantity in AXIS_UNITS:
        if unit not in AXIS_UNITS[quantity]:
            raise TableError(path, table, f"column '{name}': unknown unit '{unit}'",
                             f"use one of {sorted(AXIS_UNITS[quantity])}, e.g. '{quantity}_deg'")
        return quantity, AXIS_UNITS[quantity][unit]
    if name.rpartition("_")[0] in COEFFICIENTS:
        raise TableError(path, table, f"column '{name}': coefficients have no unit",
                         f"name the column '{name.rpartition('_')[0]}'")
    raise TableError(path, table, f"unknown column '{name}'",
                     f"known axes {sorted(AXIS_UNITS)} with a unit suffix, 'omega_star', "
                     f"coefficients {list(COEFFICIENTS)}")


def _read_rows(path, table):
    """Header and data of a table file; also the file line number (1-based) of each data row."""
    numbered = [(n, ln) for n, ln in enumerate(Path(path).read_text().splitlines(), start=1)
                if ln.strip() and not ln.lstrip().startswith("#")]
    if len(numbered) < 2:
        raise TableError(path, table, "no data rows", "a header row and at least one data row")
    rows = list(csv.reader([ln for _, ln in numbered]))
    header = [h.strip() for h in rows[0]]
    if len(set(header)) != len(header):
        raise TableError(path, table, f"repeated column names in header {header}")
    data, linenos = [], []
    for (lineno, _), row in zip(numbered[1:], rows[1:]):
        if len(row) != len(header):
            raise TableError(path, table, f"line {lineno} has {len(row)} fields, header has "
                             f"{len(header)}", "wrong shape: every row needs one value per column")
        try:
            data.append([float(v) for v in row])
        except ValueError as exc:
            raise TableError(path, table, f"line {lineno}: not a number ({exc})") from None
        linenos.append(lineno)
    return header, np.asarray(data, dtype=float), linenos


def _breakpoints(col, name, path, table):
    vals = np.unique(col)
    if len(vals) < 2:
        raise TableError(path, table, f"axis '{name}' has a single breakpoint",
                         "a table axis needs at least two breakpoints")
    return vals


def read_block(path, required, table=None):
    """Read and validate one block file.

    ``required`` lists the coefficient columns the model needs from this file. Raises
    :class:`TableError` naming the file, the table and the problem: unknown unit or column,
    wrong shape, NaN/inf, non-monotonic or repeated breakpoints, missing coefficient or axis,
    non-constant configuration column.
    """
    path = Path(path)
    table = table or path.stem
    header, data, linenos = _read_rows(path, table)
    if not np.all(np.isfinite(data)):
        r, c = np.argwhere(~np.isfinite(data))[0]
        raise TableError(path, table, f"non-finite value ({data[r, c]}) in column '{header[c]}' "
                         f"at line {linenos[r]}", "tables must be complete: nothing is filled in")
    quantities, columns = {}, {}
    for j, name in enumerate(header):
        q, factor = parse_column(name, path, table)
        if q in quantities:
            raise TableError(path, table, f"columns '{columns[q]}' and '{name}' give the same "
                             f"quantity '{q}'", "keep one of them")
        quantities[q], columns[q] = data[:, j] * factor, name
    for axis in GRID_AXES:
        if axis not in quantities:
            raise TableError(path, table, f"missing axis column '{axis}'",
                             "the model needs 'alpha_deg' and 'omega_star'")
    missing = [c for c in required if c not in quantities]
    if missing:
        raise TableError(path, table, f"missing coefficient column(s) {missing}")
    alpha_col, om_col = quantities["alpha"], quantities["omega_star"]
    # grid order as written: alpha outer, omega_star inner; check monotonic and no repeats
    _check_grid_order(alpha_col, om_col, path, table, linenos)
    alpha = _breakpoints(alpha_col, "alpha", path, table)
    om = _breakpoints(om_col, "omega_star", path, table)
    n_a, n_o = len(alpha), len(om)
    if len(data) != n_a * n_o:
        raise TableError(path, table, f"wrong shape: {len(data)} rows for a {n_a} x {n_o} "
                         "(alpha x omega_star) grid", "every (alpha, omega_star) pair exactly once")
    config = {}
    for q, col in quantities.items():
        if q in AXIS_UNITS and q != "alpha":
            if np.ptp(col) > 1e-12:
                raise TableError(path, table, f"configuration column '{columns[q]}' is not constant "
                                 f"({np.min(col) / factor_of(columns[q]):g} to "
                                 f"{np.max(col) / factor_of(columns[q]):g})",
                                 "one file holds one block: split it by configuration")
            config[q] = float(col[0])
    values = {c: quantities[c].reshape(n_a, n_o) for c in quantities if c in COEFFICIENTS}
    return Block(str(path), config, alpha, om, values)


def factor_of(name):
    """Factor to SI of a (valid) column name."""
    quantity, _, unit = name.rpartition("_")
    return AXIS_UNITS.get(quantity, {}).get(unit, 1.0)


def _check_grid_order(alpha_col, om_col, path, table, linenos=None):
    """Rows must run alpha outer (non-decreasing), omega_star inner (strictly increasing)."""
    da = np.diff(alpha_col)
    if np.any(da < 0):
        i = int(np.argmax(da < 0))
        where = f"line {linenos[i + 1]}" if linenos else f"data row {i + 2}"
        raise TableError(path, table, f"alpha breakpoints not monotonic at {where} "
                         f"({rad2deg(alpha_col[i]):g} then {rad2deg(alpha_col[i + 1]):g} deg)",
                         "sort rows by alpha, then omega_star")
    starts = np.concatenate([[0], np.nonzero(da > 0)[0] + 1, [len(alpha_col)]])
    segments = []
    for s, e in zip(starts[:-1], starts[1:]):
        seg = om_col[s:e]
        d = np.diff(seg)
        if np.any(d == 0):
            raise TableError(path, table, f"repeated omega_star breakpoint {seg[np.argmax(d == 0)]:g} "
                             f"at alpha {rad2deg(alpha_col[s]):g} deg")
        if np.any(d < 0) and len(np.unique(seg)) < len(seg):
            raise TableError(path, table, f"repeated alpha breakpoint {rad2deg(alpha_col[s]):g} deg "
                             "(its rows appear more than once)", "each (alpha, omega_star) pair exactly once")
        if np.any(d < 0):
            raise TableError(path, table, f"omega_star breakpoints not monotonic at alpha "
                             f"{rad2deg(alpha_col[s]):g} deg", "sort rows by alpha, then omega_star")
        segments.append((alpha_col[s], seg))
    every = np.unique(np.round(om_col, 12))
    for a, seg in segments:
        lacking = [w for w in every if not np.any(np.abs(seg - w) <= 1e-12)]
        if lacking:
            raise TableError(path, table, f"wrong shape: no row for alpha {rad2deg(a):g} deg, "
                             f"omega_star {', '.join(f'{w:g}' for w in lacking)}",
                             "every alpha needs a row at every omega_star breakpoint of the table")


def write_block(path, config_deg, alpha_rad, omega_star, values, comment, overwrite=False):
    """Write one block file (degrees at the edge). ``values``: name -> (n_alpha, n_omega) array.

    Refuses to overwrite an existing file unless ``overwrite`` is true.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path} exists; pass overwrite=True (CLI: --force) to replace it")
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(values)
    header = [f"{k}_deg" for k in config_deg] + ["alpha_deg", "omega_star"] + names
    lines = [f"# {line}" for line in comment.splitlines()] + [",".join(header)]
    cfg = [f"{v:.10g}" for v in config_deg.values()]
    for i, a in enumerate(alpha_rad):
        for j, o in enumerate(omega_star):
            row = cfg + [f"{a / DEG:.10g}", f"{o:.10g}"] + [f"{values[n][i, j]:.10g}" for n in names]
            lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    return path


def assemble(blocks, axes, coefficients, what):
    """Stack blocks into one array over configuration ``axes`` x alpha x omega_star.

    Returns ``(breakpoints, array)`` where breakpoints is a list of 1-D arrays (config axes in the
    given order, then alpha, omega_star) and array has shape ``(*sizes, len(coefficients))``.
    Raises :class:`TableError` on a missing or repeated configuration or on mismatched grids.
    """
    if not blocks:
        raise TableError(what, what, "no block files found")
    ref = blocks[0]
    where = Path(ref.path).parent  # the data base folder, for errors about the set of blocks
    for b in blocks:
        missing = [a for a in axes if a not in b.config]
        if missing:
            raise TableError(b.path, what, f"missing configuration column(s) {missing}",
                             f"blocks of '{what}' need columns {[a + '_deg' for a in axes]}")
        if b.alpha.shape != ref.alpha.shape or np.any(np.abs(b.alpha - ref.alpha) > 1e-12) \
                or b.omega_star.shape != ref.omega_star.shape \
                or np.any(np.abs(b.omega_star - ref.omega_star) > 1e-12):
            raise TableError(b.path, what, f"its (alpha, omega_star) grid differs from {ref.path}",
                             "all blocks of one table share one grid")
    bps = [np.unique([round(b.config[a], 12) for b in blocks]) for a in axes]
    sizes = [len(v) for v in bps]
    arr = np.full((*sizes, len(ref.alpha), len(ref.omega_star), len(coefficients)), np.nan)
    seen = {}
    for b in blocks:
        idx = tuple(int(np.argmin(np.abs(bp - b.config[a]))) for a, bp in zip(axes, bps))
        if idx in seen:
            raise TableError(b.path, what, f"configuration repeated (also in {seen[idx]})")
        seen[idx] = b.path
        arr[idx] = np.stack([b.values[c] for c in coefficients], axis=-1)
    if len(seen) != int(np.prod(sizes)):
        absent = [tuple(round(float(rad2deg(bp[i])), 6) for bp, i in zip(bps, idx))
                  for idx in np.ndindex(*sizes) if idx not in seen]
        raise TableError(where, what, f"missing block(s) for {axes} (deg) = {absent[:4]}"
                         + (" ..." if len(absent) > 4 else ""),
                         "the data base needs every combination of its configuration breakpoints")
    return bps + [ref.alpha, ref.omega_star], arr
