"""The fast C RK4 step (spin_ocp.codegen_fast) equals the CasADi model to rounding.

Accuracy measure, pointwise: for each component i and point k,
err_ik = |c_ik - p_ik| / max(|p_ik|, FLOOR_FRACTION * max_k |p_ik|), the relative error with an
absolute floor at a thousandth of the component's magnitude over the batch (components that
cross zero, e.g. a yaw acceleration of 6e-4 rad/s^2 where the batch reaches 20, are compared to
that floor; a component that is zero over the whole batch must be exactly zero).
References: the CasADi Functions on the virtual machine (``spin_f`` = ``SpinModel.f``,
``spin_rk4`` of ``spin_ocp.codegen.build_functions``) and an RK4 written here in numpy around
``SpinModel.f``.
"""

from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

import spin_ocp
from spin_ocp import codegen, codegen_fast
from spin_ocp.aero import TableAero
from spin_ocp.dynamics import SpinModel, make_state
from envelope import random_points  # tests/envelope.py

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

RTOL = 1e-12
FLOOR_FRACTION = 1e-3
DT = 0.01
DEG = math.pi / 180


def rel_err(c, p):
    """Pointwise relative error (see the module docstring), array like ``p`` (13, n)."""
    floor = FLOOR_FRACTION * np.abs(p).max(axis=1, keepdims=True)
    d = np.abs(c - p)
    return np.where(floor > 0, d / np.maximum(np.abs(p), np.where(floor > 0, floor, 1.0)), d)


def fast_for(model, tmp_path_factory, name):
    out = tmp_path_factory.mktemp(name)
    codegen_fast.write(model, out)
    codegen_fast.build(out)
    return codegen_fast.FastStep(out)


@pytest.fixture(scope="module")
def aircraft():
    return spin_ocp.load_aircraft("wamira_like")


@pytest.fixture(scope="module")
def model(aircraft):
    return SpinModel(aircraft)


@pytest.fixture(scope="module")
def fast(model, tmp_path_factory):
    return fast_for(model, tmp_path_factory, "fast")


@pytest.fixture(scope="module")
def rk4_ref(aircraft, model):
    return codegen.build_functions(aircraft, model)["spin_rk4"]


def spin_states(aircraft, model, fast):
    """Points along 10 s of the developed starboard spin and of its mirror image (port spin)."""
    x0, u0 = codegen.example_initial_state(aircraft)
    cols, ucols = [], []
    for x, u in ((x0, u0), (model.mirror_state(x0), model.mirror_control(u0))):
        traj = fast.simulate(x, u, DT, 1000)[::25]
        cols.append(traj.T)
        ucols.append(np.tile(u[:, None], (1, traj.shape[0])))
    return np.hstack(cols), np.hstack(ucols)


def glide_states(n=20):
    """Wings-level glides, 30..60 m/s, alpha 2..12 deg, flight path about -5 deg."""
    X = np.stack([make_state(V, a, theta=a - 5 * DEG, q=0.01, altitude=1500.0)
                  for V, a in zip(np.linspace(30, 60, n), np.linspace(2, 12, n) * DEG)], axis=1)
    U = np.tile(np.array([-2 * DEG, 0.0, 0.0, 200.0])[:, None], (1, n))
    return X, U


def beyond_domain_states(model):
    """States where beta (+-100 deg), alpha (185 deg, -95 deg) or Omega* (about +-3) lie
    beyond the padded table domain, where the tables hold their edge values."""
    rows = []
    for V, al, be, p, q, r in ((40, 0.5, 100 * DEG, 1, 0, 1), (40, 0.5, -100 * DEG, -1, 0, -1),
                               (30, 185 * DEG, 0.2, 0.5, 1, 0.5), (30, -95 * DEG, -0.1, 0, -1, 0),
                               (8, 0.8, -0.1, 5, 0.5, 5), (8, 0.8, 0.1, -5, 0.5, -5)):
        rows.append(make_state(V, al, be, p, q, r, theta=-0.5, altitude=2000.0))
    X = np.stack(rows, axis=1)
    U = np.tile(np.array([-20 * DEG, 20 * DEG, 5 * DEG, 0.0])[:, None], (1, X.shape[1]))
    return X, U


def numpy_rk4(model, x, u, dt):
    """Classical RK4 around the CasADi SpinModel.f, written independently of spin_ocp.codegen."""
    def f(z):
        return np.asarray(model.f(z, u), float).ravel()

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def fast_batch(fun, X, U, *extra):
    return np.stack([fun(X[:, k], U[:, k], *extra) for k in range(X.shape[1])], axis=1)


# ------------------------------------------------------------------------------------------------
def test_f_equals_model_on_random_states(aircraft, model, fast):
    X, U = random_points(aircraft, 2000, seed=6)
    P = np.asarray(model.f.map(X.shape[1])(X, U))
    C = fast_batch(fast.f, X, U)
    assert rel_err(C, P).max() <= RTOL
    # the same workspace saw many cells and controls: the cache did evict and rebuild blocks
    assert fast.counts()["base_blocks"] > 100


@pytest.mark.parametrize("states", ["random", "spin", "glide", "beyond_domain"])
def test_rk4_equals_casadi_step(aircraft, model, fast, rk4_ref, states):
    if states == "random":
        X, U = random_points(aircraft, 500, seed=11)
    elif states == "spin":
        X, U = spin_states(aircraft, model, fast)
    elif states == "glide":
        X, U = glide_states()
    else:
        X, U = beyond_domain_states(model)
        y = np.asarray(model.outputs.map(X.shape[1])(X, U))
        assert np.abs(y[0]).max() > 2.0  # some Omega* beyond the padded +-2
    R = np.asarray(rk4_ref.map(X.shape[1])(X, U, DT))
    C = fast_batch(fast.rk4, X, U, DT)
    assert np.all(np.isfinite(C))
    assert rel_err(C, R).max() <= RTOL


def test_rk4_equals_numpy_rk4_of_model_f(aircraft, model, fast):
    X, U = random_points(aircraft, 40, seed=3)
    Xs, Us = spin_states(aircraft, model, fast)
    X, U = np.hstack([X, Xs[:, ::4]]), np.hstack([U, Us[:, ::4]])
    R = np.stack([numpy_rk4(model, X[:, k], U[:, k], DT) for k in range(X.shape[1])], axis=1)
    C = fast_batch(fast.rk4, X, U, DT)
    assert rel_err(C, R).max() <= RTOL


_CROSS_U = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])


def _knot_near(t, k, value):
    """Interior knot of an axis nearest ``value``."""
    interior = np.asarray(t[k + 1:len(t) - k - 1])
    return float(interior[np.argmin(np.abs(interior - value))])


@pytest.mark.parametrize("axis", ["alpha", "beta", "omega_star"])
def test_rk4_across_table_cells(aircraft, model, fast, rk4_ref, axis):
    """States placed just before a knot with a rate that carries the RK4 stages past it: the
    stages fetch new blocks within the step (the counters show it) and still agree."""
    base = model.aero.base
    b = aircraft.geometry.b_m
    cases = []
    for sign in (1, -1):
        if axis == "alpha":
            t = _knot_near(base.knots[3], base.degrees[3], 45 * DEG)
            x = make_state(40, t - sign * 0.004, -0.05, 0.5, sign * 3.0, 0.5, theta=-0.6, altitude=2000)
        elif axis == "beta":
            t = _knot_near(base.knots[2], base.degrees[2], 0.0)
            x = make_state(40, 0.6, t - sign * 0.002, 0.0, 0.0, -sign * 3.0, theta=-0.3, altitude=2000)
        else:
            t = _knot_near(base.knots[4], base.degrees[4], sign * 0.3)
            Om = t * 2 * 40 / b
            x = make_state(40, 0.7, -0.05 * sign, Om * math.cos(0.7), 0, Om * math.sin(0.7), theta=-0.5,
                           altitude=2000)
            # start half a step's change of Omega* before the knot, so the stages straddle it
            om0, om1 = (float(model.outputs(z, _CROSS_U)[0]) for z in (x, rk4_ref(x, _CROSS_U, DT)))
            x[3:6] *= (t - (om1 - om0) / 2) / om0
        cases.append(x)
    for x in cases:
        u = _CROSS_U
        fast.reset()
        c = fast.rk4(x, u, DT)
        counts = fast.counts()
        crossed = (counts["base_blocks"] > 1) or (counts["base_windows"] > counts["f_calls"])
        r = np.asarray(rk4_ref(x, u, DT)).ravel()
        assert np.all(np.abs(c - r) <= RTOL * np.maximum(np.abs(r), 1e-3 * np.abs(r).max())), (axis, x)
        assert crossed, (axis, counts)


def test_seventy_seconds_both_spin_directions(aircraft, model, fast, rk4_ref):
    """7000 steps (70 s) of the fast step against CasADi's ``spin_rk4.mapaccum``: the gap grows
    from ~1e-15 (one step) by round-off growth only; measured max over the run 4e-13 of each
    component's range, asserted below 1e-10."""
    x0, u0 = codegen.example_initial_state(aircraft)
    for x, u in ((x0, u0), (model.mirror_state(x0), model.mirror_control(u0))):
        fast.reset()
        F = fast.simulate(x, u, DT, 7000)[1:]
        R = np.asarray(rk4_ref.mapaccum(7000)(x, u, DT)).T
        scale = np.abs(R).max(axis=0)
        gap = (np.abs(F - R) / scale).max(axis=0)
        assert gap.max() < 1e-10
        assert (np.abs(F[:100] - R[:100]) / scale).max() < 1e-13  # first second: rounding only
        # the spin developed (it is not a trivial trajectory): it keeps rotating at Omega* > 0.1
        y = np.asarray(model.outputs(F[-1], u)).ravel()
        assert abs(y[0]) > 0.1


def test_full_damping_matrix(aircraft, tmp_path_factory):
    """The 3x3 damping matrix (off-diagonal terms of the tables) is mirrored too."""
    db = aircraft.database
    assert db.damping_full
    model = SpinModel(aircraft, aero=TableAero(db, full_damping=True))
    fast = fast_for(model, tmp_path_factory, "fast_full")
    X, U = random_points(aircraft, 300, seed=9)
    P = np.asarray(model.f.map(X.shape[1])(X, U))
    assert rel_err(fast_batch(fast.f, X, U), P).max() <= RTOL
    # and the off-diagonal terms matter here: the diagonal model differs
    Pd = np.asarray(SpinModel(aircraft).f.map(X.shape[1])(X, U))
    assert np.abs(P - Pd)[3:6].max() > 1e-3


def test_refuses_models_it_does_not_mirror(aircraft):
    for kw in ({"gravity": False}, {"aero_on": False}, {"density_fn": lambda h: 1.0 + 0 * h}):
        with pytest.raises(codegen.CodegenError, match="fast C step"):
            codegen_fast.c_text(SpinModel(aircraft, **kw))


@pytest.mark.slow
def test_gtm_aircraft(tmp_path_factory):
    """The imported NASA GTM T2 (full damping, its own grids) works too, where its data exist."""
    from test_gtm import MAT

    if MAT is None:
        pytest.skip("NASA's GTM data base not found (see tests/test_gtm.py)")
    from spin_ocp.importers import import_gtm

    folder = import_gtm(MAT, tmp_path_factory.mktemp("gtm") / "gtm_t2")
    ac = spin_ocp.load_aircraft(folder)
    model = SpinModel(ac)
    assert model.aero.full_damping
    fast = fast_for(model, tmp_path_factory, "fast_gtm")
    X, U = random_points(ac, 300, seed=5)
    R = np.asarray(codegen.build_functions(ac, model)["spin_rk4"].map(X.shape[1])(X, U, DT))
    assert rel_err(fast_batch(fast.rk4, X, U, DT), R).max() <= RTOL


@pytest.mark.parametrize("degree", [2, 3])
def test_cell_polynomials_are_the_bspline_basis(model, degree):
    """The power-form cell polynomials (used by the alpha-dot loop) equal scipy's B-spline basis."""
    from scipy.interpolate import BSpline

    tab = model.aero.base
    t = tab.knots[4] if degree == 3 else tab.knots[0]
    assert (tab.degrees[4] if degree == 3 else tab.degrees[0]) == degree
    P = codegen_fast.cell_polynomials(t, degree)
    n = len(t) - degree - 1
    for x in np.linspace(t[degree], t[n], 101)[:-1]:
        i = int(np.searchsorted(t, x, side="right")) - 1
        c, s = i - degree, x - t[i]
        got = [np.polyval(P[c, j, ::-1], s) for j in range(degree + 1)]
        ref = [BSpline(t, np.eye(n)[c + j], degree)(x) for j in range(degree + 1)]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)
        assert abs(sum(got) - 1.0) < 1e-14  # partition of unity
