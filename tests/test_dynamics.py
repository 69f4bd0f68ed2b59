"""Physics invariants of SpinModel: rigid body without aero/gravity, the alpha-dot fixed point,
kinematics, and mirror symmetry on an exactly spin-symmetric aircraft."""

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from spin_ocp.aerodata.processing import MIRROR_SIGN
from spin_ocp.dynamics import IX, SpinModel, make_state
from spin_ocp.frames import dcm_body_from_ned
from spin_ocp.simulate import ControlSchedule, simulate
from spin_ocp.units import DEG

REPO = Path(__file__).resolve().parent.parent
#: the mirror image in the plane of symmetry is linear on the state: beta, p, r, east change
#: sign, and the quaternion (q0, q1, q2, q3) -> (q0, -q1, q2, -q3) (phi, psi -> -phi, -psi)
MIRROR = np.array([1, 1, -1, -1, 1, -1, 1, -1, 1, -1, 1, -1, 1], float)


def _dcm(q):
    return np.array(dcm_body_from_ned(*q), float)


@pytest.fixture(scope="module")
def rigid_models(aircraft):
    """Free rigid bodies (no aero, no gravity): the aircraft as is and with a large Ixz."""
    ac_xz = dataclasses.replace(aircraft, mass=dataclasses.replace(aircraft.mass, Ixz=1200.0))
    return [SpinModel(a, gravity=False, aero_on=False) for a in (aircraft, ac_xz)]


def test_failed_simulation_raises_one_error_without_sundials_warnings(model, capfd):
    """CVODES giving up (here: too few steps allowed) is spin_ocp's one error naming the time span;
    SUNDIALS' own warnings (e.g. "mxstep steps taken") stay out of the output."""
    from spin_ocp.errors import SpinOcpError

    x0 = make_state(45.0, 48 * DEG, -4 * DEG, p=0.5, q=0.4, r=1.6, altitude=3000.0)
    sched = ControlSchedule.build(model.aircraft, [0.0], [[-25 * DEG, -25 * DEG, 0.0, 0.0]])
    capfd.readouterr()
    with pytest.raises(SpinOcpError, match=r"CVODES failed between t = 0 s"):
        simulate(model, x0, sched, 5.0, max_num_steps=3)
    out, err = capfd.readouterr()
    assert "mxstep" not in out + err and "CV_" not in out + err


def test_free_rigid_body_conserves_energy_momentum_and_translates_straight(rigid_models):
    x0 = make_state(60.0, 20 * DEG, -10 * DEG, p=1.5, q=-0.7, r=2.0, phi=0.3, theta=-0.4, psi=1.0,
                    altitude=2000.0)
    for model in rigid_models:
        ac = model.aircraft
        sched = ControlSchedule.build(ac, [0.0], [[0.0, 0.0, 0.0, 0.0]])
        traj = simulate(model, x0, sched, 10.0, dt_out=0.1, rtol=1e-10, atol=1e-10)
        inertia = ac.mass.inertia
        w = traj.x[:, 3:6]
        energy = 0.5 * np.einsum("ni,ij,nj->n", w, inertia, w)
        h_ned = np.array([_dcm(q).T @ (inertia @ wi) for q, wi in zip(traj.x[:, 6:10], w)])
        assert np.max(np.abs(energy / energy[0] - 1)) < 1e-7
        assert np.max(np.abs(h_ned - h_ned[0])) < 1e-7 * np.linalg.norm(h_ned[0])
        assert np.max(np.abs(traj.column("quat_norm") - 1)) < 1e-12  # renormalised output
        assert traj.metadata["quat_norm_max_dev"] < 1e-7  # before renormalisation
        # no force: the speed is constant and the c.g. moves on a straight line at constant velocity
        assert np.max(np.abs(traj.column("V") - 60.0)) < 1e-7
        v0 = _dcm(x0[6:10]).T @ (60.0 * np.array([np.cos(x0[1]) * np.cos(x0[2]), np.sin(x0[2]),
                                                  np.sin(x0[1]) * np.cos(x0[2])]))
        pos = traj.x[:, 10:13]
        expect = np.outer(traj.t, [v0[0], v0[1], -v0[2]]) + x0[10:13]
        # metres after 600 m of flight; the body tumbles at ~2.6 rad/s, so the velocity direction
        # carries the integration error (rtol 1e-10 on ~25 tumbles): 1e-5 m measured
        assert np.max(np.abs(pos - expect)) < 1e-4
    # the product of inertia matters: the two bodies do not tumble alike
    a, b = (simulate(m, x0, ControlSchedule.build(m.aircraft, [0.0], [[0, 0, 0, 0]]), 2.0) for m in rigid_models)
    assert np.max(np.abs(a.x[-1, 3:6] - b.x[-1, 3:6])) > 0.05


def test_zero_force_state_derivative_is_pure_kinematics(rigid_models):
    rng = np.random.default_rng(1)
    for model in rigid_models:
        inertia = model.aircraft.mass.inertia
        for _ in range(5):
            V, al, be = rng.uniform(30, 140), rng.uniform(-0.5, 2.0), rng.uniform(-0.6, 0.6)
            w = rng.uniform(-3, 3, 3)
            x = make_state(V, al, be, *w, phi=rng.uniform(-3, 3), theta=rng.uniform(-1.4, 1.4),
                           psi=rng.uniform(-3, 3), altitude=1000.0)
            xd = np.asarray(model.f(x, [0.1, -0.2, 0.05, 0.0]), float).ravel()
            vb = V * np.array([np.cos(al) * np.cos(be), np.sin(be), np.sin(al) * np.cos(be)])
            vdot = -np.cross(w, vb)  # no force: d(v_b)/dt seen in body axes
            u, v, ww = vb
            ud, vd, wd = vdot
            assert xd[IX["V"]] == pytest.approx(0.0, abs=1e-12)
            assert xd[IX["alpha"]] == pytest.approx((u * wd - ww * ud) / (u * u + ww * ww), abs=1e-12)
            assert xd[IX["beta"]] == pytest.approx(vd / (V * np.cos(be)), abs=1e-12)
            wdot = np.linalg.solve(inertia, -np.cross(w, inertia @ w))
            np.testing.assert_allclose(xd[3:6], wdot, atol=1e-12)
            q = x[6:10]
            p, qq, r = w
            om = np.array([[0, -p, -qq, -r], [p, 0, r, -qq], [qq, -r, 0, p], [r, qq, -p, 0]])
            np.testing.assert_allclose(xd[6:10], 0.5 * om @ q, atol=1e-12)
            vn = _dcm(q).T @ vb
            np.testing.assert_allclose(xd[10:13], [vn[0], vn[1], -vn[2]], atol=1e-10)


def test_alpha_dot_fixed_point_residual_over_the_envelope(model):
    rng = np.random.default_rng(7)
    n = 3000
    X = np.empty((13, n))
    U = np.empty((4, n))
    lim = model.aircraft.controls.limits
    for k in range(n):
        X[:, k] = make_state(rng.uniform(30, 140), rng.uniform(-30, 120) * DEG, rng.uniform(-40, 40) * DEG,
                             *rng.uniform(-4, 4, 3), phi=rng.uniform(-3, 3), theta=rng.uniform(-1.5, 1.5),
                             psi=rng.uniform(-3, 3), altitude=rng.uniform(0, 6000))
        U[:, k] = [rng.uniform(*lim["de"]), rng.uniform(*lim["dr"]), rng.uniform(*lim["da"]),
                   rng.uniform(0, model.aircraft.thrust.max_N)]
    Y = np.asarray(model.outputs.map(n)(X, U), float)
    from spin_ocp.dynamics import IY

    res = np.abs(Y[IY["omega_residual"]])
    assert np.all(np.isfinite(Y))
    assert res.max() <= 1e-12


# ------------------------------------------------------------------ mirror symmetry
@pytest.fixture(scope="module")
def symmetric_model(tmp_path_factory):
    """The wamira_like aircraft with asymmetry-free tables (processed from fresh raw runs)."""
    from spin_ocp import load_aircraft
    from spin_ocp.aerodata.database import write_database
    from spin_ocp.aerodata.processing import process
    from spin_ocp.synthetic import wamira_like as wl

    root = tmp_path_factory.mktemp("sym_aircraft")
    shutil.copy(REPO / "tables" / "wamira_like" / "aircraft.toml", root / "aircraft.toml")
    params = wl.default_parameters().symmetric()  # no constant offsets, no wing rigging asymmetry
    with np.errstate(invalid="ignore"):  # the strip model evaluates both branches of np.where
        wl.write_raw_runs(root / "raw", params)
    db, _ = process(root / "raw")
    # The processed tables are spin-symmetric up to the 10-digit rounding of the files (and the
    # aileron increments, built from different configurations, up to the model's de/dr coupling).
    # Check that, then remove the remainder by averaging with the mirror image, so that the
    # tables are symmetric to the last bit (and stay so when written: %.10g rounds +-x alike).
    sign = MIRROR_SIGN
    base_m = db.base[:, ::-1, ::-1, :, ::-1, :] * sign
    assert np.max(np.abs(db.base - base_m)) < 1e-8
    ail_m = db.aileron[::-1, :, ::-1, :] * sign
    d_sign = np.array([1, -1, 1, -1, 1, -1, 1, -1, 1], float)  # Clp Clq Clr Cmp Cmq Cmr Cnp Cnq Cnr
    damp_m = db.damping[:, ::-1, :] * d_sign
    assert np.max(np.abs(db.damping - damp_m)[..., [0, 4, 8]]) < 1e-8
    for bp in (db.base_breakpoints[1], db.base_breakpoints[2], db.base_breakpoints[4],
               db.aileron_breakpoints[0], db.aileron_breakpoints[2], db.damping_breakpoints[1]):
        assert np.array_equal(np.asarray(bp), -np.asarray(bp)[::-1])
    db = dataclasses.replace(db, base=0.5 * (db.base + base_m), aileron=0.5 * (db.aileron + ail_m),
                             damping=0.5 * (db.damping + damp_m))
    (root / "processed").mkdir()
    write_database(root / "processed", db, "SYNTHETIC, asymmetry-free test tables")
    return SpinModel(load_aircraft(root))


def test_mirror_symmetry_of_f(symmetric_model):
    m = symmetric_model
    rng = np.random.default_rng(3)
    lim = m.aircraft.controls.limits
    worst = 0.0
    for _ in range(40):
        x = make_state(rng.uniform(35, 120), rng.uniform(-10, 90) * DEG, rng.uniform(-25, 25) * DEG,
                       *rng.uniform(-2.5, 2.5, 3), phi=rng.uniform(-2, 2), theta=rng.uniform(-1.2, 1.2),
                       psi=rng.uniform(-3, 3), east=rng.uniform(-100, 100), altitude=2500.0)
        u = np.array([rng.uniform(*lim["de"]), rng.uniform(*lim["dr"]), 0.0, 0.0])
        xm, um = m.mirror_state(x), m.mirror_control(u)
        np.testing.assert_allclose(xm, MIRROR * x, atol=1e-15)
        a = np.asarray(m.f(x, u), float).ravel()
        b = np.asarray(m.f(xm, um), float).ravel()
        worst = max(worst, float(np.max(np.abs(b - MIRROR * a))))
    assert worst <= 1e-12


def test_mirrored_simulation_is_the_mirror_image(symmetric_model):
    m = symmetric_model
    x0 = make_state(50.0, 25 * DEG, -5 * DEG, p=0.5, q=0.2, r=0.8, phi=0.2, theta=-0.3, psi=0.4,
                    altitude=2500.0)
    times = [0.0, 1.0, 1.0, 10.0]
    vals = np.array([[-0.1, 0.0, 0.0, 500.0], [-0.1, 0.0, 0.0, 500.0],
                     [-25 * DEG, -25 * DEG, 0.0, 500.0], [-25 * DEG, -25 * DEG, 0.0, 500.0]])
    s = ControlSchedule.build(m.aircraft, times, vals)
    sm = ControlSchedule.build(m.aircraft, times, [m.mirror_control(v) for v in vals])
    a = simulate(m, x0, s, 10.0, dt_out=0.1, rtol=1e-10, atol=1e-10)
    b = simulate(m, m.mirror_state(x0), sm, 10.0, dt_out=0.1, rtol=1e-10, atol=1e-10)
    assert np.max(np.abs(a.x[:, 5])) > 0.1  # it does rotate
    scale = np.array([100, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1000, 1000, 1000])  # m/s, rad, m to O(1)
    assert np.max(np.abs((b.x - MIRROR * a.x) / scale)) < 1e-7


def test_jacobian_of_f_matches_central_differences(model):
    """The exact Jacobian of f (through the alpha-dot loop's contracted 1-D splines, whose
    coefficients depend on the state) equals central differences on states inside the tables."""
    import casadi as ca

    rng = np.random.default_rng(11)
    z = ca.MX.sym("z", 17)
    jac = ca.Function("f_jacobian", [z], [ca.jacobian(model.f(z[:13], z[13:]), z)])
    lim = model.aircraft.controls.limits
    for _ in range(12):
        x0 = make_state(rng.uniform(35, 90), rng.uniform(5, 80) * DEG, rng.uniform(-12, 12) * DEG,
                        *rng.uniform(-1.5, 1.5, 3), phi=rng.uniform(-1, 1), theta=rng.uniform(-1, 1),
                        psi=0.3, altitude=3000.0)
        u0 = np.array([rng.uniform(*lim["de"]) * 0.9, rng.uniform(*lim["dr"]) * 0.9, rng.uniform(*lim["da"]) * 0.9, 0])
        z0 = np.concatenate([x0, u0])
        J = np.asarray(jac(z0))
        fd = np.empty_like(J)
        for j in range(17):
            h = 1e-6 * max(1.0, abs(z0[j]))
            zp, zm = z0.copy(), z0.copy()
            zp[j] += h
            zm[j] -= h
            fp = np.asarray(model.f(zp[:13], zp[13:])).ravel()
            fm = np.asarray(model.f(zm[:13], zm[13:])).ravel()
            fd[:, j] = (fp - fm) / (2 * h)
        scale = np.abs(J).max(axis=1, keepdims=True) + 1e-3  # per state derivative
        np.testing.assert_array_less(np.abs(J - fd) / scale, 1e-5)


def _random_states(model, rng, n):
    lim = model.aircraft.controls.limits
    X = [make_state(rng.uniform(30, 140), rng.uniform(-30, 120) * DEG, rng.uniform(-40, 40) * DEG,
                    *rng.uniform(-4, 4, 3), phi=rng.uniform(-3, 3), theta=rng.uniform(-1.5, 1.5),
                    psi=rng.uniform(-3, 3), altitude=rng.uniform(0, 6000)) for _ in range(n)]
    U = [[rng.uniform(*lim["de"]), rng.uniform(*lim["dr"]), rng.uniform(*lim["da"]), rng.uniform(0, 3000)]
         for _ in range(n)]
    return np.array(X).T, np.array(U).T


def test_altitude_rate_is_the_altitude_row_of_f(model):
    """The kinematic climb rate the recovery's terminal condition uses equals f's altitude row,
    also off the unit quaternion sphere (the DCM's |q|^2 scaling)."""
    import casadi as ca

    from spin_ocp.dynamics import altitude_rate

    X, U = _random_states(model, np.random.default_rng(21), 400)
    X[6:10] *= np.random.default_rng(22).uniform(0.9, 1.1, X.shape[1])
    x = ca.MX.sym("x", 13)
    hdot = ca.Function("hdot", [x], [altitude_rate(x)]).map(X.shape[1])(X)
    f_alt = model.f.map(X.shape[1])(X, U)[IX["altitude"], :]
    np.testing.assert_allclose(np.asarray(hdot), np.asarray(f_alt), rtol=1e-14, atol=1e-12)


def test_aero_force_is_the_force_without_thrust_and_has_no_damping(model):
    """aero_force = forces_moments' force less the thrust; the damping tables give moments only,
    so aero_force holds none of their coefficients (its graph is independent of them)."""
    X, U = _random_states(model, np.random.default_rng(23), 400)
    n = X.shape[1]
    F, _ = model.forces_moments.map(n)(X, U)
    Fa = np.asarray(model.aero_force.map(n)(X, U))
    thrust = np.vstack([U[3], np.zeros(n), np.zeros(n)])
    np.testing.assert_allclose(Fa, np.asarray(F) - thrust, rtol=1e-13, atol=1e-9)

    def tables_called(f):
        return {f.instruction_MX(i).which_function().name() for i in range(f.n_instructions())
                if f.instruction_MX(i).is_call()}

    damping = model.aero.damping_table.name  # the damping interpolant ("D")
    assert damping in tables_called(model.forces_moments)
    assert damping not in tables_called(model.aero_force)
