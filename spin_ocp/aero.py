"""Aerodynamic coefficient build-up (report eq. 6 and section 5).

    C = C_rb(de, dr, beta, alpha, Omega*) + dC(da, alpha, Omega*)          (Cx ... Cn)
    [Cl, Cm, Cn] += D(alpha, Omega*) @ [p0 b/2V, q0 cbar/2V, r0 b/2V]      (damping)

D is diagonal (Clp, Cmq, Cnr) by default, the full 3x3 matrix when the aircraft asks for it.
Any object with the three methods of :class:`TableAero` can stand in for it (the JSBSim
cross-check uses a linear model), so the dynamics do not depend on tables.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .aerodata.interpolants import build_interpolant
from .aerodata.tables import DAMPING_FULL, FORCE_MOMENT

XZ = (FORCE_MOMENT.index("Cx"), FORCE_MOMENT.index("Cz"))


def table_control_ranges(database):
    """Control ranges of a data base's tables, rad: {'de': (lo, hi), 'dr': ..., 'da': ...}."""
    de, dr = database.base_breakpoints[:2]
    da = database.aileron_breakpoints[0]
    return {"de": (de[0], de[-1]), "dr": (dr[0], dr[-1]), "da": (da[0], da[-1])}


class TableAero:
    """CasADi interpolants of a processed :class:`~spin_ocp.aerodata.database.AeroDatabase`.

    Built once per aircraft (``Aircraft.aero``); every method returns CasADi MX expressions.
    """

    def __init__(self, database, full_damping=False):
        db = database
        self.database = db
        self.full_damping = full_damping
        base_axes = ("de", "dr", "beta", "alpha", "omega_star")
        self.base = build_interpolant("C_rb", base_axes, db.base_breakpoints, db.base, FORCE_MOMENT)
        self.base_xz = build_interpolant("Cxz_rb", base_axes, db.base_breakpoints, db.base[..., XZ],
                                         ("Cx", "Cz"))
        ail_axes = ("da", "alpha", "omega_star")
        self.aileron = build_interpolant("dC_da", ail_axes, db.aileron_breakpoints, db.aileron, FORCE_MOMENT)
        self.aileron_xz = build_interpolant("dCxz_da", ail_axes, db.aileron_breakpoints,
                                            db.aileron[..., XZ], ("Cx", "Cz"))
        names = DAMPING_FULL if full_damping else ("Clp", "Cmq", "Cnr")
        idx = [DAMPING_FULL.index(n) for n in names]
        self.damping_table = build_interpolant("D", ("alpha", "omega_star"), db.damping_breakpoints,
                                               db.damping[..., idx], names)

    @property
    def control_ranges(self):
        """Table ranges of the controls, rad: {'de': (lo, hi), 'dr': ..., 'da': ...}."""
        return table_control_ranges(self.database)

    @property
    def max_lift_rate(self):
        """Largest |dC_L/dOmega*| over the table grid (base plus aileron increment), no unit."""
        db = self.database
        out = 0.0
        for arr, bp in ((db.base, db.base_breakpoints), (db.aileron, db.aileron_breakpoints)):
            al, om = bp[-2], bp[-1]
            CL = arr[..., 0] * np.sin(al)[:, None] - arr[..., 2] * np.cos(al)[:, None]
            out += float(np.abs(np.diff(CL, axis=-1) / np.diff(om)).max())
        return out

    def rotary(self, de, dr, da, beta, alpha, omega_star):
        """Rotary-balance coefficients plus aileron increment: (Cx, Cy, Cz, Cl, Cm, Cn), 6x1."""
        return self.base(de, dr, beta, alpha, omega_star) + self.aileron(da, alpha, omega_star)

    def rotary_at_controls(self, de, dr, da):
        """:meth:`rotary` at fixed numeric controls (rad), as ``g(beta, alpha, omega_star)``:
        the control axes contracted once (``TableInterpolant.fixed_leading``), same values."""
        g_base = self.base.fixed_leading(de, dr)
        g_ail = self.aileron.fixed_leading(da)
        return lambda beta, alpha, omega_star: g_base(beta, alpha, omega_star) + g_ail(alpha, omega_star)

    def rotary_xz(self, de, dr, da, beta, alpha, omega_star):
        """Only (Cx, Cz) of :meth:`rotary` (cheaper; for the alpha-dot iteration), 2x1."""
        return self.base_xz(de, dr, beta, alpha, omega_star) + self.aileron_xz(da, alpha, omega_star)

    def rotary_xz_in_omega(self, de, dr, da, beta, alpha):
        """(Cx, Cz) of :meth:`rotary` as a function of Omega* alone, the other inputs fixed.

        Exactly equal to :meth:`rotary_xz`, but the costly multi-dimensional part is evaluated
        once; each call of the returned ``g(omega_star)`` is a cheap 1-D B-spline.
        """
        g_base = self.base_xz.along_last_axis(de, dr, beta, alpha)
        g_ail = self.aileron_xz.along_last_axis(da, alpha)
        return lambda omega_star: g_base(omega_star) + g_ail(omega_star)

    def damping(self, alpha, omega_star):
        """Damping matrix, 3x3: rows Cl, Cm, Cn; columns p0 b/2V, q0 cbar/2V, r0 b/2V."""
        d = self.damping_table(alpha, omega_star)
        if self.full_damping:
            return ca.reshape(d, 3, 3).T
        return ca.diag(d)


def check_control_ranges(aero, limits, where="aircraft"):
    """Raise AircraftError if an aircraft control limit lies outside the table's control range."""
    from .errors import AircraftError

    for name, (lo, hi) in limits.items():
        tlo, thi = aero.control_ranges[name]
        if lo < tlo - 1e-9 or hi > thi + 1e-9:
            raise AircraftError(f"{where}: control limits of {name} [{np.degrees(lo):.3g}, {np.degrees(hi):.3g}] deg "
                             f"exceed the table range [{np.degrees(tlo):.3g}, {np.degrees(thi):.3g}] deg; "
                             "narrow the limits in aircraft.toml or extend the tables")
