"""Interpolants of the data base: exact at the grid, exact derivatives, defined out of range."""

import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

from spin_ocp.aerodata.interpolants import PADDING, build_interpolant, pad_axis
from spin_ocp.units import DEG


def _all_grid_points(bps):
    return np.array(np.meshgrid(*bps, indexing="ij")).reshape(len(bps), -1)


@pytest.mark.parametrize("table", ["base", "aileron", "damping_table"])
def test_reproduces_every_grid_value(aircraft, table):
    db, aero = aircraft.database, aircraft.aero
    interp = getattr(aero, table)
    bps, values = {
        "base": (db.base_breakpoints, db.base),
        "aileron": (db.aileron_breakpoints, db.aileron),
        "damping_table": (db.damping_breakpoints, db.damping[..., [0, 4, 8]]),
    }[table]
    pts = _all_grid_points(bps)
    got = np.asarray(interp.function.map(pts.shape[1])(pts)).T
    want = values.reshape(-1, values.shape[-1])
    assert np.abs(got - want).max() < 1e-10


def test_gradient_matches_finite_differences(aircraft):
    aero = aircraft.aero
    x = ca.MX.sym("x", 6)
    c = aero.rotary(*[x[i] for i in range(6)])
    jac = ca.Function("J", [x], [ca.jacobian(c, x)])
    fun = ca.Function("c", [x], [c])
    rng = np.random.default_rng(1)
    for _ in range(20):
        # inside the data and out in the padded region (alpha -30..120 deg, beta +-40, omega* +-1.2)
        x0 = np.array([rng.uniform(-25, 23) * DEG, rng.uniform(-25, 25) * DEG, rng.uniform(-18, 18) * DEG,
                       rng.uniform(-40, 40) * DEG, rng.uniform(-30, 120) * DEG, rng.uniform(-1.2, 1.2)])
        J = np.asarray(jac(x0))
        h = 1e-6
        J_fd = np.column_stack([(np.asarray(fun(x0 + h * e)) - np.asarray(fun(x0 - h * e))).ravel() / (2 * h)
                                for e in np.eye(6)])
        assert np.abs(J - J_fd).max() < 1e-5 * max(1.0, np.abs(J).max())


HESSIAN_SCRIPT = """
import casadi as ca, numpy as np
from spin_ocp import load_aircraft
aero = load_aircraft("wamira_like").aero
x = ca.MX.sym("x", 6)
c = ca.vertcat(aero.rotary(*[x[i] for i in range(6)]), ca.vec(aero.damping(x[4], x[5])))
H = ca.Function("H", [x], [ca.hessian(ca.sumsqr(c), x)[0]])
for x0 in ([-0.4, -0.4, 0.0, -0.1, 0.85, 0.3], [0.2, 0.3, 0.3, 0.6, -0.5, -1.1], [0, 0, 0, 0, 2.1, 0.0]):
    h = np.asarray(H(x0))
    assert np.all(np.isfinite(h)), h
print("HESSIAN_OK")
"""


def test_exact_hessians_evaluate_in_a_fresh_process():
    """Degree-1 B-spline axes crashed CasADi's Hessian (double free); every axis here is degree >= 2."""
    out = subprocess.run([sys.executable, "-c", HESSIAN_SCRIPT], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "HESSIAN_OK" in out.stdout


def test_degrees_are_never_one(aircraft):
    for t in (aircraft.aero.base, aircraft.aero.aileron, aircraft.aero.damping_table):
        assert min(t.degrees) >= 2


@pytest.mark.parametrize("axis,values", [
    (4, [-30 * DEG, 120 * DEG]),
    (3, [-40 * DEG, 40 * DEG]),
    (5, [-1.2, 1.2]),
])
def test_out_of_range_is_finite_and_continues_smoothly(aircraft, axis, values):
    """Far outside the tests, the coefficients are finite, non-zero and change continuously."""
    aero = aircraft.aero
    base = np.array([-25 * DEG, -25 * DEG, 0.0, -5 * DEG, 50 * DEG, 0.3])
    edge = {4: (0.0, 90 * DEG), 3: (-10 * DEG, 10 * DEG), 5: (-0.6, 0.6)}[axis]
    for v in values:
        lo_or_hi = edge[0] if v < edge[0] else edge[1]
        s = np.linspace(lo_or_hi, v, 60)
        curve = []
        for si in s:
            xx = base.copy()
            xx[axis] = si
            curve.append(np.asarray(aero.rotary(*xx)).ravel())
        curve = np.array(curve)
        assert np.all(np.isfinite(curve))
        assert np.abs(curve[-1]).max() > 1e-3, "out-of-range value collapsed to zero"
        # smooth continuation: no jumps between neighbouring samples beyond the local slope scale
        steps = np.abs(np.diff(curve, axis=0))
        assert steps.max() < 5 * np.median(steps, axis=0).max() + 0.02


def test_padding_rule_leaves_the_edge_with_the_data_slope_and_saturates():
    bp = np.array([0.0, 1.0, 2.0])
    vals = np.array([[0.0], [1.0], [3.0]])
    new_bp, new_v = pad_axis(bp, vals, 0, (0.5, 2.0, 10.0), 1.0)
    assert np.allclose(new_bp, [-10, -2, -0.5, 0, 1, 2, 2.5, 4, 12])
    assert np.isclose(new_v[-1, 0], 3.0 + 2.0 * np.tanh(10.0))  # slope 2, L = 1: saturates at 3 + 2
    assert np.isclose(new_v[0, 0], -1.0 * np.tanh(10.0))
    assert new_v[-1, 0] < 3.0 + 2.0 + 1e-9


def test_all_zero_block_gives_zero_not_nan():
    bps = [np.array([-18, 0, 18.]) * DEG, np.linspace(0, 90, 10) * DEG, np.linspace(-0.6, 0.6, 11)]
    t = build_interpolant("zero", ("da", "alpha", "omega_star"), bps, np.zeros((3, 10, 11, 6)), tuple("abcdef"))
    for x in ([0, 0.3, 0.1], [0.2, 1.9, -1.5], [-0.3, -0.6, 2.5]):
        v = t.numeric(*x)
        assert np.all(np.isfinite(v)) and np.all(v == 0.0)


def test_aileron_increment_is_exactly_zero_at_zero_aileron(aircraft):
    for a in (0.0, 0.5, 1.3):
        for o in (-0.5, 0.0, 0.33):
            assert np.all(aircraft.aero.aileron.numeric(0.0, a, o) == 0.0) or \
                np.abs(aircraft.aero.aileron.numeric(0.0, a, o)).max() < 1e-14


def test_beyond_the_padded_domain_inputs_are_held(aircraft):
    aero = aircraft.aero
    hi = aero.base.domain[3][1]  # alpha, the 4th input of the base table
    a = np.asarray(aero.base(0, 0, 0, hi, 0.2)).ravel()
    b = np.asarray(aero.base(0, 0, 0, hi + 1.0, 0.2)).ravel()
    assert np.allclose(a, b) and np.abs(a).max() > 0
    assert PADDING["alpha"][0][-1] > 0


def test_along_last_axis_equals_the_full_table(aircraft):
    """The separated form used by the alpha-dot loop is the same B-spline, not an approximation."""
    aero = aircraft.aero
    rng = np.random.default_rng(7)
    for _ in range(200):
        v = [rng.uniform(-25, 23) * DEG, rng.uniform(-25, 25) * DEG, rng.uniform(-18, 18) * DEG,
             rng.uniform(-60, 60) * DEG, rng.uniform(-100, 200) * DEG, rng.uniform(-3, 3)]
        full = np.asarray(aero.rotary_xz(*v)).ravel()
        sliced = np.asarray(ca.evalf(aero.rotary_xz_in_omega(*v[:5])(v[5]))).ravel()
        assert np.abs(full - sliced).max() < 1e-12


def test_fixed_controls_equal_the_full_table(aircraft):
    """The rotary tables with the control axes contracted (phase 1) are the same B-spline:
    inside the data, in the padding, beyond it (held), and with controls at their table edges."""
    aero = aircraft.aero
    rng = np.random.default_rng(11)
    (de_lo, de_hi), (dr_lo, dr_hi), (da_lo, da_hi) = (aero.control_ranges[n] for n in ("de", "dr", "da"))
    settings = [(de_lo, dr_hi, da_lo), (de_hi, dr_lo, da_hi)]
    settings += [(rng.uniform(de_lo, de_hi), rng.uniform(dr_lo, dr_hi), rng.uniform(da_lo, da_hi)) for _ in range(6)]
    worst = 0.0
    for de, dr, da in settings:
        g = aero.rotary_at_controls(de, dr, da)
        for _ in range(30):
            s = [rng.uniform(-100, 100) * DEG, rng.uniform(-120, 200) * DEG, rng.uniform(-3, 3)]
            full = np.asarray(aero.rotary(de, dr, da, *s)).ravel()
            fixed = np.asarray(ca.evalf(g(*s))).ravel()
            assert np.abs(full).max() > 0
            worst = max(worst, float(np.max(np.abs(full - fixed) / (1.0 + np.abs(full)))))
    assert worst < 1e-12
