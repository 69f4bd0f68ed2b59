"""Unit conversion: the only place where degrees, knots and feet meet SI.

Inside spin_ocp everything is SI and radians. Names at the edges carry their unit
(``alpha_deg``, ``speed_kt``, ``altitude_ft``).
"""

import math

DEG = math.pi / 180.0  #: radians per degree
KT = 1852.0 / 3600.0  #: metres per second per knot
FT = 0.3048  #: metres per foot
G0 = 9.80665  #: standard gravity, m/s^2
SLUG_FT2 = 1.3558179483314004  #: kg m^2 per slug ft^2
LB = 0.45359237  #: kg per pound (mass)
FT2 = FT * FT  #: m^2 per ft^2


def deg2rad(x):
    """Degrees to radians (works on floats and numpy arrays)."""
    return x * DEG


def rad2deg(x):
    """Radians to degrees."""
    return x / DEG


def kt2mps(x):
    """Knots to metres per second."""
    return x * KT


def mps2kt(x):
    """Metres per second to knots."""
    return x / KT


def ft2m(x):
    """Feet to metres."""
    return x * FT


def m2ft(x):
    """Metres to feet."""
    return x / FT
