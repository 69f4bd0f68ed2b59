"""The calibration targets of the SYNTHETIC Wamira-like trainer and their evaluation.

The targets are the report's stall-spin-recovery manoeuvre (Hill & Martin 1990, section 6.2,
``problems/hill_martin_manoeuvre.toml``) flown starboard and port (rudder signs swapped), the
Table-1 flat spin at de = dr = -25 deg, da = 0 (10 000 ft) and the 90 kt glide trim. Each target
is a band ``[lo, hi]`` (a requirement, not a tuned number); :func:`manoeuvre_metrics` computes the
numbers from a time history, :func:`evaluate` builds tables from a strip-model parameter set,
flies and trims, and returns every target's value and its violation.

Definitions (times from the trajectory, SI inside, degrees/knots/feet in the keys):

* entry window: from the pro-spin rudder (the stall) to the first alpha > 40 deg;
* developed spin: means over the last ``SPIN_WINDOW_S`` before the anti-spin rudder; s per turn is
  the window length over the heading turns made in it;
* recovery: the manoeuvre summary's recovery time (|Omega| < 0.2 rad/s, held 1 s). Its band is
  scored by the quiet-window rate (:func:`quiet_rate`), which is below 0.2 rad/s exactly when the
  time meets its band, but moves continuously with the parameters where the time jumps by whole
  Dutch-roll half-cycles;
* dive: the peak speed's time and value; the largest gamma after ``NO_ZOOM_AFTER_S``; |gamma| at
  the end (70 s);
* end: heading change (wrapped to +-180 deg, sign of the spin direction: positive starboard) and
  altitude lost.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from ..units import DEG, FT, KT

SPIN_WINDOW_S = 10.0  #: s: the developed spin is averaged over this long before the anti-spin rudder
ENTRY_ALPHA = 40.0 * DEG  #: rad: the entry ends when alpha first exceeds this
NO_ZOOM_AFTER_S = 50.0  #: s: after this time gamma must stay below the no-zoom limit
REPO = Path(__file__).resolve().parents[2]
MANOEUVRE_FILE = REPO / "problems" / "hill_martin_manoeuvre.toml"

#: target name -> (lo, hi, unit); one band per quantity (requirements from the report, section 6.2
#: and Table 1; the port spin carries the same bands, its heading mirrored)
MANOEUVRE_BANDS = {
    "entry_max_speed_kt": (-math.inf, 95.0),
    "entry_min_speed_kt": (65.0, 85.0),
    "entry_time_to_alpha40_s": (-math.inf, 12.0),
    "spin_alpha_deg": (46.0, 51.0),
    "spin_omega_star": (0.33, 0.39),
    "spin_period_s": (2.1, 2.5),
    "recovery_time_s": (-math.inf, 4.0),
    "peak_speed_after_anti_spin_s": (0.0, math.inf),
    "peak_speed_kt": (190.0, 250.0),
    "max_gamma_after_50s_deg": (-math.inf, 15.0),
    "abs_final_gamma_deg": (-math.inf, 20.0),
    "heading_change_deg": (15.0, 75.0),
    "altitude_lost_ft": (7500.0, 10500.0),
}
TABLE1_BANDS = {
    "alpha_deg": (46.0, 52.0), "omega_star": (0.30, 0.38), "V_mps": (42.0, 48.0),
    "beta_deg": (-7.0, -3.0), "Rs_m": (0.8, 1.5), "stable": (1.0, 1.0),
}
GLIDE_BANDS = {"alpha_deg": (7.0, 9.5), "gamma_deg": (-7.5, -5.5), "de_deg": (-4.0, -1.5)}
#: the glide's small lateral trims with the report's signs (report: da -1.9, dr +1.8 deg): the
#: rigging asymmetry of the report's aircraft rolls it to port in the glide
GLIDE_LATERAL_BANDS = {"da_deg": (-4.0, 0.0), "dr_deg": (0.0, 4.0)}
#: scale of a violation where a band is one-sided or very narrow (same unit as the band)
SCALES = {"da_deg": 2.0, "dr_deg": 2.0, "entry_max_speed_kt": 10.0, "entry_time_to_alpha40_s": 4.0, "recovery_time_s": 1.0,
          "peak_speed_after_anti_spin_s": 5.0, "max_gamma_after_50s_deg": 10.0,
          "abs_final_gamma_deg": 10.0, "stable": 1.0}
QUIET_SCALE = 0.1  #: rad/s: scale of the recovery band's violation, measured by the quiet-window rate
FAIL = 10.0  #: violation (in band widths) of a target that could not be computed (no spin, no mode);
#: also the cap of any one violation


def band_scale(name, band):
    """The unit of a band's violations: its width, or ``SCALES`` where it is one-sided or narrow."""
    lo, hi = band
    return SCALES.get(name, hi - lo if np.isfinite(hi - lo) and hi > lo else 1.0)


def band_violation(name, value, band, scale=None):
    """Violation of ``value`` outside ``band`` in units of ``scale`` (default: the band's
    :func:`band_scale`)."""
    lo, hi = band
    if value is None or not np.isfinite(value):
        return FAIL
    scale = band_scale(name, band) if scale is None else scale
    return float(min(FAIL, max(0.0, lo - value, value - hi) / scale))


def tightened(name, band, margin):
    """``band`` with each finite end moved inwards by ``margin`` of its :func:`band_scale` (a band
    that is one value, such as the mode's stability, stays as it is)."""
    lo, hi = band
    if margin == 0.0 or lo == hi:
        return band
    d = margin * band_scale(name, band)
    return (lo + d if np.isfinite(lo) else lo, hi - d if np.isfinite(hi) else hi)


def quiet_rate(t, Omega, t_from, within_s, hold_s):
    """The least, over the windows ``[t0, t0 + hold_s]`` that start at a sample ``t0`` with
    ``0 <= t0 - t_from <= within_s`` and end inside the record, of the largest ``|Omega|`` in the
    window (rad/s); None if no window fits.

    The spin counts as recovered within ``within_s`` of ``t_from`` (|Omega| below a rate, held
    ``hold_s``) exactly when this is below that rate."""
    t, a = np.asarray(t), np.abs(np.asarray(Omega))
    starts = np.nonzero((t >= t_from) & (t - t_from <= within_s) & (t + hold_s <= t[-1]))[0]
    if starts.size == 0:
        return None
    return float(min(a[(t >= t[k]) & (t <= t[k] + hold_s)].max() for k in starts))


def recovery_violation(quiet, rate):
    """Violation of the recovery band from the quiet-window rate ``quiet`` (rad/s), in QUIET_SCALE:
    0 exactly when ``quiet`` is below ``rate`` (the band met)."""
    if quiet is None or not np.isfinite(quiet):
        return FAIL
    return 0.0 if quiet < rate else float(min(FAIL, max(quiet - rate, 1e-12) / QUIET_SCALE))


def port_problem(problem_dict):
    """The manoeuvre with every rudder sign swapped (pro-spin dr > 0, anti-spin dr < 0)."""
    cfg = dict(problem_dict)
    events = []
    for e in cfg["events"]:
        e = dict(e)
        if isinstance(e.get("dr_deg"), (int, float)) and not isinstance(e.get("dr_deg"), bool):
            e["dr_deg"] = -e["dr_deg"]
        if "label" in e:
            e["label"] = e["label"] + " (port)"
        events.append(e)
    cfg["events"] = events
    cfg["title"] = str(cfg.get("title", "")) + " (port: rudder signs swapped)"
    return cfg


def manoeuvre_metrics(traj, summary, sign=1.0):
    """Every manoeuvre target's value from a trajectory and its :func:`run_manoeuvre` summary.

    ``sign`` is +1 for the starboard manoeuvre, -1 for the port one (heading change and Omega*
    are reported in the spin's own direction, so the same bands apply).
    """
    t, V = traj.t, traj.column("V")
    alpha, gamma = traj.column("alpha"), traj.column("gamma")
    psi = np.unwrap(traj.column("psi"))
    om = traj.column("omega_star")
    t_pro, t_anti = summary["stall_time_s"], summary["anti_spin_time_s"]
    out = {}
    after = np.nonzero((t >= t_pro) & (alpha > ENTRY_ALPHA))[0]
    t40 = float(t[after[0]]) if after.size else None
    end = t40 if t40 is not None else t_anti
    entry = (t >= t_pro) & (t <= end)
    out["entry_time_to_alpha40_s"] = None if t40 is None else t40 - t_pro
    out["entry_max_speed_kt"] = float(V[entry].max() / KT)
    out["entry_min_speed_kt"] = float(V[entry].min() / KT)
    win = (t >= t_anti - SPIN_WINDOW_S) & (t <= t_anti)
    turns = sign * (psi[win][-1] - psi[win][0]) / (2 * np.pi)
    out["spin_turns_in_window"] = float(turns)
    out["spin_alpha_deg"] = float(alpha[win].mean() / DEG)
    out["spin_omega_star"] = float(sign * om[win].mean())
    out["spin_period_s"] = float(SPIN_WINDOW_S / turns) if turns > 0.5 else None
    out["recovery_time_s"] = summary["recovery_time_s"]
    out["recovery_quiet_Omega_radps"] = quiet_rate(t, traj.column("Omega"), t_anti,
                                                   MANOEUVRE_BANDS["recovery_time_s"][1],
                                                   summary["recovery_hold_s"])
    out["recovery_Omega_threshold_radps"] = float(summary["recovery_Omega_threshold_radps"])
    k = int(np.argmax(V))
    out["peak_speed_kt"] = float(V[k] / KT)
    out["peak_speed_time_s"] = float(t[k])
    out["peak_speed_after_anti_spin_s"] = float(t[k] - t_anti)
    late = t > NO_ZOOM_AFTER_S
    out["max_gamma_after_50s_deg"] = float(gamma[late].max() / DEG) if late.any() else None
    out["abs_final_gamma_deg"] = float(abs(gamma[-1]) / DEG)
    dpsi = sign * (psi[-1] - psi[0]) / DEG
    out["heading_change_deg"] = float((dpsi + 180.0) % 360.0 - 180.0)
    out["altitude_lost_ft"] = float(summary["altitude_lost_ft"])
    out["stall_time_s"] = float(t_pro)
    out["anti_spin_time_s"] = float(t_anti)
    return out


def _score(values, bands, prefix, margin=0.0):
    """``{prefix + name: {value, lo, hi, violation, search_violation}}``: ``violation`` against the
    band itself, ``search_violation`` against the band tightened by ``margin`` (what the search's
    objective sums)."""
    rows = {}
    for name, band in bands.items():
        v = values.get(name)
        if name == "recovery_time_s" and "recovery_quiet_Omega_radps" in values:
            rate = values["recovery_Omega_threshold_radps"]
            violation = recovery_violation(values["recovery_quiet_Omega_radps"], rate)
            searched = recovery_violation(values["recovery_quiet_Omega_radps"], rate - margin * QUIET_SCALE)
        else:
            violation = band_violation(name, v, band)
            searched = band_violation(name, v, tightened(name, band, margin), band_scale(name, band))
        rows[prefix + name] = {"value": v, "lo": band[0], "hi": band[1], "violation": violation,
                               "search_violation": searched}
    return rows


# -------------------------------------------------------------------------------------------
# building a table aircraft from a parameter set
# -------------------------------------------------------------------------------------------
def table_aircraft(params, base="wamira_like", alpha_deg=None):
    """An :class:`~spin_ocp.aircraft.Aircraft` whose tables are the strip model ``params`` run
    through the synthetic tunnel and the report's processing (in a temporary folder; nothing is
    written to the shipped tables). ``alpha_deg``: the tunnel's alpha grid (default: the synthetic
    tunnel's, ``wamira_like.default_alpha_grid()``). Mass, geometry and limits are those of ``base``; the c.g.
    (``xcg_cbar``) and the moments of inertia are those of ``params``."""
    from ..aerodata.processing import process
    from ..aircraft import load_aircraft
    from .wamira_like import write_raw_runs

    ac = load_aircraft(base)
    with tempfile.TemporaryDirectory(prefix="spin-ocp-cal-") as d:
        write_raw_runs(Path(d), params, alpha_deg=alpha_deg)
        db, _ = process(Path(d))
    ac = dataclasses.replace(ac, mass=dataclasses.replace(
        ac.mass, xcg_cbar=params.cg_frac_cbar, Ixx=params.Ixx_kgm2, Iyy=params.Iyy_kgm2, Izz=params.Izz_kgm2))
    ac.__dict__["database"] = db  # the cached_property slot: this instance flies these tables
    return ac


def glide_values(model):
    """90 kt TAS, 10 000 ft, zero-thrust glide trim of the tables: alpha, gamma, de (deg)."""
    from ..trim import rectilinear_trim

    tr = rectilinear_trim(model, 90 * KT, 10000 * FT, 0.0)
    j = tr.to_json()
    return {k: j.get(k) for k in ("alpha_deg", "gamma_deg", "de_deg", "dr_deg", "da_deg")}


def table1_values(model):
    """The flat mode at de = dr = -25 deg, da = 0, 10 000 ft: the found mode nearest alpha 49 deg
    (any mode in 40..70 deg), its alpha, Omega*, V, beta, R_s and stability (1 stable, 0 not)."""
    from ..spin.modes import find_spin_modes

    u = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
    modes = find_spin_modes(model, u, 10000 * FT)
    flat = [m for m in modes if 40 * DEG <= m.alpha <= 70 * DEG]
    out = {"all_modes": [{"alpha_deg": m.alpha / DEG, "omega_star": m.omega_star, "stable": m.stable,
                          "max_re": float(max(e.real for e in m.eigenvalues))} for m in modes]}
    if not flat:
        return out
    m = min(flat, key=lambda m: abs(m.alpha - 49 * DEG))
    out.update({"alpha_deg": m.alpha / DEG, "omega_star": m.omega_star, "V_mps": m.V,
                "beta_deg": m.beta / DEG, "Rs_m": m.Rs, "stable": 1.0 if m.stable else 0.0,
                "max_re": float(max(e.real for e in m.eigenvalues))})
    return out


def fly(aircraft, port=False, problem_file=MANOEUVRE_FILE, rtol=None, max_num_steps=200000):
    """Fly the report's manoeuvre (``port``: rudder signs swapped) on ``aircraft``; returns
    ``(trajectory, summary, metrics)``. ``rtol`` overrides the problem file's tolerance."""
    import tomllib

    from ..manoeuvre import parse_manoeuvre, run_manoeuvre

    cfg = tomllib.loads(Path(problem_file).read_text())
    if port:
        cfg = port_problem(cfg)
    if rtol is not None:
        cfg["rtol"] = rtol
    problem = parse_manoeuvre(cfg, str(problem_file))
    traj, summary = run_manoeuvre(problem, aircraft=aircraft, max_num_steps=max_num_steps)
    return traj, summary, manoeuvre_metrics(traj, summary, sign=-1.0 if port else 1.0)


def recovery_histories(params, alpha_deg=None):
    """|Omega| (rate about the flight path, rad/s) through the recovery of ``params``' manoeuvre,
    flown both ways at the problem file's tolerance: ``{"stbd"|"port": {"t_s", "Omega_abs_radps",
    "anti_spin_time_s", "recovery_time_s", "recovery_quiet_Omega_radps", "recovery_limit_s",
    "recovery_Omega_threshold_radps"}}``."""
    ac = table_aircraft(params, alpha_deg=alpha_deg)
    out = {}
    for direction, port in (("stbd", False), ("port", True)):
        traj, summary, met = fly(ac, port=port)
        out[direction] = {"t_s": traj.t, "Omega_abs_radps": np.abs(traj.column("Omega")),
                          "anti_spin_time_s": met["anti_spin_time_s"],
                          "recovery_time_s": met["recovery_time_s"],
                          "recovery_quiet_Omega_radps": met["recovery_quiet_Omega_radps"],
                          "recovery_limit_s": MANOEUVRE_BANDS["recovery_time_s"][1],
                          "recovery_Omega_threshold_radps": met["recovery_Omega_threshold_radps"]}
    return out


SEARCH_RTOL = 1e-6  #: integration tolerance during the search (the problem file's 1e-8 for the result)
SEARCH_MAX_STEPS = 20000  #: CVODES steps per 10 s chunk during the search (a tumbling case gives up)


#: the targets a usable set must meet: the glide trim and every Table-1 band (the flat mode
#: stable). A set that misses any of them is REJECTED: its objective is ``REJECTED`` plus the
#: squared violations of these targets (so the search still sees the way back), and its
#: manoeuvres are not flown. "The recovery OCP converges" is checked on the final set only
#: (``spin-ocp recover``; far too costly per evaluation).
HARD_TARGETS = tuple(f"glide.{k}" for k in GLIDE_BANDS) + tuple(f"table1.{k}" for k in TABLE1_BANDS)
#: larger than any feasible objective (every soft target failed: 28 x FAIL**2 = 2 800)
REJECTED = 10000.0


def evaluate(params, base="wamira_like", aircraft=None, with_modes=True, rtol=None, early_stop=False,
             alpha_deg=None, hard=True, margin=0.0):
    """Every target for the strip-model parameter set ``params``.

    Returns ``{"objective": float, "targets": {name: {value, lo, hi, violation}}, "rejected": bool,
    "wall_time_s", "details": {...}}``. Order: tables (``alpha_deg``: the tunnel's alpha grid),
    glide trim, Table-1 modes, then the manoeuvre starboard and port. With ``hard`` a set missing a
    :data:`HARD_TARGETS` band is rejected there (objective :data:`REJECTED` + the hard violations
    squared; the manoeuvre targets count as failed). Otherwise the objective is the sum of squared
    violations (band widths) of the bands tightened by ``margin`` (:func:`tightened`; the recovery
    rate's threshold lowered by ``margin`` x ``QUIET_SCALE``), so a search with ``margin`` > 0 prefers
    sets inside the bands to sets on their edges; each target's ``violation`` is against the band
    itself. ``rtol`` overrides the manoeuvre's integration tolerance; with
    ``early_stop`` a starboard manoeuvre that never reaches alpha 40 deg skips the port flight.
    Moments of inertia in ``params`` that no rigid body has (:meth:`StripParameters.inertia_problem`)
    are rejected before anything is built, whatever ``hard`` (a given ``aircraft`` keeps its own).
    """
    from ..dynamics import SpinModel
    from ..errors import SpinOcpError

    t0 = time.perf_counter()
    unphysical = params.inertia_problem() if aircraft is None else None
    if unphysical is not None:  # no rigid body: rejected unflown, every target failed
        failed = {}
        for bands, prefix in ((GLIDE_BANDS, "glide."), (GLIDE_LATERAL_BANDS, "glide."),
                              (TABLE1_BANDS, "table1."), (MANOEUVRE_BANDS, "stbd."), (MANOEUVRE_BANDS, "port.")):
            failed.update(_score({}, bands, prefix))
        return {"objective": REJECTED + float(sum(failed[k]["violation"] ** 2 for k in HARD_TARGETS)),
                "targets": failed, "details": {"inertia.error": unphysical}, "rejected": True,
                "wall_time_s": time.perf_counter() - t0}
    ac = table_aircraft(params, base, alpha_deg=alpha_deg) if aircraft is None else aircraft
    model = SpinModel(ac)
    targets, details = {}, {}
    try:
        g = glide_values(model)
    except SpinOcpError as exc:
        g = {}
        details["glide.error"] = str(exc)
    targets.update(_score(g, GLIDE_BANDS, "glide.", margin))
    targets.update(_score(g, GLIDE_LATERAL_BANDS, "glide.", margin))
    details["glide"] = g
    rejected = hard and any(targets[k]["violation"] > 0 for k in HARD_TARGETS if k in targets)
    if with_modes and not rejected:
        t1 = table1_values(model)
        targets.update(_score(t1, TABLE1_BANDS, "table1.", margin))
        details["table1"] = t1
        rejected = hard and any(targets[k]["violation"] > 0 for k in HARD_TARGETS)
    elif with_modes:
        targets.update(_score({}, TABLE1_BANDS, "table1."))
    hopeless = rejected
    for port, prefix in ((False, "stbd."), (True, "port.")):
        met = {}
        if not hopeless:
            try:
                _, summary, met = fly(ac, port=port, rtol=rtol,
                                      max_num_steps=SEARCH_MAX_STEPS if early_stop else 200000)
            except (SpinOcpError, RuntimeError) as exc:
                details[prefix + "error"] = str(exc)
        targets.update(_score(met, MANOEUVRE_BANDS, prefix, margin))
        details[prefix + "metrics"] = met
        hopeless = hopeless or (early_stop and met.get("entry_time_to_alpha40_s") is None)
    if rejected:
        obj = REJECTED + float(sum(targets[k]["violation"] ** 2 for k in HARD_TARGETS if k in targets))
    else:
        obj = float(sum(r["search_violation"] ** 2 for r in targets.values()))
    return {"objective": obj, "targets": targets, "details": details, "rejected": bool(rejected),
            "wall_time_s": time.perf_counter() - t0}
