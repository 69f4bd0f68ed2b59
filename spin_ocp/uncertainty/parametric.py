"""The spin model with its table values as parameters: B-spline coefficients in one MX vector.

Every table of the data base (base blocks, aileron increments, damping) is an interpolating
tensor-product B-spline of its *padded* node values (``aerodata.interpolants``). Padding and the
interpolation solve are both linear, axis by axis, so the coefficients are

    c = (A_1 (x) A_2 (x) ... (x) A_k (x) I_m) v,      A_i = S_i P_i  (n_padded_i x n_data_i)

with P_i the padding rows and S_i the interpolation solve on the padded axis; :class:`TableLayout`
builds each A_i by applying the interpolants' own ``pad_axis`` and ``make_interp_spline`` to an
identity matrix, so the map follows whatever those functions do.

Why not ``casadi.bspline`` with MX coefficients: in CasADi 3.8.2 its derivative with respect to
the coefficients is returned as zero (measured; ``tests/test_sensitivity.py`` keeps the check).
Here the spline is evaluated as an explicit contraction of the coefficient tensor with 1-D basis
vectors, ``B_i(x_i)`` (a ``casadi.bspline`` with identity coefficients, constant, so derivatives
in x are CasADi's own): linear in c, so every derivative in c is exact. The contraction runs from
the first axis to the last, which leaves Omega* (last) for the alpha-dot loop's 1-D evaluations.

:class:`ParametricTableAero` has the methods of :class:`spin_ocp.aero.TableAero` and can be handed
to :class:`spin_ocp.dynamics.SpinModel`; :class:`ParametricSpin` builds the trim residual and the
reduced dynamics as Functions of (..., p). The ordinary model is not touched.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
from scipy.interpolate import make_interp_spline

from ..aerodata.interpolants import PADDING, pad_axis
from ..aerodata.tables import DAMPING_FULL, FORCE_MOMENT
from ..frames import quaternion_from_euler
from ..spin.trim import residual_scales, spin_axis_body, state_from_spin

BASE_AXES = ("de", "dr", "beta", "alpha", "omega_star")
AILERON_AXES = ("da", "alpha", "omega_star")
DAMPING_AXES = ("alpha", "omega_star")
XZ = (FORCE_MOMENT.index("Cx"), FORCE_MOMENT.index("Cz"))


def axis_map(breakpoints, axis_name, pad=True):
    """(padded breakpoints, degree, knots, A) of one axis; A maps data node values to coefficients."""
    bp = np.asarray(breakpoints, float)
    n = len(bp)
    P = np.eye(n)
    if pad and axis_name in PADDING:
        offsets, length = PADDING[axis_name]
        bp, P = pad_axis(bp, np.eye(n), 0, offsets, length)
    degree = 3 if len(bp) >= 4 else 2
    spl = make_interp_spline(bp, np.eye(len(bp)), k=degree, axis=0)
    return bp, degree, np.asarray(spl.t, float), np.asarray(spl.c, float) @ P


@dataclass(frozen=True)
class TableLayout:
    """One table in the parameter vector: axes, node grid, per-axis maps, slice of p."""

    name: str                 #: 'base', 'aileron' or 'damping'
    axes: tuple               #: axis names, the last two (alpha, omega_star)
    outputs: tuple            #: coefficient names (last array axis)
    breakpoints: tuple        #: data node coordinates per axis (SI, rad)
    padded: tuple             #: padded breakpoints per axis
    degrees: tuple
    knots: tuple
    maps: tuple               #: A_i, shape (n_padded_i, n_data_i)
    offset: int               #: first index in p

    @property
    def node_shape(self):
        return tuple(len(b) for b in self.breakpoints) + (len(self.outputs),)

    @property
    def coef_shape(self):
        return tuple(len(b) for b in self.padded) + (len(self.outputs),)

    @property
    def size(self):
        return int(np.prod(self.coef_shape))

    @property
    def domain(self):
        return tuple((float(b[0]), float(b[-1])) for b in self.padded)

    def coefficients(self, values):
        """Node values (node_shape) -> coefficient tensor (coef_shape), C order."""
        c = np.asarray(values, float)
        for ax, A in enumerate(self.maps):
            c = np.moveaxis(np.tensordot(A, c, axes=(1, ax)), 0, ax)
        return c

    def node_gradient(self, grad_c):
        """Gradient with respect to the coefficients (coef_shape) -> with respect to the node values."""
        g = np.asarray(grad_c, float).reshape(self.coef_shape)
        for ax, A in enumerate(self.maps):
            g = np.moveaxis(np.tensordot(A.T, g, axes=(1, ax)), 0, ax)
        return g


def _layout(name, axes, breakpoints, outputs, offset):
    parts = [axis_map(b, a) for a, b in zip(axes, breakpoints)]
    return TableLayout(name, tuple(axes), tuple(outputs), tuple(np.asarray(b, float) for b in breakpoints),
                       tuple(p[0] for p in parts), tuple(p[1] for p in parts), tuple(p[2] for p in parts),
                       tuple(p[3] for p in parts), offset)


class ParametricTables:
    """The numeric side: the layouts of the three tables and the maps node values <-> p.

    ``values`` (dict name -> node array) default to the data base's own; p is
    [c_base; c_aileron; c_damping], each C-ordered over (axes..., outputs).
    """

    def __init__(self, database, full_damping=False):
        db = database
        self.database = db
        self.full_damping = full_damping
        self.damping_names = DAMPING_FULL if full_damping else ("Clp", "Cmq", "Cnr")
        idx = [DAMPING_FULL.index(n) for n in self.damping_names]
        base = _layout("base", BASE_AXES, db.base_breakpoints, FORCE_MOMENT, 0)
        ail = _layout("aileron", AILERON_AXES, db.aileron_breakpoints, FORCE_MOMENT, base.size)
        damp = _layout("damping", DAMPING_AXES, db.damping_breakpoints, self.damping_names,
                       base.size + ail.size)
        self.layouts = {"base": base, "aileron": ail, "damping": damp}
        self.nominal_values = {"base": np.asarray(db.base, float), "aileron": np.asarray(db.aileron, float),
                               "damping": np.asarray(db.damping, float)[..., idx]}
        self.size = base.size + ail.size + damp.size

    def parameters(self, values=None):
        """p (numpy, size ``self.size``) from node values (dict; missing tables nominal)."""
        values = dict(self.nominal_values, **(values or {}))
        return np.concatenate([lay.coefficients(values[n]).ravel() for n, lay in self.layouts.items()])

    @cached_property
    def nominal(self):
        """p of the data base's own tables."""
        return self.parameters()

    def node_gradients(self, grad_p):
        """Rows of d/dp (array (..., size)) -> dict table -> d/d(node values), shape (..., *node_shape)."""
        grad_p = np.asarray(grad_p, float)
        lead = grad_p.shape[:-1]
        out = {}
        for n, lay in self.layouts.items():
            g = grad_p[..., lay.offset:lay.offset + lay.size].reshape((-1,) + lay.coef_shape)
            out[n] = np.stack([lay.node_gradient(gi) for gi in g]).reshape(lead + lay.node_shape)
        return out


def _basis(x, knots, degree):
    """Column of the 1-D B-spline basis functions at x (MX), exact CasADi bspline."""
    n = len(knots) - degree - 1
    return ca.bspline(x, ca.DM(np.eye(n).ravel()), [list(knots)], [degree], n, {})


class ParametricTableAero:
    """The interface of :class:`spin_ocp.aero.TableAero` with coefficients from the MX vector ``p``."""

    def __init__(self, tables: ParametricTables):
        self.tables = tables
        self.database = tables.database
        self.full_damping = tables.full_damping
        self.p = ca.MX.sym("p", tables.size)

    # ---- table evaluation by contraction --------------------------------------------------
    def _coef(self, name):
        lay = self.tables.layouts[name]
        return self.p[lay.offset:lay.offset + lay.size]

    def _clamped(self, lay, ax, x):
        lo, hi = lay.domain[ax]
        return ca.fmin(ca.fmax(x, lo), hi)

    def _contract_leading(self, name, leading):
        """Contract all axes but the last: returns an (m x n_last) MX matrix of 1-D coefficients."""
        lay = self.tables.layouts[name]
        shape = lay.coef_shape
        c = self._coef(name)
        rest = lay.size
        for ax, x in enumerate(leading):
            n = shape[ax]
            rest //= n
            B = _basis(self._clamped(lay, ax, x), lay.knots[ax], lay.degrees[ax])
            # C order: axis ax is the slowest remaining index, so c = reshape(rest, n) columns
            c = ca.mtimes(ca.reshape(c, rest, n), B)
        return ca.reshape(c, shape[-1], shape[-2])

    def _last(self, name, coeffs, x, rows=None):
        lay = self.tables.layouts[name]
        k = len(lay.axes) - 1
        B = _basis(self._clamped(lay, k, x), lay.knots[k], lay.degrees[k])
        M = coeffs if rows is None else coeffs[list(rows), :]
        return ca.mtimes(M, B)

    def _table(self, name, *inputs, rows=None):
        return self._last(name, self._contract_leading(name, inputs[:-1]), inputs[-1], rows)

    # ---- the TableAero interface -----------------------------------------------------------
    @property
    def control_ranges(self):
        from ..aero import table_control_ranges

        return table_control_ranges(self.database)

    @property
    def max_lift_rate(self):
        """That of the nominal tables (it sets the alpha-dot iteration count, kept nominal)."""
        from ..aero import TableAero

        return TableAero.max_lift_rate.fget(self)

    def rotary(self, de, dr, da, beta, alpha, omega_star):
        return self._table("base", de, dr, beta, alpha, omega_star) + self._table("aileron", da, alpha, omega_star)

    def rotary_xz(self, de, dr, da, beta, alpha, omega_star):
        return (self._table("base", de, dr, beta, alpha, omega_star, rows=XZ)
                + self._table("aileron", da, alpha, omega_star, rows=XZ))

    def rotary_xz_in_omega(self, de, dr, da, beta, alpha):
        cb = self._contract_leading("base", (de, dr, beta, alpha))
        ca_ = self._contract_leading("aileron", (da, alpha))
        return lambda om: self._last("base", cb, om, XZ) + self._last("aileron", ca_, om, XZ)

    def damping(self, alpha, omega_star):
        d = self._table("damping", alpha, omega_star)
        if self.full_damping:
            return ca.reshape(d, 3, 3).T
        return ca.diag(d)


class ParametricSpin:
    """Trim residual and reduced dynamics of a model whose tables are the parameter vector p.

    ``residual(z, u, altitude, p)`` is :func:`spin_ocp.spin.trim.spin_residual_function`'s
    residual; ``f8(y, u, altitude, p)`` is :func:`spin_ocp.spin.modes.reduced_dynamics`' ydot and
    Jacobian A. Both equal the ordinary model's at ``p = tables.nominal`` (tested).
    """

    def __init__(self, aircraft, iterations=None):
        from ..dynamics import SpinModel

        self.aircraft = aircraft
        self.tables = ParametricTables(aircraft.database, full_damping=(aircraft.damping == "full"))
        self.aero = ParametricTableAero(self.tables)
        self.model = SpinModel(aircraft, aero=self.aero, iterations=iterations)
        self.p = self.aero.p

    def _xdot(self, x, u, steady):
        # SpinModel._terms is the model's one expression builder; the parametric aero stands in
        return self.model._terms(x, u, alpha_dot_override=0.0 if steady else None)["xdot"]

    @cached_property
    def residual_expressions(self):
        z, u, h = ca.MX.sym("z", 6), ca.MX.sym("u", 4), ca.MX.sym("altitude", 1)
        xdot = self._xdot(state_from_spin(z, h), u, steady=True)
        inertia = ca.DM(self.aircraft.mass.inertia)
        sc = residual_scales(self.aircraft)
        res = ca.vertcat(xdot[0] * sc[0], z[0] * xdot[1] * sc[1], z[0] * xdot[2] * sc[2],
                         ca.diag(ca.DM(sc[3:])) @ (inertia @ xdot[3:6]))
        return z, u, h, res

    @cached_property
    def residual(self) -> ca.Function:
        z, u, h, res = self.residual_expressions
        return ca.Function("spin_residual_p", [z, u, h, self.p], [res], ["z", "u", "altitude", "p"], ["res"])

    @cached_property
    def residual_jacobian(self) -> ca.Function:
        """(z, u, altitude, p) -> (res, d res/dz)."""
        z, u, h, res = self.residual_expressions
        return ca.Function("spin_residual_p_jz", [z, u, h, self.p], [res, ca.jacobian(res, z)])

    @cached_property
    def residual_vjp(self) -> ca.Function:
        """(z, u, altitude, p, W[6 x k]) -> (d res/dp)^T W, shape (n_p x k), by reverse mode."""
        z, u, h, res = self.residual_expressions
        W = ca.MX.sym("W", 6, len(QUANTITIES))
        return ca.Function("spin_residual_p_vjp", [z, u, h, self.p, W], [ca.jtimes(res, self.p, W, True)])

    @cached_property
    def f8_expressions(self):
        y, u, h = ca.MX.sym("y", 8), ca.MX.sym("u", 4), ca.MX.sym("altitude", 1)
        th, ph = y[6], y[7]
        x = ca.vertcat(y[0:6], quaternion_from_euler(ph, th, 0.0), 0.0, 0.0, h)
        xd = self._xdot(x, u, steady=False)
        p, q, r = y[3], y[4], y[5]
        ydot = ca.vertcat(xd[0:6], q * ca.cos(ph) - r * ca.sin(ph),
                          p + ca.tan(th) * (q * ca.sin(ph) + r * ca.cos(ph)))
        return y, u, h, ydot, ca.jacobian(ydot, y)

    @cached_property
    def f8(self) -> ca.Function:
        """(y, u, altitude, p) -> (ydot, A = d ydot/dy)."""
        y, u, h, ydot, A = self.f8_expressions
        return ca.Function("f8_p", [y, u, h, self.p], [ydot, A], ["y", "u", "altitude", "p"], ["ydot", "A"])

    @cached_property
    def eigen_gradient(self) -> ca.Function:
        """(y, u, altitude, p, K[8x8]) -> gradients of sum(K .* A) in y and in p (K: eigenvalue weights)."""
        y, u, h, ydot, A = self.f8_expressions
        K = ca.MX.sym("K", 8, 8)
        s = ca.sum1(ca.sum2(K * A))
        gy, gp = ca.gradient(s, y), ca.gradient(s, self.p)
        return ca.Function("eig_grad_p", [y, u, h, self.p, K], [gy, gp])


def reduced_state(z, lib=ca):
    """y8 = (V, alpha, beta, p, q, r, theta, phi) of the spin trim z = (V, alpha, beta, Omega, theta, phi)."""
    k = spin_axis_body(z[4], z[5], lib)
    if lib is ca:
        return ca.vertcat(z[0], z[1], z[2], z[3] * k[0], z[3] * k[1], z[3] * k[2], z[4], z[5])
    return np.array([z[0], z[1], z[2], z[3] * k[0], z[3] * k[1], z[3] * k[2], z[4], z[5]], float)


#: mode quantities with their SI unit (JSON/npz suffix); eig_re: real part of the least-damped eigenvalue
QUANTITIES = (("alpha", "rad"), ("omega_star", ""), ("V", "mps"), ("beta", "rad"), ("Rs", "m"), ("eig_re", "1ps"))


def quantity_function(aircraft) -> ca.Function:
    """(z) -> (alpha, omega_star, V, beta, Rs) and their Jacobian in z (5 x 6)."""
    z = ca.MX.sym("z", 6)
    V, al, be, Om = z[0], z[1], z[2], z[3]
    k = ca.vertcat(*spin_axis_body(z[4], z[5]))
    vhat = ca.vertcat(ca.cos(al) * ca.cos(be), ca.sin(be), ca.sin(al) * ca.cos(be))
    sig = ca.acos(ca.dot(k, vhat))
    b = aircraft.geometry.b_m
    q = ca.vertcat(al, Om * b / (2 * V), V, be, V * ca.sin(sig) / ca.fabs(Om))
    return ca.Function("mode_quantities", [z], [q, ca.jacobian(q, z)])
