"""Exact sensitivities of a spin mode to every node value of every table (implicit-function theorem).

At a spin mode z* = (V, alpha, beta, Omega, theta, phi) the trim residual r(z, p) vanishes, with
p the table coefficients (:mod:`.parametric`). For a mode quantity q(z):

    dq/dp = dq/dz dz/dp,   dz/dp = -(dr/dz)^-1 dr/dp       =>   dq/dp = -(w^T dr/dp),  w = (dr/dz)^-T (dq/dz)^T

so one reverse sweep of r per quantity gives the derivative with respect to all coefficients at
once. The real part of the least-damped eigenvalue lambda of A = df8/dy (the full dynamics, alpha-dot
loop active, at y8(z*)) changes by d lambda = u^H dA v / (u^H v) (u, v left and right eigenvectors),
with dA the total derivative: partial in p plus partial in y through dz/dp. Node values v reach p
through the linear map of :class:`.parametric.ParametricTables`; its transpose turns d/dp into d/dv.
Derivatives are per unit of the node's coefficient (SI: rad, m/s, m, 1/s).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

from ..errors import ConvergenceError
from ..units import rad2deg
from .parametric import QUANTITIES, ParametricSpin, quantity_function, reduced_state

QUANTITY_NAMES = tuple(q for q, _ in QUANTITIES)
ANGLE_QUANTITIES = ("alpha", "beta")


@dataclass
class ModeSensitivity:
    """Values and node-value derivatives of one spin mode's quantities (SI)."""

    mode: object                       #: the :class:`~spin_ocp.spin.trim.SpinMode`
    z: np.ndarray                      #: trim point used (6)
    values: dict                       #: quantity -> value (SI)
    eigenvalue: complex                #: the least-damped eigenvalue (of the parametric model's A)
    derivatives: dict                  #: table -> array (n_quantities, *node_shape), SI per unit coefficient
    dp: np.ndarray                     #: d quantity / d p, shape (n_quantities, n_p)
    timings_s: dict = field(default_factory=dict)

    def of(self, quantity):
        """dict table -> derivative array (node_shape) of one quantity."""
        i = QUANTITY_NAMES.index(quantity)
        return {t: d[i] for t, d in self.derivatives.items()}


class SensitivityEngine:
    """CasADi objects of the parametric model of one aircraft (build once, reuse for every mode)."""

    def __init__(self, aircraft, parametric=None):
        self.aircraft = aircraft
        self.ps = parametric or ParametricSpin(aircraft)
        self.tables = self.ps.tables
        self.p_nominal = ca.DM(self.tables.nominal)
        self.q = quantity_function(aircraft)
        zs = ca.MX.sym("z", 6)
        self.y8_of_z = ca.Function("y8_of_z", [zs], [reduced_state(zs), ca.jacobian(reduced_state(zs), zs)])
        t0 = time.perf_counter()
        for f in ("residual_jacobian", "residual_vjp", "f8", "eigen_gradient"):  # build once, up front
            getattr(self.ps, f)
        self.build_time_s = time.perf_counter() - t0  #: CasADi Function construction (once per aircraft)

    # ---- trims and eigenvalues with any tables ------------------------------------------------
    def retrim(self, z0, u, altitude_m, p=None, tol=1e-13, max_steps=30):
        """Newton on the parametric trim residual from z0; returns (z, scaled residual norm).

        Raises :class:`ConvergenceError` if the residual stays above 1e-9 (no spin mode nearby).
        """
        p = self.p_nominal if p is None else p
        z = np.array(z0, float)
        r, J = (np.asarray(a, float) for a in self.ps.residual_jacobian(z, u, altitude_m, p))
        norm = np.linalg.norm(r)
        for _ in range(max_steps):
            if norm <= tol:
                break
            step = np.linalg.solve(J, -r.ravel())
            lam = 1.0
            while lam > 1e-3:  # backtracking on the residual norm
                zn = z + lam * step
                rn, Jn = (np.asarray(a, float) for a in self.ps.residual_jacobian(zn, u, altitude_m, p))
                if np.all(np.isfinite(rn)) and np.linalg.norm(rn) < norm:
                    break
                lam *= 0.5
            else:
                break
            z, r, J, norm = zn, rn, Jn, np.linalg.norm(rn)
        if not norm <= 1e-9:
            raise ConvergenceError(f"spin re-trim with the given tables did not converge (scaled residual "
                                   f"{norm:.2e} > 1e-9): the mode may not exist for these tables")
        return z, float(norm)

    def eigen(self, z, u, altitude_m, p=None):
        """(eigenvalues, A) of the reduced full dynamics at the trim z."""
        p = self.p_nominal if p is None else p
        y8 = np.asarray(self.y8_of_z(z)[0], float).ravel()
        A = np.asarray(self.ps.f8(y8, u, altitude_m, p)[1], float)
        return np.linalg.eigvals(A), A

    def quantities(self, z, u, altitude_m, p=None, track=None):
        """Values of QUANTITIES at z; eig_re is that of the least-damped eigenvalue (or of the one
        nearest ``track``, a complex number), returned with it: (dict, eigenvalue)."""
        q = np.asarray(self.q(z)[0], float).ravel()
        ev, _ = self.eigen(z, u, altitude_m, p)
        lam = ev[np.argmax(ev.real)] if track is None else ev[np.argmin(np.abs(ev - track))]
        vals = dict(zip(QUANTITY_NAMES[:-1], q))
        vals["eig_re"] = float(lam.real)
        return vals, complex(lam)

    # ---- the sensitivities --------------------------------------------------------------------
    def eigen_row(self, z, u, altitude_m, A):
        """(lambda, d Re(lambda)/dz (6), partial d Re(lambda)/dp (n_p)) of the least-damped eigenvalue."""
        ev, vl, vr = scipy.linalg.eig(A, left=True, right=True)
        i = int(np.argmax(ev.real))
        w, v = vl[:, i], vr[:, i]
        K = np.real(np.outer(np.conj(w), v) / (np.conj(w) @ v))
        y8, dy8 = (np.asarray(a, float) for a in self.y8_of_z(z))
        gy, gp = self.ps.eigen_gradient(y8.ravel(), u, altitude_m, self.p_nominal, ca.DM(K))
        return complex(ev[i]), np.asarray(gy, float).ravel() @ dy8, np.asarray(gp, float).ravel()

    def mode_sensitivity(self, mode) -> ModeSensitivity:
        """Derivatives of one mode's quantities with respect to every table node value."""
        u, h = np.asarray(mode.u, float), float(mode.altitude_m)
        t0 = time.perf_counter()
        z, _ = self.retrim(mode.z, u, h)
        t1 = time.perf_counter()
        _, Jz = (np.asarray(a, float) for a in self.ps.residual_jacobian(z, u, h, self.p_nominal))
        qv, Qz = (np.asarray(a, float) for a in self.q(z))
        _, A = self.eigen(z, u, h)
        lam, gz, gp = self.eigen_row(z, u, h, A)
        G = np.vstack([Qz, gz])                                   # (6 quantities, 6 unknowns)
        W = np.linalg.solve(Jz.T, G.T)                            # (6 residuals, 6 quantities)
        dp = -np.asarray(self.ps.residual_vjp(z, u, h, self.p_nominal, ca.DM(W)), float).T
        dp[-1] += gp
        t2 = time.perf_counter()
        derivs = self.tables.node_gradients(dp)
        t3 = time.perf_counter()
        values = dict(zip(QUANTITY_NAMES[:-1], qv.ravel()))
        values["eig_re"] = lam.real
        return ModeSensitivity(mode, z, values, lam, derivs, dp,
                               {"retrim_s": t1 - t0, "ift_s": t2 - t1, "node_map_s": t3 - t2, "total_s": t3 - t0})

    def finite_difference(self, sens, table, index, step=1e-4):
        """Central difference of every quantity for one node (table, index tuple) by re-trims.

        Perturbs the node value by +-step, rebuilds p through the same node-to-coefficient map,
        re-trims from the nominal z and tracks the eigenvalue; returns an array (n_quantities).
        """
        u, h = np.asarray(sens.mode.u, float), float(sens.mode.altitude_m)
        out = []
        for s in (step, -step):
            vals = self.tables.nominal_values[table].copy()
            vals[tuple(index)] += s
            p = ca.DM(self.tables.parameters({table: vals}))
            z, _ = self.retrim(sens.z, u, h, p)
            q, _ = self.quantities(z, u, h, p, track=sens.eigenvalue)
            out.append([q[n] for n in QUANTITY_NAMES])
        return (np.array(out[0]) - np.array(out[1])) / (2 * step)


# ---- node bookkeeping -------------------------------------------------------------------------
def node_coordinates(layout, index):
    """Coordinates of a node (SI/rad) as a dict with unit-suffixed keys in degrees, and its coefficient."""
    out = {}
    for ax, i in zip(layout.axes, index[:-1]):
        v = float(layout.breakpoints[layout.axes.index(ax)][i])
        out[ax if ax == "omega_star" else f"{ax}_deg"] = round(v if ax == "omega_star" else rad2deg(v), 9)
    return out, layout.outputs[index[-1]]


def excluded_mask(tables, table):
    """Nodes that are not data: the aileron increment at da = 0 is zero by definition."""
    lay = tables.layouts[table]
    mask = np.zeros(lay.node_shape, bool)
    if table == "aileron":
        mask[np.abs(lay.breakpoints[0]) < 1e-12] = True
    return mask


def quantity_scale(quantity):
    """(factor, unit label) turning an SI derivative into the reported unit per unit coefficient."""
    if quantity in ANGLE_QUANTITIES:
        return rad2deg(1.0), "deg"
    return 1.0, dict(QUANTITIES)[quantity] or "1"


def top_nodes(sens, tables, quantity, n=20):
    """The ``n`` nodes with the largest |d quantity / d node value| (data nodes only), as dicts."""
    factor, unit = quantity_scale(quantity)
    rows = []
    for table, d in sens.of(quantity).items():
        d = np.where(excluded_mask(tables, table), 0.0, d)
        flat = np.argsort(-np.abs(d), axis=None)[:n]
        for k in flat:
            idx = np.unravel_index(k, d.shape)
            coords, coef = node_coordinates(tables.layouts[table], idx)
            rows.append({"table": table, "coefficient": coef, **coords, "index": [int(i) for i in idx],
                         f"derivative_{unit}_per_unit": float(d[idx]) * factor,
                         "sign": int(np.sign(d[idx])), "abs": abs(float(d[idx]))})
    rows.sort(key=lambda r: -r["abs"])
    for rank, r in enumerate(rows[:n], 1):
        r["rank"] = rank
        del r["abs"]
    return rows[:n]


# ---- whole control settings and their outputs -------------------------------------------------
def spin_sensitivities(aircraft, u, altitude_m, engine=None, modes=None):
    """Every spin mode at controls ``u`` (rad, thrust N) and altitude (m) with its sensitivities.

    Modes come from :func:`spin_ocp.spin.modes.find_spin_modes` on the ordinary model unless given.
    Returns (list of :class:`ModeSensitivity`, engine).
    """
    from ..dynamics import SpinModel
    from ..spin.modes import find_spin_modes

    engine = engine or SensitivityEngine(aircraft)
    if modes is None:
        modes = find_spin_modes(SpinModel(aircraft), u, altitude_m)
    return [engine.mode_sensitivity(m) for m in modes], engine


def npz_arrays(results, tables):
    """Arrays for one .npz: node coordinates per table (deg / Omega*) and every derivative.

    Keys: ``<table>_<axis>_deg`` (``<table>_omega_star``), ``<table>_coefficients``;
    ``mode<i>_d<quantity>_<unit>__<table>`` with shape (*node_shape) in SI per unit coefficient;
    ``mode<i>_values`` in QUANTITY_NAMES order (SI), ``quantities``.
    """
    out = {"quantities": np.array([f"{q}_{u}" if u else q for q, u in QUANTITIES])}
    for name, lay in tables.layouts.items():
        for ax, bp in zip(lay.axes, lay.breakpoints):
            out[f"{name}_omega_star" if ax == "omega_star" else f"{name}_{ax}_deg"] = (
                bp if ax == "omega_star" else rad2deg(bp))
        out[f"{name}_coefficients"] = np.array(lay.outputs)
        out[f"{name}_excluded"] = excluded_mask(tables, name)
    for i, s in enumerate(results):
        out[f"mode{i}_values"] = np.array([s.values[q] for q in QUANTITY_NAMES])
        for j, (q, unit) in enumerate(QUANTITIES):
            for name, d in s.derivatives.items():
                out[f"mode{i}_d{q}{'_' + unit if unit else ''}__{name}"] = d[j]
    return out


def mode_summary(s):
    """JSON-ready values of one mode (degrees at the edge) and the sensitivity timings."""
    v = s.values
    return {"alpha_deg": rad2deg(v["alpha"]), "omega_star": v["omega_star"], "V_mps": v["V"],
            "beta_deg": rad2deg(v["beta"]), "Rs_m": v["Rs"], "eig_re_1ps": v["eig_re"],
            "eig_im_radps": abs(s.eigenvalue.imag), "stable": bool(v["eig_re"] < 0),
            "timings_s": s.timings_s}


def top_nodes_csv_rows(results, tables, n=20):
    """Rows (dicts) of the top-``n`` nodes of every mode and quantity, for one CSV."""
    rows = []
    for i, s in enumerate(results):
        for q in QUANTITY_NAMES:
            _, unit = quantity_scale(q)
            for r in top_nodes(s, tables, q, n):
                rows.append({"mode": i, "quantity": q, "rank": r["rank"], "table": r["table"],
                             "coefficient": r["coefficient"],
                             **{k: r.get(k, "") for k in ("de_deg", "dr_deg", "beta_deg", "da_deg",
                                                          "alpha_deg", "omega_star")},
                             "derivative_per_unit_coefficient": r[f"derivative_{unit}_per_unit"],
                             "derivative_unit": f"{unit} per unit coefficient", "sign": r["sign"]})
    return rows
