"""International Standard Atmosphere (troposphere, 0-11 km), numpy- and CasADi-compatible.

The formulas below are the troposphere's and are not valid above :data:`H_MAX_M` (there the
temperature is constant, which they do not model); they extrapolate silently, so the edges of
the package (rectilinear trim, manoeuvre problem files) call :func:`check_altitude` on the
altitudes they are given. Altitudes below 0 m are accepted (the ISA troposphere extends below
sea level).
"""

import math

from .errors import SpinOcpError
from .units import FT, G0

T0_K = 288.15  #: sea-level temperature
P0_PA = 101325.0  #: sea-level pressure
RHO0_KGPM3 = 1.225  #: sea-level density
LAPSE_KPM = 0.0065  #: temperature lapse rate, K/m
R_AIR = 287.05287  #: gas constant of air, J/(kg K)
GAMMA_AIR = 1.4
_EXP = G0 / (LAPSE_KPM * R_AIR)  # ~5.2559
H_MAX_M = 11000.0  #: top of the troposphere; above it this model is not valid


def temperature(h):
    """Temperature, K, at geopotential altitude h (m)."""
    return T0_K - LAPSE_KPM * h


def density(h):
    """Air density, kg/m^3, at altitude h (m); works on floats, arrays and CasADi symbols."""
    return RHO0_KGPM3 * (temperature(h) / T0_K) ** (_EXP - 1.0)


def pressure(h):
    """Static pressure, Pa, at altitude h (m)."""
    return P0_PA * (temperature(h) / T0_K) ** _EXP


def speed_of_sound(h):
    """Speed of sound, m/s, at altitude h (m)."""
    return (GAMMA_AIR * R_AIR * temperature(h)) ** 0.5


def check_altitude(h, where="altitude", error=SpinOcpError):
    """Raise ``error`` (a :class:`~spin_ocp.errors.SpinOcpError` subclass) if the altitude ``h``
    (m, a float) is not finite or above :data:`H_MAX_M`, the top of this troposphere model;
    ``where`` names what is being checked. Returns ``h`` as a float otherwise (below 0 m is fine).
    """
    h = float(h)
    if not math.isfinite(h):
        raise error(f"{where}: altitude must be a finite number, got {h}")
    if h > H_MAX_M:
        raise error(
            f"{where}: altitude {h:.6g} m ({h / FT:.6g} ft) is above {H_MAX_M:g} m "
            f"({H_MAX_M / FT:.6g} ft), the top of the troposphere that spin_ocp.atmosphere models "
            f"(ISA 0-11 km); choose an altitude at or below {H_MAX_M:g} m")
    return h
