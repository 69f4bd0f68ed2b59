"""International Standard Atmosphere (troposphere, 0-11 km), numpy- and CasADi-compatible."""

T0_K = 288.15  #: sea-level temperature
P0_PA = 101325.0  #: sea-level pressure
RHO0_KGPM3 = 1.225  #: sea-level density
LAPSE_KPM = 0.0065  #: temperature lapse rate, K/m
R_AIR = 287.05287  #: gas constant of air, J/(kg K)
GAMMA_AIR = 1.4
G0 = 9.80665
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
