"""The report's data-base processing (Hill & Martin 1990, section 3.3) as pure functions.

Raw rotary-balance runs (one block file per tested (de, dr, da, beta) configuration, all on
one (alpha, omega_star) grid) become the processed data base of report eq. 6:

1. aileron increments dC(da, alpha, Omega*): for each da != 0, the difference between every
   beta = 0 run with that da and the beta = 0 run of the same (de, dr) at da = 0, averaged over
   the (de, dr) pairs; dC(0) = 0. The spread between the individual differences is the
   evidence of coupling the report discusses (it is recorded, not hidden);
2. untested zero-aileron (de, dr) configurations are rebuilt at every tested beta from their
   aileron run minus dC(da);
3. positive sideslip by spin symmetry (report eqs. 3-4):
   C_lon(de, dr, +beta, alpha, Omega*) =  C_lon(de, -dr, -beta, alpha, -Omega*)  (Cx, Cz, Cm)
   C_lat(de, dr, +beta, alpha, Omega*) = -C_lat(de, -dr, -beta, alpha, -Omega*)  (Cy, Cl, Cn);
4. the full de x dr x beta x alpha x Omega* grid (:class:`AeroDatabase`).

Everything is SI/radians; degrees appear only in file columns and in the (JSON-friendly)
report, whose keys say so.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from ..errors import TableError
from ..units import DEG
from .database import AeroDatabase, write_database
from .tables import DAMPING_FULL, FORCE_MOMENT, Block, read_block

CONFIG_AXES = ("de", "dr", "da", "beta")
#: coefficients even (lon) and odd (lat) under the mirror map (dr, da, beta, Omega*) -> -(...)
LON = ("Cx", "Cz", "Cm")
LAT = ("Cy", "Cl", "Cn")
#: +1 for even, -1 for odd coefficients, in FORCE_MOMENT order
MIRROR_SIGN = np.array([1.0 if c in LON else -1.0 for c in FORCE_MOMENT])
RAW_TABLE = "raw run"
_DIGITS = 9  # configuration keys are rounded to 1e-9 rad


def _key(de, dr, da, beta):
    return tuple(round(float(v), _DIGITS) + 0.0 for v in (de, dr, da, beta))


def _deg(x):
    return round(float(x) / DEG, 6) + 0.0


def _cfg_deg(key):
    return [_deg(v) for v in key]


def _arr(block):
    """Block values -> array (n_alpha, n_omega, 6) in FORCE_MOMENT order."""
    return np.stack([block.values[c] for c in FORCE_MOMENT], axis=-1)


def _block(path, config, alpha, om, arr):
    return Block(str(path), dict(config), alpha, om, {c: arr[..., n] for n, c in enumerate(FORCE_MOMENT)})


def read_raw_runs(folder) -> dict:
    """Read every raw run ``*.csv`` of ``folder`` (``damping.csv`` excepted).

    Returns ``{(de, dr, da, beta) in rad: Block}``. Each file is validated by ``read_block``
    (all six force/moment coefficients required), must carry the four configuration columns
    ``de_deg, dr_deg, da_deg, beta_deg`` and share the first file's (alpha, omega_star) grid;
    two files of the same configuration are an error.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise TableError(folder, RAW_TABLE, "raw folder not found",
                         "generate it with 'spin-ocp tables build <aircraft>'")
    files = sorted(p for p in folder.glob("*.csv") if p.name != "damping.csv")
    if not files:
        raise TableError(folder, RAW_TABLE, "no raw run *.csv files")
    runs, where, ref = {}, {}, None
    for p in files:
        b = read_block(p, FORCE_MOMENT, RAW_TABLE)
        missing = [a for a in CONFIG_AXES if a not in b.config]
        if missing:
            raise TableError(p, RAW_TABLE, f"missing configuration column(s) "
                             f"{[a + '_deg' for a in missing]}",
                             "a raw run needs de_deg, dr_deg, da_deg, beta_deg")
        if ref is None:
            ref = b
        elif b.alpha.shape != ref.alpha.shape or np.any(np.abs(b.alpha - ref.alpha) > 1e-12) \
                or b.omega_star.shape != ref.omega_star.shape \
                or np.any(np.abs(b.omega_star - ref.omega_star) > 1e-12):
            raise TableError(p, RAW_TABLE, f"its (alpha, omega_star) grid differs from {ref.path}",
                             "all raw runs share one grid")
        k = _key(*(b.config[a] for a in CONFIG_AXES))
        if k in runs:
            raise TableError(p, RAW_TABLE, f"duplicate configuration (de, dr, da, beta) = "
                             f"{tuple(_cfg_deg(k))} deg, also in {where[k]}",
                             "keep one file per tested configuration")
        runs[k], where[k] = b, p
    return runs


def check_omega_symmetric(omega_star, path, table):
    """Raise unless the Omega* breakpoints are symmetric about zero (needed by the mirror map)."""
    om = np.asarray(omega_star, dtype=float)
    if om.shape != om[::-1].shape or np.any(np.abs(om + om[::-1]) > 1e-9):
        raise TableError(path, table, f"omega_star breakpoints {list(np.round(om, 6))} are not "
                         "symmetric about 0", "the spin-symmetry map Omega* -> -Omega* needs a "
                         "symmetric Omega* grid: test -w ... +w at the same |Omega*|")


def mirror(arr):
    """The spin-symmetry image of a block array (n_alpha, n_omega, 6): Omega* -> -Omega*,
    lateral coefficients change sign. ``arr`` must be on a symmetric Omega* grid."""
    return arr[:, ::-1, :] * MIRROR_SIGN


def aileron_increments(runs):
    """Aileron increments from beta = 0 runs differing only in da.

    Returns ``(increments, details)``: ``increments`` maps da (rad) to the averaged array
    (n_alpha, n_omega, 6), da = 0 included (zeros); ``details`` maps da (rad) to a list of
    ``((de, dr) rad, difference array)`` for each pair used.
    """
    ref = next(iter(runs.values()))
    shape = (len(ref.alpha), len(ref.omega_star), len(FORCE_MOMENT))
    details = {}
    for (de, dr, da, beta), b in runs.items():
        if da == 0.0 or beta != 0.0:
            continue
        base = runs.get(_key(de, dr, 0.0, 0.0))
        if base is None:
            continue
        details.setdefault(da, []).append(((de, dr), _arr(b) - _arr(base)))
    das = sorted({k[2] for k in runs if k[2] != 0.0})
    lacking = [d for d in das if d not in details]
    if lacking:
        raise TableError(Path(ref.path).parent, "aileron", f"no beta = 0 pair (same de, dr at da = 0) "
                         f"for da = {[_deg(d) for d in lacking]} deg",
                         "an aileron increment needs a run with and without aileron at beta = 0")
    inc = {0.0: np.zeros(shape)}
    for d in das:
        inc[d] = np.mean([diff for _, diff in sorted(details[d], key=lambda t: t[0])], axis=0)
    return inc, details


def _per_coef(arr):
    """max |arr| per coefficient over the grid (last axis = FORCE_MOMENT), as a JSON dict."""
    m = np.max(np.abs(arr.reshape(-1, arr.shape[-1])), axis=0)
    return {c: float(v) for c, v in zip(FORCE_MOMENT, m)}


def process(raw_folder, positive_beta="mapped"):
    """Run the report's section 3.3 processing on a raw folder.

    ``positive_beta`` chooses, where beta > 0 was measured as well (the all-zero configuration),
    between the spin-symmetry image (``"mapped"``, default: the data base then obeys the symmetry
    exactly) and the measured block (``"measured"``). Returns ``(AeroDatabase, report)``; the
    report is JSON-friendly (degrees, keys say so). The data base's ``notes`` carry the report and
    the raw evidence (measured beta > 0 blocks, individual aileron differences) as arrays.
    """
    if positive_beta not in ("mapped", "measured"):
        raise ValueError(f"positive_beta must be 'mapped' or 'measured', got {positive_beta!r}")
    raw_folder = Path(raw_folder)
    runs = read_raw_runs(raw_folder)
    ref = next(iter(runs.values()))
    alpha, om = ref.alpha, ref.omega_star
    check_omega_symmetric(om, ref.path, RAW_TABLE)

    # 1. aileron increments
    inc, details = aileron_increments(runs)
    spread = {}
    for d, lst in details.items():
        stack = np.array([diff for _, diff in lst])
        spread[d] = stack.max(axis=0) - stack.min(axis=0)

    # zero-aileron base blocks as tested
    base = {(k[0], k[1], k[3]): _arr(b) for k, b in runs.items() if k[2] == 0.0}
    des = sorted({k[0] for k in runs})
    drs = sorted({k[1] for k in runs})
    betas_tested = sorted({k[3] for k in runs})
    neg_betas = [b for b in betas_tested if b < 0]
    if not neg_betas:
        raise TableError(raw_folder, RAW_TABLE, "no run at negative beta",
                         "the positive-sideslip blocks are mapped from negative-beta runs")

    # 2. reconstruct untested zero-aileron (de, dr) configurations at each tested beta <= 0
    reconstructed = []
    for de in des:
        for dr in drs:
            if any((de, dr, b) in base for b in betas_tested):
                continue
            cands = sorted(k for k in runs if k[0] == de and k[1] == dr and k[2] != 0.0)
            if not cands:
                continue  # reported as missing by the final completeness check
            da = cands[0][2]
            used = []
            for k in cands:
                if k[2] != da or k[3] > 0:
                    continue
                base[(de, dr, k[3])] = _arr(runs[k]) - inc[da]
                used.append(_deg(k[3]))
            reconstructed.append({"de_deg": _deg(de), "dr_deg": _deg(dr), "from_da_deg": _deg(da),
                                  "beta_deg": used, "from_files": [Path(runs[k].path).name for k in cands
                                                                   if k[2] == da and k[3] <= 0]})

    # 3. positive sideslip by spin symmetry, from the mirrored rudder's negative-beta block
    measured_pos = {}
    for b in [b for b in betas_tested if b > 0]:
        for (de, dr, bb) in list(base):
            if bb == b:
                measured_pos[(de, dr, b)] = base.pop((de, dr, b))
    generated, beta_cmp = [], {}
    pos_betas = sorted({-b for b in neg_betas} | {k[2] for k in measured_pos})
    for b in pos_betas:
        for de in des:
            for dr in drs:
                src = base.get((de, round(-dr, _DIGITS) + 0.0, round(-b, _DIGITS) + 0.0))
                if src is None:
                    if (de, dr, b) in measured_pos:
                        base[(de, dr, b)] = measured_pos[(de, dr, b)]
                    continue
                mapped = mirror(src)
                meas = measured_pos.get((de, dr, b))
                if meas is not None:
                    beta_cmp[(de, dr, b)] = {"measured": meas, "mapped": mapped}
                base[(de, dr, b)] = meas if (meas is not None and positive_beta == "measured") else mapped
                if meas is None or positive_beta == "mapped":
                    generated.append([_deg(de), _deg(dr), _deg(b)])

    # 4. full grid
    betas = sorted({k[2] for k in base})
    grid = np.full((len(des), len(drs), len(betas), len(alpha), len(om), len(FORCE_MOMENT)), np.nan)
    absent = []
    for i, de in enumerate(des):
        for j, dr in enumerate(drs):
            for k, b in enumerate(betas):
                blk = base.get((de, dr, b))
                if blk is None:
                    absent.append((_deg(de), _deg(dr), _deg(b)))
                else:
                    grid[i, j, k] = blk
    if absent:
        raise TableError(raw_folder, "base", f"cannot complete the de x dr x beta grid: no run, "
                         f"reconstruction or mirror image for (de, dr, beta) deg = {absent[:4]}"
                         + (" ..." if len(absent) > 4 else ""),
                         "each (de, dr) needs a da = 0 run or an aileron run with a known increment, "
                         "and each beta > 0 the mirrored rudder's run at -beta")
    das = sorted(inc)
    ail = np.stack([inc[d] for d in das])

    damp_path = raw_folder / "damping.csv"
    if not damp_path.exists():
        raise TableError(damp_path, "damping", "file not found",
                         "the raw folder needs damping.csv (alpha_deg, omega_star, Clp ... Cnr)")
    dblk = read_block(damp_path, DAMPING_FULL, "damping")
    damping = np.stack([dblk.values[c] for c in DAMPING_FULL], axis=-1)

    report = {
        "raw_folder": str(raw_folder),
        "n_raw_runs": len(runs),
        "positive_beta": positive_beta,
        "aileron_pairs_deg": {f"{_deg(d):+g}": [[_deg(de), _deg(dr)] for (de, dr), _ in
                                                sorted(details[d], key=lambda t: t[0])] for d in sorted(details)},
        "aileron_increment_max_abs": {f"{_deg(d):+g}": _per_coef(inc[d]) for d in das if d != 0.0},
        "aileron_pair_spread_max_abs": {f"{_deg(d):+g}": _per_coef(spread[d]) for d in sorted(spread)},
        "beta_positive_measured_minus_mapped_max_abs": {
            f"de{_deg(k[0]):+g}_dr{_deg(k[1]):+g}_beta{_deg(k[2]):+g}":
                _per_coef(v["measured"] - v["mapped"]) for k, v in sorted(beta_cmp.items())},
        "reconstructed_configs": reconstructed,
        "generated_configs_deg": [dict(zip(("de_deg", "dr_deg", "beta_deg"), g)) for g in generated],
        "omega_star_symmetric": True,
        "damping_full": True,
    }
    notes = {"report": report,
             "beta_positive_blocks": {k: v for k, v in beta_cmp.items()},
             "aileron_differences": {d: lst for d, lst in details.items()}}
    db = AeroDatabase((np.array(des), np.array(drs), np.array(betas), alpha, om), grid,
                      (np.array(das), alpha, om), ail, (dblk.alpha, dblk.omega_star), damping, True,
                      source=str(raw_folder), notes=notes)
    return db, report


def attach_raw_evidence(db, raw_folder):
    """A copy of ``db`` (e.g. read back from ``processed/``) whose ``notes`` carry the raw
    evidence of :func:`process` (measured beta > 0 blocks, individual aileron differences)."""
    fresh, _ = process(raw_folder)
    return dataclasses.replace(db, notes={**db.notes, **fresh.notes})


def _metadata(folder):
    path = Path(folder) / "metadata.toml"
    if not path.exists():
        raise TableError(path, "metadata", "file not found",
                         "each aircraft folder carries metadata.toml with a 'statement' of provenance")
    try:
        meta = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise TableError(path, "metadata", f"not valid TOML ({exc})") from None
    if not isinstance(meta.get("statement"), str) or not meta["statement"].strip():
        raise TableError(path, "metadata", "missing key 'statement'",
                         "one line saying where the data come from (SYNTHETIC ... for generated data)")
    return meta


def _raw_patterns():
    return ("de*_dr*_da*_beta*.csv", "damping.csv")


def _processed_patterns():
    return ("base_*.csv", "aileron_*.csv", "damping.csv", "processing_report.json")


def _existing(folder, patterns):
    folder = Path(folder)
    return sorted({p for pat in patterns for p in folder.glob(pat)}) if folder.is_dir() else []


def build_tables(aircraft_folder, force=False, progress=print, positive_beta="mapped"):
    """Regenerate ``raw/`` (synthetic wamira_like only) and ``processed/`` of an aircraft folder.

    ``aircraft_folder`` is a folder path or a shipped aircraft's name. For the synthetic
    wamira_like aircraft the raw runs are generated by ``spin_ocp.synthetic.wamira_like``; for any
    other aircraft ``raw/`` must already hold the measured runs. Refuses to overwrite existing
    files unless ``force`` (CLI: ``--force``). Returns the list of paths written.
    """
    from ..aircraft import resolve_folder

    folder = resolve_folder(aircraft_folder)
    meta = _metadata(folder)
    raw, out = folder / "raw", folder / "processed"
    generate = bool(meta.get("synthetic")) and meta.get("aircraft", folder.name) == "wamira_like"
    clash = (_existing(raw, _raw_patterns()) if generate else []) + _existing(out, _processed_patterns())
    if clash and not force:
        raise TableError(clash[0], "tables build", f"{len(clash)} file(s) would be overwritten "
                         f"(in {sorted({str(p.parent) for p in clash})})",
                         "pass --force (force=True) to regenerate them")
    # Process first, delete and write after: a failing run leaves the existing tables in place.
    if generate:
        from ..synthetic.wamira_like import alpha_grid_for, parameters_for, write_raw_runs

        staging = Path(tempfile.mkdtemp(prefix=".raw-", dir=folder))
        try:
            progress(f"generating synthetic raw runs (staged in {staging})")
            # folder/calibration.toml, if any: the strip-model parameters and the tunnel's alpha grid
            write_raw_runs(staging, parameters_for(folder), alpha_deg=alpha_grid_for(folder))
            progress(f"processing {raw} (report section 3.3)")
            db, report = process(staging, positive_beta=positive_beta)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    else:
        if not raw.is_dir():
            raise TableError(raw, RAW_TABLE, "raw folder not found",
                             "only the synthetic wamira_like aircraft can generate its raw runs; "
                             "put the measured runs in raw/")
        progress(f"processing {raw} (report section 3.3)")
        db, report = process(raw, positive_beta=positive_beta)
    # relative to the aircraft folder: the report is shipped with the tables, on any machine
    report = {**report, "raw_folder": raw.name}
    db = dataclasses.replace(db, source=str(raw), notes={**db.notes, "report": report})
    for p in clash:
        p.unlink()
    written = []
    if generate:
        raw.mkdir(parents=True, exist_ok=True)
        for p in sorted(staging.glob("*.csv")):
            written.append(Path(shutil.move(str(p), str(raw / p.name))))
        shutil.rmtree(staging, ignore_errors=True)
        progress(f"wrote synthetic raw runs in {raw}")
    statement = " ".join(meta["statement"].split())
    comment = (f"{statement}\nprocessed data base (report section 3.3) from {raw.name}/ by "
               f"spin_ocp.aerodata.processing; positive_beta={positive_beta}")
    written += write_database(out, db, comment, overwrite=True)
    rep_path = out / "processing_report.json"
    rep_path.write_text(json.dumps({"statement": statement, **report}, indent=1) + "\n")
    written.append(rep_path)
    progress(f"wrote {len(written)} files under {folder}")
    return written
