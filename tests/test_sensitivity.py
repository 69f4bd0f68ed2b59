"""Exact spin-mode sensitivities to the table node values (spin_ocp.uncertainty).

Checks: the parametric model equals the ordinary one at the nominal tables; its derivatives in the
coefficients are exact; the implicit-function-theorem sensitivities of both spin modes at
de = dr = -25 deg match central-difference re-trims with perturbed tables on their most influential
nodes, also through the ordinary model rebuilt from a perturbed data base; the CLI's outputs.
"""

import dataclasses
import json

import casadi as ca
import numpy as np
import pytest

from spin_ocp.units import DEG, ft2m

U = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
H = ft2m(10000.0)
REL = 1e-4


@pytest.fixture(scope="module")
def engine(aircraft):
    from spin_ocp.uncertainty.sensitivity import SensitivityEngine

    return SensitivityEngine(aircraft)


@pytest.fixture(scope="module")
def results(aircraft, model, engine):
    from spin_ocp.spin.modes import find_spin_modes
    from spin_ocp.uncertainty.sensitivity import spin_sensitivities

    modes = find_spin_modes(model, U, H)
    assert len(modes) >= 2, "the default aircraft has a steep and a flat spin at these controls"
    return spin_sensitivities(aircraft, U, H, engine=engine, modes=modes)[0]


def _flat(results):
    """The flat spin's sensitivities: the mode with the largest alpha."""
    return max(results, key=lambda s: s.mode.alpha)


def test_casadi_bspline_coefficient_derivative_is_zero():
    """Why the parametric model contracts basis vectors itself: CasADi 3.8.2's bspline with MX
    coefficients returns a zero derivative in them (if this fails, upstream fixed it)."""
    from spin_ocp.aerodata.interpolants import spline_coefficients

    bp = [np.linspace(0, 1, 5)]
    knots, coeffs = spline_coefficients(bp, np.arange(5.0)[:, None] ** 2, (3,))
    c, x = ca.MX.sym("c", coeffs.size), ca.MX.sym("x")
    y = ca.bspline(x, c, [list(knots[0])], [3], 1, {})
    jac = np.asarray(ca.Function("j", [x, c], [ca.jacobian(y, c)])(0.4, coeffs.ravel()))
    assert np.all(jac == 0.0)


def test_parametric_model_equals_ordinary_model(model, engine):
    """Residual and full reduced dynamics agree at the nominal tables over random spin-like states."""
    from spin_ocp.spin.modes import reduced_dynamics
    from spin_ocp.spin.trim import spin_residual_function

    res0, f80 = spin_residual_function(model), reduced_dynamics(model)
    rng = np.random.default_rng(1)
    for _ in range(20):
        z = np.array([rng.uniform(30, 90), rng.uniform(5, 80) * DEG, rng.uniform(-12, 8) * DEG,
                      rng.uniform(-4, 4), rng.uniform(-60, -20) * DEG, rng.uniform(-10, 10) * DEG])
        u = np.array([rng.uniform(-25, 23) * DEG, rng.uniform(-25, 25) * DEG, rng.uniform(-18, 18) * DEG, 0.0])
        a = np.asarray(engine.ps.residual(z, u, H, engine.p_nominal)).ravel()
        b = np.asarray(res0(z, u, H)).ravel()
        assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(b)))
        y = np.array([*z[:3], *rng.uniform(-3, 3, 3), *z[4:]])
        ya = np.asarray(engine.ps.f8(y, u, H, engine.p_nominal)[0]).ravel()
        yb = np.asarray(f80(y, u, H)[0]).ravel()
        assert np.max(np.abs(ya - yb)) <= 1e-12 * max(1.0, np.max(np.abs(yb)))


def test_node_map_is_the_interpolants_map(aircraft, engine):
    """Perturbing one node value moves the spline by exactly the node's change at that node
    (interpolation) and is linear in the perturbation."""
    t = engine.tables
    lay = t.layouts["base"]
    idx = (0, 0, 1, 5, 7, 5)
    vals = t.nominal_values["base"].copy()
    vals[idx] += 0.01
    dp = ca.DM(t.parameters({"base": vals}) - t.nominal)
    x = ca.MX.sym("x", 5)
    f = ca.Function("b", [x, engine.ps.p], [engine.ps.aero.rotary(x[0], x[1], 0.0, x[2], x[3], x[4])])
    node = [lay.breakpoints[i][k] for i, k in enumerate(idx[:-1])]
    d_at = np.asarray(f(node, dp)).ravel()
    assert d_at[5] == pytest.approx(0.01, abs=1e-12)
    assert np.max(np.abs(np.delete(d_at, 5))) < 1e-12
    # a neighbouring node is untouched
    node2 = list(node)
    node2[3] = lay.breakpoints[3][idx[3] + 1]
    assert np.max(np.abs(np.asarray(f(node2, dp)))) < 1e-12


def test_coefficient_derivatives_are_exact(engine, results):
    """d(residual)/dp by reverse mode equals a central difference in p (the residual is linear in p)."""
    s = _flat(results)
    rng = np.random.default_rng(2)
    W = rng.standard_normal((6, 6))
    g = np.asarray(engine.ps.residual_vjp(s.z, s.mode.u, H, engine.p_nominal, ca.DM(W)))
    d = np.zeros(engine.tables.size)
    d[np.argsort(-np.abs(g[:, 0]))[:50]] = rng.standard_normal(50)
    r = [np.asarray(engine.ps.residual(s.z, s.mode.u, H, ca.DM(engine.tables.nominal + e * d))).ravel()
         for e in (1.0, -1.0)]
    fd = (r[0] - r[1]) / 2
    assert np.allclose(W.T @ fd, g.T @ d, rtol=1e-9, atol=1e-12)


def test_sensitivities_match_finite_difference_retrims(engine, results):
    """The acceptance check: both modes, the 20 most influential nodes of alpha and of the
    eigenvalue's real part, every quantity, against central-difference re-trims (step 1e-6)."""
    from spin_ocp.uncertainty.sensitivity import QUANTITY_NAMES, top_nodes

    for s in results:
        nodes = {(r["table"], tuple(r["index"])) for q in ("alpha", "eig_re")
                 for r in top_nodes(s, engine.tables, q, 20)}
        assert len(nodes) >= 20
        an_all = np.array([[s.derivatives[t][i][idx] for i in range(len(QUANTITY_NAMES))] for t, idx in nodes])
        scale = np.max(np.abs(an_all), axis=0)
        for (table, idx), an in zip(nodes, an_all):
            fd = engine.finite_difference(s, table, idx, step=1e-6)
            # relative to the derivative itself; a floor at 1e-6 of the quantity's largest derivative
            tol = REL * np.maximum(np.abs(an), 1e-6 * scale)
            assert np.all(np.abs(fd - an) <= tol), (table, idx, fd, an)


@pytest.mark.slow
def test_sensitivity_through_ordinary_model_rebuilt(aircraft, engine, results):
    """Independent path: rebuild the ordinary TableAero from a data base with one node perturbed
    and re-trim with the ordinary SpinTrimmer (no parametric code)."""
    from spin_ocp.aero import TableAero
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.spin.trim import spin_trim
    from spin_ocp.uncertainty.sensitivity import top_nodes

    s = _flat(results)
    top = top_nodes(s, engine.tables, "alpha", 1)[0]
    assert top["table"] == "base"
    idx, step = tuple(top["index"]), 1e-5
    db = aircraft.database
    out = []
    for e in (step, -step):
        base = db.base.copy()
        base[idx] += e
        m = SpinModel(aircraft, aero=TableAero(dataclasses.replace(db, base=base), full_damping=False))
        mode = spin_trim(m, s.mode.u, H, s.z)
        out.append(np.array([mode.alpha, mode.omega_star, mode.V, mode.beta, mode.Rs]))
    fd = (out[0] - out[1]) / (2 * step)
    an = np.array([s.derivatives["base"][i][idx] for i in range(5)])
    assert np.all(np.abs(fd - an) <= REL * np.abs(an) + 1e-9)


def test_influence_is_local_and_data_only(engine, results):
    """The spin depends mostly on nodes near its own (alpha, Omega*); da = 0 increments are not ranked."""
    from spin_ocp.uncertainty.sensitivity import top_nodes

    for s in results:
        d = np.abs(s.of("alpha")["base"])
        lay = engine.tables.layouts["base"]
        far = np.abs(lay.breakpoints[3] - s.values["alpha"]) > 25 * DEG
        assert d[:, :, :, far].sum() < 0.02 * d.sum()
        assert all(not (r["table"] == "aileron" and r.get("da_deg") == 0.0)
                   for r in top_nodes(s, engine.tables, "alpha", 200))


def test_cli_writes_sensitivities(tmp_path, aircraft):
    from spin_ocp.cli import main

    out = tmp_path / "s"
    assert main(["sensitivity", "--out", str(out), "--heatmaps", "alpha"]) == 0
    summary = json.loads((out / "sensitivity.json").read_text())
    top = json.loads((out / "top_nodes.json").read_text())["top"]
    assert len(summary["modes"]) >= 2 and all(len(top[k]["alpha"]) == 20 for k in top)
    for m in summary["modes"]:
        assert m["timings_s"]["total_s"] > 0
    z = np.load(out / "sensitivities.npz")
    db = aircraft.database
    assert z["mode0_dalpha_rad__base"].shape == db.base.shape
    assert z["mode0_deig_re_1ps__aileron"].shape == db.aileron.shape
    assert np.allclose(z["base_alpha_deg"], np.degrees(db.base_breakpoints[3]))
    assert (out / "heatmap_mode1_alpha.png").stat().st_size > 10000
    assert main(["sensitivity", "--out", str(out), "--heatmaps", "alpha"]) == 2  # exists, no --force
    assert main(["sensitivity", "--out", str(tmp_path / "t"), "--heatmaps", "speed"]) == 2
