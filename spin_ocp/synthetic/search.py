"""Derivative-free calibration of the SYNTHETIC Wamira-like strip model against every target.

``calibrate(...)`` runs scipy's differential evolution (seeded, one worker), or a bounded Powell
refinement from a start set (``method="powell"``), over a declared set of strip-model parameters
with bounds; each evaluation builds the tables (synthetic tunnel + the
report's processing), trims, flies the manoeuvre both ways and finds the Table-1 mode
(:func:`~spin_ocp.synthetic.targets.evaluate`). The objective is the sum of squared band
violations. Every evaluation is appended to ``history.csv``; the best one, with every target's
value, goes to ``calibration.json`` and ``calibration.toml`` in the output folder. With
``write=True`` the best parameter set replaces ``tables/<aircraft>/calibration.toml`` and the
tables are rebuilt from it, staged in a temporary folder and swapped in only at the very end
(an interrupted search leaves the shipped tables untouched).

The parameter file ``calibration.toml`` (read by ``wamira_like.default_parameters``)::

    [parameters]          # strip-model values that differ from StripParameters' defaults
    cn_dip_amp = -0.3     # angles as <name>_deg for the model's <name>_rad fields
    cn_dip_start_deg = 17.0
    [search]              # how they were found (for the record and for a re-run)
    seed = 1
    budget = 400
    [search.bounds]
    cn_dip_amp = [-0.6, 0.0]
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import shutil
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from ..errors import SpinOcpError
from ..results import output_dir, write_json
from .strip_model import StripParameters

__all__ = ["CalibrationError", "DEFAULT_BOUNDS", "parse_bounds", "check_bands", "to_model_value",
           "params_from_values", "read_calibration", "write_calibration_toml", "calibrate",
           "CALIBRATION_FILE"]

CALIBRATION_FILE = "calibration.toml"
OUTPUT_FILES = ("history.csv", "calibration.json", CALIBRATION_FILE, "calibration_history.png", "recovery_windows.png")

#: the declared search space: parameter (edge units: degrees for the model's *_rad fields) ->
#: (lower, upper), in the order the search sees them. Each is physically motivated (MODEL.md
#: sections 10-11); this is the space of the second search's last run (s6, MODEL.md section 11).
DEFAULT_BOUNDS = {
    "wing_rig_asym_deg": (0.0, 1.2),    # right wing rigged at higher incidence (rigging tolerance)
    "asym_Cl": (-0.004, 0.003),         # remaining constant rolling-moment asymmetry
    "asym_Cn": (-0.004, 0.002),         # remaining constant yawing-moment asymmetry
    "tail_wake_depth": (0.4, 0.8),      # tailplane dynamic-pressure loss in the stalled wing's wake
    "tail_wake_alpha_end_deg": (40.0, 55.0),  # body alpha where that wake passes above the tail
    "elevator_tau": (0.44, 0.70),       # elevator power (40-50 % chord elevator; weaker: faster recovery)
    "rudder_tau": (0.65, 0.80),         # rudder power (50-60 % chord rudder)
    "fin_shield_alpha_deg": (30.0, 50.0),  # body alpha where the tailplane wake reaches the fin
    "fin_shield_depth": (0.1, 0.5),     # dynamic-pressure loss of the shielded lower fin
    "ct_sep_amp": (0.24, 0.35),         # residual forward chord force: yaw balance of the flat spin
    "fuse_cd_lateral": (0.35, 0.60),    # aft-fuselage cross-flow drag: yaw damping
    "cn_dip_amp": (-0.25, 0.0),         # post-stall C_N loss of the wing section (autorotation)
    "cn_dip_start_deg": (18.0, 30.0),   # where it begins (local section angle)
    "cn_dip_end_deg": (28.0, 42.0),     # where the plateau is regained
    "dihedral_deg": (8.0, 12.0),        # roll balance of the flat spin
    "cn_sep_power": (0.74, 0.92),       # shape of the separated C_N plateau: spin beta, recovery (no spin at 0.70)
    "cg_frac_cbar": (0.38, 0.46),       # c.g. (fraction of the MAC): static margin 15-7 % (neutral point ~0.53)
    "tail_incidence_deg": (3.0, 7.5),   # tailplane rigging: keeps the glide elevator as the c.g. moves aft
    "fuse_cd_vertical": (0.7, 1.4),     # fuselage cross-flow drag in pitch: nose-down moment in the flat spin
}


class CalibrationError(SpinOcpError):
    """A calibration request is malformed: unknown parameter, empty/inverted bounds, NaN target."""


#: fields fixed by aircraft.toml (reference geometry) or by the discretisation: not searchable.
#: The c.g. (``cg_frac_cbar``) is searchable: it moves the airframe relative to the c.g. (strip_model.CG_REF_FRAC)
#: and an installed set writes it to aircraft.toml's ``xcg_cbar``; so are the moments of inertia
#: (``Ixx_kgm2``, ``Iyy_kgm2``, ``Izz_kgm2``: not in the tables, written to aircraft.toml's [mass])
NOT_SEARCHABLE = ("S_m2", "b_m", "cbar_ref_m")


def _field_of(name):
    """Model field of an edge-unit parameter name (``x_deg`` -> ``x_rad``), or raise."""
    names = {f.name for f in dataclasses.fields(StripParameters)} - set(NOT_SEARCHABLE)
    if name.endswith("_deg") and name[:-4] + "_rad" in names:
        return name[:-4] + "_rad", math.pi / 180.0
    if name in names and not name.endswith("_rad") and not name.startswith("n_"):
        return name, 1.0
    edge = sorted(n[:-4] + "_deg" if n.endswith("_rad") else n for n in names if not n.startswith("n_"))
    raise CalibrationError(f"unknown strip-model parameter '{name}'; give one of {edge} "
                           "(angles in degrees as <name>_deg)")


def _edge_name(field):
    """Edge-unit name of a model field (``x_rad`` -> ``x_deg``)."""
    return field[:-4] + "_deg" if field.endswith("_rad") else field


def to_model_value(name, value):
    """(model field name, model value) of an edge-unit parameter."""
    field, fac = _field_of(name)
    return field, float(value) * fac


def parse_bounds(bounds):
    """Validate ``{name: (lo, hi)}``: known parameters, finite numbers, lo < hi."""
    if not bounds:
        raise CalibrationError("no parameters to search; give at least one NAME=LO:HI")
    out = {}
    for name, b in bounds.items():
        _field_of(name)
        try:
            lo, hi = (float(v) for v in b)
        except (TypeError, ValueError):
            raise CalibrationError(f"bounds of '{name}' must be two numbers (lo, hi), got {b!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise CalibrationError(f"bounds of '{name}' must be finite, got [{lo}, {hi}]")
        if not lo < hi:
            raise CalibrationError(f"bounds of '{name}' are empty or inverted: [{lo}, {hi}]; "
                                   "give lo < hi")
        out[name] = (lo, hi)
    return out


def check_bands(bands):
    """Validate target bands ``{group: {name: (lo, hi)}}``: no NaN, lo <= hi."""
    for group, d in bands.items():
        for name, (lo, hi) in d.items():
            if math.isnan(lo) or math.isnan(hi):
                raise CalibrationError(f"target '{group}.{name}' has a NaN bound [{lo}, {hi}]; "
                                       "give numbers (inf for a one-sided band)")
            if lo > hi:
                raise CalibrationError(f"target '{group}.{name}' band is inverted: [{lo}, {hi}]")
    return bands


INERTIAS = ("Ixx_kgm2", "Iyy_kgm2", "Izz_kgm2")  #: the searchable moments of inertia (kg m^2)


def check_inertia_bounds(bounds, start):
    """Refuse search bounds in which no set of moments of inertia is a rigid body's: each moment
    at its lowest must be positive and at most the sum of the other two at their highest (the
    inertias not searched keep ``start``'s values)."""
    if not any(n in bounds for n in INERTIAS):
        return
    lo = {n: bounds[n][0] if n in bounds else getattr(start, n) for n in INERTIAS}
    hi = {n: bounds[n][1] if n in bounds else getattr(start, n) for n in INERTIAS}
    for n in INERTIAS:
        others = [m for m in INERTIAS if m != n]
        if lo[n] <= 0.0 or lo[n] > hi[others[0]] + hi[others[1]]:
            raise CalibrationError(
                f"no rigid body in these bounds: {n} >= {lo[n]:g} kg m^2 but {others[0]} + {others[1]} "
                f"<= {hi[others[0]] + hi[others[1]]:g}; each moment of inertia must be positive and at "
                "most the sum of the other two")


def params_from_values(values, base=None):
    """A :class:`StripParameters` with the edge-unit ``values`` {name: value} applied to ``base``."""
    base = StripParameters() if base is None else base
    return base.replace(**dict(to_model_value(n, v) for n, v in values.items()))


def read_calibration(path):
    """``(parameters {edge name: value}, search dict)`` of a calibration.toml (validated)."""
    path = Path(path)
    try:
        cfg = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{path}: not valid TOML ({exc})") from None
    unknown = sorted(set(cfg) - {"parameters", "search", "tunnel"})
    if unknown:
        raise CalibrationError(f"{path}: unknown section(s) {unknown}; allowed: parameters, search, tunnel")
    params = dict(cfg.get("parameters", {}))
    for name, v in params.items():
        _field_of(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise CalibrationError(f"{path} [parameters]: '{name}' must be a finite number, got {v!r}")
    return params, dict(cfg.get("search", {}))


def check_alpha_grid(alpha_deg, where="alpha grid"):
    """A tunnel alpha grid (deg) as a tuple: finite, strictly increasing, from 0 to 90 deg."""
    a = tuple(float(x) for x in alpha_deg)
    if (len(a) < 4 or not all(math.isfinite(x) for x in a) or any(b <= c for c, b in zip(a, a[1:]))
            or a[0] != 0.0 or a[-1] != 90.0):
        raise CalibrationError(f"{where}: {list(alpha_deg)} must be at least 4 increasing finite angles "
                               "from 0 to 90 deg")
    return a


def read_tunnel(path):
    """The tunnel's alpha grid (deg) of a calibration.toml: ``[tunnel] alpha_deg``, else the report's."""
    from .wamira_like import REPORT_ALPHA_DEG

    cfg = tomllib.loads(Path(path).read_text())
    grid = cfg.get("tunnel", {}).get("alpha_deg")
    return REPORT_ALPHA_DEG if grid is None else check_alpha_grid(grid, f"{path} [tunnel] alpha_deg")


def write_calibration_toml(path, values, search, alpha_deg=None):
    """Write a calibration.toml (values repr-exact, so a rebuild is bit-for-bit)."""
    lines = ["# SYNTHETIC Wamira-like strip model: the shipped calibrated parameter set (the values",
             "# that differ from StripParameters' defaults; angles in degrees). Written by",
             "# 'spin-ocp tables calibrate'; 'spin-ocp tables build wamira_like' builds the tables from it.",
             "[parameters]"]
    lines += [f"{n} = {float(v)!r}" for n, v in values.items()]
    if alpha_deg is not None:
        lines += ["", "[tunnel]", "alpha_deg = [" + ", ".join(f"{float(a):g}" for a in alpha_deg) + "]"]
    lines += ["", "[search]"]
    for k, v in search.items():
        if k != "bounds":
            lines.append(f"{k} = {json.dumps(v)}")
    lines += ["", "[search.bounds]"]
    lines += [f"{n} = [{float(lo)!r}, {float(hi)!r}]" for n, (lo, hi) in search.get("bounds", {}).items()]
    Path(path).write_text("\n".join(lines) + "\n")


def _progress(total, desc):
    """A progress bar (tqdm behind one small function, swappable for the project's helper)."""
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="eval", dynamic_ncols=True)


class _Budget(Exception):
    """Raised inside the objective once the evaluation budget is spent."""


@dataclasses.dataclass
class _History:
    names: list
    path: Path
    rows: list = dataclasses.field(default_factory=list)
    best: dict | None = None

    def add(self, values, result):
        row = {"eval": len(self.rows), "objective": result["objective"],
               "rejected": int(bool(result.get("rejected", False))),
               "wall_time_s": result["wall_time_s"], **values,
               **{k: r["value"] for k, r in result["targets"].items()},
               **{d + "recovery_quiet_Omega_radps": result.get("details", {}).get(d + "metrics", {}).get(
                   "recovery_quiet_Omega_radps") for d in ("stbd.", "port.")}}
        first = not self.rows
        self.rows.append(row)
        with open(self.path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(row), extrasaction="ignore")
            if first:
                w.writeheader()
            w.writerow(row)
        if self.best is None or result["objective"] < self.best["objective"]:
            self.best = {"objective": result["objective"], "values": dict(values), "result": result}


def edge_value(params, name):
    """The value of edge-unit parameter ``name`` (degrees for *_deg) in ``params``."""
    field, fac = _field_of(name)
    return getattr(params, field) / fac


METHODS = ("de", "powell")  #: global (differential evolution) or local (Powell from the start)
POWELL_STEP = 0.05  #: Powell's first step along each parameter, fraction of its bound range


def calibrate(out_dir, bounds=None, budget=400, seed=1, popsize=2, aircraft_folder=None, write=False,
              evaluate_fn=None, show_progress=True, fixed=None, force=False, start=None, final_fn="default",
              alpha_deg=None, method="de", margin=0.0):
    """Search ``bounds`` ({edge name: (lo, hi)}) for at most ``budget`` evaluations.

    ``method``: ``"de"`` (scipy's differential evolution, global, seeded) or ``"powell"`` (scipy's
    bounded Powell, local, deterministic, from ``start`` with first steps of ``POWELL_STEP`` of
    each bound range: it refines a feasible set where the feasible region is too narrow for a
    population to find). ``margin`` (0 <= margin < 0.5): the objective scores the bands tightened by
    this fraction of their widths (``targets.evaluate``), so the search keeps going into the bands
    once it meets them; which bands are met is always counted against the bands themselves.

    Writes ``history.csv`` (one row per evaluation), ``calibration.json`` (best values, objective,
    every target's value and band) and ``calibration.toml`` (the best set) into ``out_dir``
    (refused if they exist there, unless ``force``). ``fixed`` are edge-unit values held constant.
    ``start`` (a :class:`StripParameters`, default: the model defaults with ``fixed``) is put in
    the initial population (clipped into the bounds). ``alpha_deg`` is the tunnel's alpha grid
    (default ``wamira_like.FINE_ALPHA_DEG``), written to ``[tunnel]``. The glide and Table-1 bands
    are hard (``targets.HARD_TARGETS``: a set missing one is rejected). With ``write`` the best set becomes ``aircraft_folder/calibration.toml`` and the tables are
    rebuilt (staged, swapped at the end). Returns the calibration.json dict.
    """
    from scipy.optimize import differential_evolution, minimize

    from ..manoeuvre import RECOVERY_RATE
    from .targets import QUIET_SCALE, SEARCH_RTOL, evaluate, recovery_histories

    if method not in METHODS:
        raise CalibrationError(f"unknown search method {method!r}; choose one of {', '.join(METHODS)}")
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or not 0.0 <= margin < 0.5:
        raise CalibrationError(f"margin must be a fraction of a band's width in [0, 0.5), got {margin!r}: "
                               "0 scores the bands as they are, 0.1 keeps a tenth of each width clear")
    margin = float(margin)
    bounds = parse_bounds(DEFAULT_BOUNDS if bounds is None else bounds)
    fixed = dict(fixed or {})
    for n in fixed:
        _field_of(n)
    start = params_from_values(fixed) if start is None else start
    check_inertia_bounds(bounds, start.replace(**dict(to_model_value(n, v) for n, v in fixed.items())))
    if not (isinstance(budget, int) and budget >= 1):
        raise CalibrationError(f"budget must be a positive whole number of evaluations, got {budget!r}")
    from .targets import GLIDE_BANDS, GLIDE_LATERAL_BANDS, MANOEUVRE_BANDS, TABLE1_BANDS

    check_bands({"manoeuvre": MANOEUVRE_BANDS, "table1": TABLE1_BANDS,
                 "glide": {**GLIDE_BANDS, **GLIDE_LATERAL_BANDS}})
    out_dir = output_dir(out_dir, OUTPUT_FILES, force=force)
    (out_dir / "history.csv").unlink(missing_ok=True)
    from .wamira_like import FINE_ALPHA_DEG

    alpha_deg = check_alpha_grid(FINE_ALPHA_DEG if alpha_deg is None else alpha_deg)
    if final_fn == "default":
        final_fn = (lambda params: evaluate(params, alpha_deg=alpha_deg, margin=margin)) if evaluate_fn is None else None
    if evaluate_fn is None:
        def evaluate_fn(params):
            return evaluate(params, rtol=SEARCH_RTOL, early_stop=True, alpha_deg=alpha_deg, margin=margin)
    names = list(bounds)
    hist = _History(names, out_dir / "history.csv")
    bar = _progress(budget, "calibrate") if show_progress else None
    t0 = time.perf_counter()

    # parameters not searched keep the start's values: record every field where it differs from
    # the StripParameters defaults, so calibration.toml is complete
    defaults = StripParameters()
    base_values = {_edge_name(f.name): edge_value(start, _edge_name(f.name))
                   for f in dataclasses.fields(StripParameters)
                   if f.name not in NOT_SEARCHABLE and not f.name.startswith("n_")
                   and getattr(start, f.name) != getattr(defaults, f.name)}

    def objective(x):
        if len(hist.rows) >= budget:
            raise _Budget
        values = {**base_values, **fixed, **{n: float(v) for n, v in zip(names, x)}}
        result = evaluate_fn(params_from_values(values))
        hist.add(values, result)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(best=f"{hist.best['objective']:.3g}", last=f"{result['objective']:.3g}")
        return result["objective"]

    x0 = [min(max(edge_value(start, n), bounds[n][0]), bounds[n][1]) for n in names]
    stopped = "budget"
    lo, span = np.array([bounds[n][0] for n in names]), np.array([bounds[n][1] - bounds[n][0] for n in names])
    try:
        if method == "de":
            differential_evolution(objective, [bounds[n] for n in names], seed=seed, popsize=popsize, x0=x0,
                                   maxiter=10**6, tol=0.0, atol=0.0, polish=False, init="latinhypercube",
                                   updating="immediate", workers=1)
        else:  # in unit coordinates, so one first step fits every parameter
            minimize(lambda y: objective(lo + span * y), (np.array(x0) - lo) / span, method="Powell",
                     bounds=[(0.0, 1.0)] * len(names),
                     options={"direc": POWELL_STEP * np.eye(len(names)), "maxfev": 10**6, "xtol": 1e-3,
                              "ftol": 1e-4})
        stopped = "converged"
    except _Budget:
        pass
    finally:
        if bar is not None:
            bar.close()
    best = hist.best
    described = {"de": "scipy.optimize.differential_evolution (latinhypercube, immediate updating, no polish)",
                 "powell": f"scipy.optimize.minimize Powell (bounded, unit coordinates, first steps {POWELL_STEP})"}
    search = {"method": described[method], "seed": seed, "budget": budget, "popsize": popsize,
              "evaluations": len(hist.rows), "stopped": stopped,
              "wall_time_s": time.perf_counter() - t0,
              "margin": margin,
              "objective": "sum of squared band violations (band widths), capped at 10 per target"
                           + (f", of the bands tightened by {margin:g} of their widths" if margin else "") + "; the recovery "
                           f"band's violation is its quiet-window rate above {RECOVERY_RATE:g} rad/s, in {QUIET_SCALE:g} rad/s; "
                           "a set missing a glide or Table-1 band is rejected (10 000 + those violations squared)",
              "rejected_evaluations": sum(r["rejected"] for r in hist.rows),
              "bounds": bounds}
    first_values = {**base_values, **fixed, **{n: float(v) for n, v in zip(names, x0)}}
    if final_fn is not None:  # the best set once more at full accuracy: the reported values
        best = {**best, "result": final_fn(params_from_values(best["values"]))}
    report = {"objective": best["result"]["objective"], "search_objective": best["objective"],
              "rejected": bool(best["result"].get("rejected", False)), "alpha_deg": list(alpha_deg),
              "parameters": best["values"], "search": search,
              "targets": best["result"]["targets"], "details": best["result"].get("details", {})}
    write_json(out_dir / "calibration.json", report)
    from ..plots.calibration import plot_history, plot_recovery_windows

    plot_history([r["objective"] for r in hist.rows],
                 {n: r["violation"] for n, r in report["targets"].items()},
                 out_dir / "calibration_history.png", "SYNTHETIC wamira_like strip model")
    if final_fn is not None and not report["rejected"]:  # real flights: the recovery of start and best
        histories = {name: recovery_histories(params_from_values(v), alpha_deg=alpha_deg)
                     for name, v in (("start", first_values), ("best", best["values"]))}
        plot_recovery_windows(histories, out_dir / "recovery_windows.png", "SYNTHETIC wamira_like strip model")
    write_calibration_toml(out_dir / CALIBRATION_FILE, best["values"],
                           {k: v for k, v in search.items() if k not in ("wall_time_s", "stopped")},
                           alpha_deg=alpha_deg)
    if write:
        install(out_dir / CALIBRATION_FILE, aircraft_folder)
    return report


#: aircraft.toml [mass] key -> StripParameters field: what an installed set writes there
MASS_KEYS = {"xcg_cbar": "cg_frac_cbar", **{n: n for n in INERTIAS}}


def parameters_mass(calibration_toml):
    """The c.g. (fraction of the MAC) and moments of inertia (kg m^2) of a calibration.toml's
    parameter set, as aircraft.toml [mass] keys; refused if no rigid body has those inertias."""
    params = params_from_values(read_calibration(calibration_toml)[0])
    problem = params.inertia_problem()
    if problem is not None:
        raise CalibrationError(f"{calibration_toml}: {problem}")
    return {key: getattr(params, field) for key, field in MASS_KEYS.items()}


def set_aircraft_mass(aircraft_toml, values):
    """Write ``values`` ({[mass] key: number}) into the [mass] table of an aircraft.toml (each line
    rewritten in place, the rest of the file kept): the flight model's c.g. must be the tables'
    moment reference, and its inertias the calibrated ones."""
    import re

    path = Path(aircraft_toml)
    text = path.read_text()
    for key, value in values.items():
        text, n = re.subn(rf"(?m)^{re.escape(key)}\s*=.*$", f"{key} = {float(value)!r}", text)
        if n != 1:
            raise CalibrationError(f"{path}: expected one '{key} = ...' line in [mass], found {n}")
    path.write_text(text)


def install(calibration_toml, aircraft_folder=None, progress=print):
    """Make ``calibration_toml`` the shipped parameter set of the synthetic aircraft and rebuild
    its tables: everything is built in a staging copy of the folder first and swapped in at the
    end, so a failure before the swap leaves the shipped folder as it was."""
    from ..aerodata.processing import build_tables
    from ..aircraft import resolve_folder

    folder = resolve_folder(aircraft_folder or "wamira_like")
    parameters_mass(calibration_toml)  # validate before touching anything
    staging = Path(tempfile.mkdtemp(prefix=".calibrate-", dir=folder.parent))
    try:
        stage = staging / folder.name
        shutil.copytree(folder, stage, ignore=shutil.ignore_patterns("raw", "processed", ".raw-*"))
        shutil.copyfile(calibration_toml, stage / CALIBRATION_FILE)
        set_aircraft_mass(stage / "aircraft.toml", parameters_mass(calibration_toml))
        build_tables(stage, force=True, progress=progress)
        for part in ("raw", "processed"):
            old = folder / part
            if old.exists():
                old.rename(staging / (part + ".old"))
            (stage / part).rename(old)
        shutil.copyfile(stage / CALIBRATION_FILE, folder / CALIBRATION_FILE)
        shutil.copyfile(stage / "aircraft.toml", folder / "aircraft.toml")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    progress(f"installed {calibration_toml} as {folder / CALIBRATION_FILE} and rebuilt the tables")
    return folder
