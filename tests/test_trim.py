"""Steady rectilinear trim (report section 4.2): residual, physics, closeness to the report's
glide, stays trimmed when simulated, and a clear failure below the stall speed."""

import math

import numpy as np
import pytest

from spin_ocp.atmosphere import density
from spin_ocp.dynamics import IX, SpinModel
from spin_ocp.errors import InputError, TrimError
from spin_ocp.simulate import ControlSchedule, simulate
from spin_ocp.trim import RESIDUAL_TOL, rectilinear_trim
from spin_ocp.units import DEG, FT, KT

V90, H10K = 90 * KT, 10000 * FT


@pytest.fixture(scope="module")
def glide(model):
    return rectilinear_trim(model, V90, H10K, 0.0)


def test_trim_residual_and_physics(model, glide):
    tr = glide
    assert tr.success and tr.residual_norm <= RESIDUAL_TOL
    xd = np.asarray(model.f(tr.x, tr.u), float).ravel()  # the full model agrees (alpha-dot = 0)
    assert np.max(np.abs(xd[:6])) <= 1e-9
    # wings level, no rotation, gamma from the model equals the report's phi = 0 formula
    assert tr.x[IX["p"]] == tr.x[IX["q"]] == tr.x[IX["r"]] == 0.0
    assert tr.gamma == pytest.approx(math.asin(math.cos(tr.beta) * math.sin(tr.theta - tr.alpha)), abs=1e-12)
    # zero thrust glide: drag balances the weight component, C_D / C_L = -tan(gamma) when beta ~ 0
    assert tr.extra["CD"] / tr.extra["CL"] == pytest.approx(-math.tan(tr.gamma), rel=0.02)
    ac = model.aircraft
    W = ac.mass.mass_kg * 9.80665
    qS = 0.5 * density(H10K) * V90 ** 2 * ac.geometry.S_m2
    assert tr.extra["CL"] * qS == pytest.approx(W * math.cos(tr.gamma), rel=0.01)
    js = tr.to_json()
    for key in ("alpha_deg", "gamma_deg", "de_deg", "dr_deg", "da_deg", "beta_deg", "theta_deg", "V_mps",
                "speed_kt", "altitude_m", "altitude_ft", "thrust_N", "residual_norm", "solver_status",
                "iterations", "solve_time_s"):
        assert key in js
    assert js["speed_kt"] == pytest.approx(90.0) and js["altitude_ft"] == pytest.approx(10000.0)


def test_trim_near_the_report(glide):
    # report: alpha 8.2, gamma -6.7, de -2.6, dr 1.8, da -1.9 deg (synthetic tables: bands, the
    # generator is being recalibrated; signs of the small lateral trims follow its asymmetry)
    assert 6.0 <= glide.alpha / DEG <= 10.0
    assert -8.0 <= glide.gamma / DEG <= -5.0
    assert -8.0 <= glide.de / DEG <= 3.0
    assert abs(glide.dr) < 6 * DEG and abs(glide.da) < 6 * DEG and abs(glide.beta) < 4 * DEG


def test_trimmed_state_stays_trimmed(model, glide):
    # 1) Air of constant density (the trim's): an exact equilibrium, nothing may drift.
    rho = density(H10K)
    const = SpinModel(model.aircraft, density_fn=lambda h: rho + 0.0 * h)
    tr = rectilinear_trim(const, V90, H10K, 0.0)
    sched = ControlSchedule.build(model.aircraft, [0.0], [tr.u])
    traj = simulate(const, tr.x, sched, 20.0, dt_out=0.5)
    dx = traj.x[:, :10] - tr.x[:10]
    assert np.max(np.abs(dx)) < 1e-6
    # 2) ISA: the glide descends ~100 m in 20 s into denser air, so the equilibrium speed falls by
    # about V * d(rho)/(2 rho) ~ 0.2 m/s (a slow phugoid follows). Bound: 0.5 m/s, 0.2 deg, 0.01 rad/s.
    traj = simulate(model, glide.x, ControlSchedule.build(model.aircraft, [0.0], [glide.u]), 20.0, dt_out=0.5)
    dh = glide.altitude - traj.column("altitude")[-1]
    assert dh == pytest.approx(-V90 * math.sin(glide.gamma) * 20.0, rel=0.02)
    assert np.max(np.abs(traj.column("V") - glide.V)) < 0.5
    assert np.max(np.abs(traj.column("alpha") - glide.alpha)) < 0.2 * DEG
    assert np.max(np.abs(traj.column("beta") - glide.beta)) < 0.2 * DEG
    assert np.max(np.abs(traj.x[:, 3:6])) < 0.01


def test_below_stall_speed_no_trim(model):
    with pytest.raises(TrimError, match="no rectilinear trim") as info:
        rectilinear_trim(model, 40 * KT, H10K, 0.0)
    closest = info.value.closest
    assert closest is not None and not closest.success
    assert closest.residual_norm > 1e-3
    assert isinstance(closest.extra["on_bounds"], list)
    assert "residual" in str(info.value)


def test_thrust_outside_range_is_refused(model):
    with pytest.raises(InputError, match="thrust"):
        rectilinear_trim(model, V90, H10K, -10.0)


def test_altitude_above_atmosphere_model_is_refused(model):
    with pytest.raises(InputError, match=r"altitude = 12000 m: outside its range; allowed: \[-500, 11000\] m"):
        rectilinear_trim(model, V90, 12000.0, 0.0)
