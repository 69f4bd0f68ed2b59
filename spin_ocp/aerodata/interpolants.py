"""Smooth CasADi B-spline interpolants of the data base, with defined out-of-range behaviour.

Inside the tested ranges each table is an interpolating tensor-product B-spline (degree 3 on
axes with at least 4 breakpoints, degree 2 on 3-breakpoint axes; never degree 1, whose exact
Hessian crashed CasADi 3.8.2). The spline coefficients are solved here, axis by axis (the
collocation system is a Kronecker product), and passed to ``casadi.bspline``; this is exact
and takes milliseconds where ``casadi.interpolant``'s own solve took minutes in 5-D.

Out of range. CasADi's B-spline returns 0 outside its knots; that never reaches the model:

1. *Padding* (the documented extrapolation). The state axes (alpha, beta, omega_star) are
   extended by a few nodes beyond the data, e.g. alpha to [-90, 180] deg. A padded value at a
   distance d beyond the edge is ``f_edge + s_edge * L * tanh(d / L)``: it leaves the edge with
   the data's one-sided slope ``s_edge`` and levels off smoothly within a saturation distance L
   (alpha 20 deg, beta 15 deg, omega_star 0.4). The spline runs through data and pads alike,
   so it continues the data smoothly (C2) and stays bounded.
2. *Holding* beyond the padded domain: inputs are clamped to it (``fmin``/``fmax``), so the
   coefficients are constant there. Only physically absurd states get there (|beta| > 90 deg).
Control axes are not padded: the aircraft's control limits must lie inside the table's
control breakpoints (checked when the aero model is built), so controls never leave them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.interpolate import make_interp_spline

from ..errors import TableError
from ..units import DEG
from .tables import MIN_BREAKPOINTS

#: axis -> (pad offsets beyond each edge, saturation distance L), SI units
PADDING = {
    "alpha": ((15 * DEG, 40 * DEG, 90 * DEG), 20 * DEG),
    "beta": ((10 * DEG, 30 * DEG, 80 * DEG), 15 * DEG),
    "omega_star": ((0.2, 0.6, 1.4), 0.4),
}


def pad_axis(breakpoints, values, axis, offsets, length):
    """Extend ``values`` along ``axis`` beyond both edges by the saturating linear rule."""
    bp = np.asarray(breakpoints, float)
    v = np.moveaxis(np.asarray(values, float), axis, 0)
    lo_slope = (v[1] - v[0]) / (bp[1] - bp[0])
    hi_slope = (v[-1] - v[-2]) / (bp[-1] - bp[-2])
    off = np.asarray(offsets, float)
    sat = length * np.tanh(off / length)
    lo = [v[0] - lo_slope * s for s in sat[::-1]]
    hi = [v[-1] + hi_slope * s for s in sat]
    new_bp = np.concatenate([bp[0] - off[::-1], bp, bp[-1] + off])
    new_v = np.concatenate([np.stack(lo), v, np.stack(hi)])
    return new_bp, np.moveaxis(new_v, 0, axis)


def spline_coefficients(breakpoints, values, degrees):
    """Knot vectors and coefficients of the interpolating tensor B-spline (values (..., m))."""
    coeffs, knots = np.asarray(values, float), []
    for ax, (bp, k) in enumerate(zip(breakpoints, degrees)):
        s = make_interp_spline(bp, coeffs, k=k, axis=ax)
        knots.append(np.asarray(s.t))
        coeffs = np.moveaxis(np.asarray(s.c), 0, ax)
    return knots, coeffs


@dataclass(frozen=True)
class TableInterpolant:
    """One table (several outputs on one grid) as a smooth CasADi function of its axes.

    ``axes`` names each input (``de``, ``dr``, ``da``, ``beta``, ``alpha``, ``omega_star``);
    ``breakpoints`` are the data's; ``domain`` is the (padded) region outside which inputs are
    held; ``function`` maps the stacked inputs (clamped) to the outputs.
    """

    name: str
    axes: tuple
    outputs: tuple
    breakpoints: tuple
    domain: tuple
    degrees: tuple
    function: ca.Function
    last_axis_coefficients: ca.Function  #: leading inputs -> B-spline coefficients along the last axis
    last_axis_knots: tuple
    #: knot vector of every axis (padded domain) and the coefficients, shape (*n_basis, n_outputs):
    #: the spline that ``function`` evaluates, for code that evaluates it without CasADi
    knots: tuple = field(default=(), compare=False, repr=False)
    coefficients: np.ndarray = field(default=None, compare=False, repr=False)

    def _clamp(self, x, axes):
        lo = ca.DM([self.domain[i][0] for i in axes])
        hi = ca.DM([self.domain[i][1] for i in axes])
        return ca.fmin(ca.fmax(x, lo), hi)

    def __call__(self, *inputs):
        """Evaluate on CasADi MX (or numbers); returns an (n_outputs x 1) expression."""
        return self.function(self._clamp(ca.vertcat(*inputs), range(len(self.axes))))

    def along_last_axis(self, *leading):
        """The table as a function of its last input alone, the others fixed at ``leading``.

        A tensor-product B-spline separates: contracting the leading axes once gives the
        coefficients of a 1-D B-spline in the last axis, exactly equal to the full table. Use it
        where only the last input changes (the alpha-dot loop in Omega*): one costly evaluation,
        then cheap 1-D ones. Returns ``g(last) -> (n_outputs x 1)``.
        """
        k = len(self.axes) - 1
        coeffs = self.last_axis_coefficients(self._clamp(ca.vertcat(*leading), range(k)))
        knots, degree, m = [list(self.last_axis_knots)], [self.degrees[-1]], len(self.outputs)
        n = len(self.last_axis_knots) - self.degrees[-1] - 1  # basis functions along the last axis
        # casadi.bspline drops the derivative with respect to symbolic coefficients, so the basis is
        # evaluated with constant (identity) coefficients and contracted with ``coeffs`` here.
        weights = ca.reshape(coeffs, m, n)

        def g(last):
            return ca.mtimes(weights, ca.bspline(self._clamp(last, [k]), np.eye(n).ravel().tolist(), knots,
                                                  degree, n, {}))

        return g

    def fixed_leading(self, *leading):
        """The table with its first inputs fixed at the numbers ``leading``, as a function of the
        others: ``g(*trailing) -> (n_outputs x 1)``.

        The leading axes are contracted once, in numpy, with their B-spline basis at the (clamped)
        values; what remains is a lower-dimensional B-spline equal to the full table to round-off
        and much cheaper per point (4^2 fewer terms with two cubic axes fixed). For evaluations
        at fixed controls over many states (the phase-1 spin prediction).
        """
        from scipy.interpolate import BSpline

        k = len(leading)
        coeffs = np.asarray(self.coefficients, float)
        for ax, value in enumerate(leading):
            lo, hi = self.domain[ax]
            x = np.array([min(max(float(value), lo), hi)])
            basis = BSpline.design_matrix(x, self.knots[ax], self.degrees[ax]).toarray()[0]
            coeffs = np.tensordot(basis, coeffs, axes=(0, 0))
        flat = np.moveaxis(coeffs, -1, 0).ravel(order="F")
        knots = [list(t) for t in self.knots[k:]]
        degrees, m, trailing = list(self.degrees[k:]), len(self.outputs), range(k, len(self.axes))

        def g(*inputs):
            return ca.bspline(self._clamp(ca.vertcat(*inputs), trailing), ca.DM(flat), knots, degrees, m, {})

        return g

    def numeric(self, *inputs):
        """Evaluate on numbers; returns a numpy array of the outputs."""
        return np.asarray(self(*[float(v) for v in inputs]), float).ravel()


def build_interpolant(name, axes, breakpoints, values, outputs, pad=True, source=None):
    """Build a :class:`TableInterpolant` from a grid of values of shape (*sizes, n_outputs).

    Raises :class:`~spin_ocp.errors.TableError` (naming ``source``, e.g. the data base folder,
    if given) when an axis has fewer than ``MIN_BREAKPOINTS`` breakpoints.
    """
    bps, vals = [np.asarray(b, float) for b in breakpoints], np.asarray(values, float)
    data_bps = tuple(bps)
    if pad:
        for ax, a in enumerate(axes):
            if a in PADDING:
                offsets, length = PADDING[a]
                bps[ax], vals = pad_axis(bps[ax], vals, ax, offsets, length)
    short = [(a, len(b)) for a, b in zip(axes, bps) if len(b) < MIN_BREAKPOINTS]
    if short:
        raise TableError(source or f"interpolant '{name}'", name,
                         f"axis/axes {[a for a, _ in short]} have {[n for _, n in short]} breakpoint(s); "
                         f"a smooth (degree >= 2) spline needs at least {MIN_BREAKPOINTS} on every "
                         f"axis (sizes {dict(zip(axes, (len(b) for b in bps)))})",
                         "add breakpoints to the table (load_database checks this on reading)")
    degrees = tuple(3 if len(b) >= 4 else 2 for b in bps)
    knots, coeffs = spline_coefficients(bps, vals, degrees)
    m = vals.shape[-1]
    x = ca.MX.sym("x", len(axes))
    flat = np.moveaxis(coeffs, -1, 0).ravel(order="F")
    y = ca.bspline(x, ca.DM(flat), [list(k) for k in knots], list(degrees), m, {})
    fun = ca.Function(name, [x], [y], ["x"], ["c"])
    # leading axes -> coefficients along the last axis (last-axis index, then output, fastest first)
    n_last = coeffs.shape[-2]
    lead = coeffs.reshape(*coeffs.shape[:-2], n_last * m)
    xl = ca.MX.sym("x", len(axes) - 1)
    yl = ca.bspline(xl, ca.DM(np.moveaxis(lead, -1, 0).ravel(order="F")), [list(k) for k in knots[:-1]],
                    list(degrees[:-1]), n_last * m, {})
    lead_fun = ca.Function(name + "_lead", [xl], [yl], ["x"], ["coefficients"])
    domain = tuple((float(b[0]), float(b[-1])) for b in bps)
    return TableInterpolant(name, tuple(axes), tuple(outputs), data_bps, domain, degrees, fun,
                            lead_fun, tuple(float(k) for k in knots[-1]),
                            tuple(np.asarray(k, float) for k in knots), coeffs)
