"""One validation layer for every number entering spin_ocp: CLI arguments, problem-file keys, API arguments.

Each check returns the value as a float in SI units (radians, metres, m/s, newtons) or raises
:class:`~spin_ocp.errors.InputError` (or the subclass passed as ``error``) whose message is ONE
line naming the argument, its value and the allowed range, e.g.::

    --dr = nan deg: not a finite number; allowed: [-25, 25] deg (rudder travel of wamira_like)

The checks are cheap and run before anything is built or written, so a refused input costs
nothing and leaves no output behind (and never reaches CasADi, whose "NaN detected" warnings
come from evaluating with such inputs).

Physical ranges of the model (not of one aircraft):

- altitude: :data:`ALTITUDE_RANGE_M`, the ISA troposphere of :mod:`spin_ocp.atmosphere`;
- true airspeed: :data:`AIRSPEED_RANGE_MPS`, positive and below the sea-level speed of sound
  (the aerodynamic model has no compressibility);
- thrust: [0, the aircraft's ``[thrust] max_N``];
- control deflections: the aircraft's travel (``aircraft.toml [controls]``). With
  ``allow_outside_travel`` any deflection within :data:`MAX_DEFLECTION_RAD` is accepted (the
  tables are then extrapolated, saturating) and the check returns a note saying so, which the
  outputs carry (``outside_travel`` in the JSON summaries).
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import ControlLimitError, InputError
from .units import DEG, FT, KT

ALTITUDE_RANGE_M = (-500.0, 11000.0)  #: m: ISA troposphere (spin_ocp.atmosphere.H_MAX_M on top)
AIRSPEED_RANGE_MPS = (0.0, 340.0)  #: m/s, open at 0: below the sea-level speed of sound
MAX_DEFLECTION_RAD = 90 * DEG  #: largest deflection accepted even with allow_outside_travel
CONTROL_TITLES = {"de": "elevator", "dr": "rudder", "da": "aileron"}
TRAVEL_HINT = "or pass --allow-outside-travel (Python: allow_outside_travel=True) to use the tables' extrapolation"


def _fmt(v) -> str:
    try:
        return f"{float(v):.6g}"
    except (TypeError, ValueError):
        return repr(v)


def _interval(lo, hi, open_lo=False, open_hi=False, scale=1.0, unit="") -> str:
    a = "(" if open_lo or lo == -math.inf else "["
    b = ")" if open_hi or hi == math.inf else "]"
    return f"{a}{_fmt(lo / scale)}, {_fmt(hi / scale)}{b}" + (f" {unit}" if unit else "")


def refuse(name, shown, problem, allowed, error=InputError, value=None):
    """Raise ``error`` with the one-line message ``"{name} = {shown}: {problem}; allowed: {allowed}"``."""
    exc = error(f"{name} = {shown}: {problem}; allowed: {allowed}")
    exc.name, exc.value, exc.allowed = name, value, allowed
    raise exc


def number(name, value, lo=-math.inf, hi=math.inf, unit="", *, open_lo=False, open_hi=False, scale=1.0,
           error=InputError, note="") -> float:
    """``value * scale`` as a float if ``value`` is a finite real number inside ``[lo, hi]``.

    ``lo``, ``hi`` are in the units of ``value`` (``unit``, shown in the message); ``open_lo`` /
    ``open_hi`` exclude the end points; ``note`` is appended to the allowed range in the message.
    """
    allowed = _interval(lo, hi, open_lo, open_hi, unit=unit) + (f" ({note})" if note else "")
    shown = _fmt(value) + (f" {unit}" if unit else "")
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        refuse(name, repr(value), "not a number", allowed, error, value)
    v = float(value)
    if not math.isfinite(v):
        refuse(name, shown, "not a finite number", allowed, error, value)
    if v < lo or v > hi or (open_lo and v == lo) or (open_hi and v == hi):
        refuse(name, shown, "outside its range", allowed, error, value)
    return v * scale


def integer(name, value, lo, hi=None, error=InputError) -> int:
    """``value`` as an int if it is a whole number in ``[lo, hi]``."""
    allowed = f"a whole number >= {lo}" + (f" and <= {hi}" if hi is not None else "")
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
            value = int(value)
        else:
            refuse(name, _fmt(value), "not a whole number", allowed, error, value)
    if value < lo or (hi is not None and value > hi):
        refuse(name, _fmt(value), "outside its range", allowed, error, value)
    return int(value)


def altitude(name, value, unit="m", error=InputError) -> float:
    """Altitude in metres from ``value`` in ``unit`` ('m' or 'ft'), inside :data:`ALTITUDE_RANGE_M`."""
    scale = FT if unit == "ft" else 1.0
    lo, hi = ALTITUDE_RANGE_M
    return number(name, value, lo / scale, hi / scale, unit, scale=scale, error=error,
                  note="ISA troposphere of spin_ocp.atmosphere")


def airspeed(name, value, unit="m/s", error=InputError) -> float:
    """True airspeed in m/s from ``value`` in ``unit`` ('m/s' or 'kt'), inside :data:`AIRSPEED_RANGE_MPS`."""
    scale = KT if unit == "kt" else 1.0
    lo, hi = AIRSPEED_RANGE_MPS
    return number(name, value, lo / scale, hi / scale, unit, open_lo=True, scale=scale, error=error,
                  note="true airspeed, positive and below the speed of sound")


def thrust(aircraft, name, value, error=InputError) -> float:
    """Thrust in newtons inside [0, the aircraft's max_N]."""
    return number(name, value, 0.0, aircraft.thrust.max_N, "N", error=error,
                  note=f"thrust range of {aircraft.name}")


def control(aircraft, key, value, name=None, unit="rad", allow_outside_travel=False, error=ControlLimitError):
    """``(deflection_rad, note)`` of control ``key`` ('de', 'dr', 'da') given in ``unit`` ('rad' or 'deg').

    Inside the aircraft's travel ``note`` is None. Outside it the check refuses, unless
    ``allow_outside_travel``: then any deflection within :data:`MAX_DEFLECTION_RAD` passes and
    ``note`` says how far outside the travel it is.
    """
    name = name or key
    scale = DEG if unit == "deg" else 1.0
    lo, hi = aircraft.controls.limits[key]
    travel = f"{CONTROL_TITLES[key]} travel of {aircraft.name}"
    allowed = _interval(lo, hi, scale=DEG, unit="deg") + f" ({travel})"
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        refuse(name, repr(value), "not a number", allowed, error, value)
    v = float(value) * scale
    shown = f"{_fmt(value)} deg" if unit == "deg" else f"{_fmt(value)} rad ({_fmt(v / DEG)} deg)"
    if not math.isfinite(v):
        refuse(name, shown, "not a finite number", allowed, error, value)
    if lo - 1e-9 <= v <= hi + 1e-9:
        return v, None
    if not allow_outside_travel:
        refuse(name, shown, "outside its travel", f"{allowed}, {TRAVEL_HINT}", error, value)
    if abs(v) > MAX_DEFLECTION_RAD:
        refuse(name, shown, "beyond any deflection the model accepts", _interval(
            -MAX_DEFLECTION_RAD, MAX_DEFLECTION_RAD, scale=DEG, unit="deg"), error, value)
    return v, f"{key} = {_fmt(v / DEG)} deg is outside the {travel} {_interval(lo, hi, scale=DEG, unit='deg')}"


def controls(aircraft, u, names=("de", "dr", "da", "thrust"), unit="rad", allow_outside_travel=False):
    """``(u_SI, notes)``: a control vector (de, dr, da[, thrust]) checked; thrust defaults to 0.

    ``names`` are the names used in messages (e.g. ``("--de", "--dr", "--da", "--thrust-N")`` at
    the command line); ``notes`` lists the controls accepted outside their travel.
    """
    vals = list(u) if isinstance(u, (list, tuple)) else list(np.asarray(u).ravel())
    if len(vals) not in (3, 4):
        raise InputError(f"controls u = {u!r}: need (de, dr, da) or (de, dr, da, thrust_N); allowed: 3 or 4 numbers")
    out, notes = [], []
    for key, name, v in zip(("de", "dr", "da"), names, vals):
        rad, note = control(aircraft, key, v, name, unit, allow_outside_travel)
        out.append(rad)
        if note:
            notes.append(note)
    out.append(thrust(aircraft, names[3], vals[3]) if len(vals) == 4 else 0.0)
    return np.array(out, float), notes


def state(name, x, n=13, error=InputError) -> np.ndarray:
    """A state vector of ``n`` finite numbers (SI); refuses the first non-finite entry by index."""
    arr = np.asarray(x, dtype=float).ravel() if np.size(x) else np.zeros(0)
    if arr.size != n:
        raise error(f"{name}: {arr.size} numbers given; allowed: exactly {n} (the state layout of SpinModel)")
    bad = np.nonzero(~np.isfinite(arr))[0]
    if bad.size:
        refuse(f"{name}[{int(bad[0])}]", _fmt(arr[bad[0]]), "not a finite number", "finite numbers", error,
               arr[bad[0]])
    return arr
