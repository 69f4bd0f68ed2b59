"""Manoeuvre figures (spin_ocp.plots.trajectory / flightpath) on a fake, analytic trajectory.

The fake is a helix descent shaped like the report's manoeuvre (section 6.2): trim glide, spin entry
at 5-6 s, a 2.3 s/turn spin, anti-spin rudder at 45 s, dive and pull-out, with lightly damped
oscillations. It is kinematically consistent (position integrates the velocity) but is not a
solution of the equations of motion.
"""

import math
from dataclasses import dataclass

import numpy as np
import pytest

from spin_ocp.dynamics import IU, IX, IY, OUTPUT_NAMES
from spin_ocp.frames import dcm_body_from_ned, euler_from_quaternion, quaternion_from_euler
from spin_ocp.plots import flightpath, trajectory
from spin_ocp.units import DEG, FT, KT

EVENTS = {"pro-spin elevator": 5.0, "stall/pro-spin rudder": 6.1, "anti-spin rudder": 45.0,
          "controls to trim": 48.5}
LABEL = "fake analytic helix (test data) - SYNTHETIC"


@dataclass(frozen=True)
class FakeTrajectory:
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    label: str


def _ss(t, a, b):
    """Smooth step 0 -> 1 between a and b."""
    s = np.clip((t - a) / (b - a), 0.0, 1.0)
    return s * s * (3 - 2 * s)


def fake_trajectory(dt=0.05, t_end=70.0, b=11.0):
    t = np.arange(0.0, t_end + dt / 2, dt)
    spin = _ss(t, 6.0, 12.0) * (1 - _ss(t, 45.0, 48.0))
    V = (90 * KT + (75 - 90) * KT * _ss(t, 5.0, 9.0) + (225 - 75) * KT * _ss(t, 48.5, 57.0)
         - (225 - 110) * KT * _ss(t, 57.0, 70.0))
    osc = (_ss(t, 5.0, 7.0) * np.exp(-np.clip(t - 7.0, 0, None) / 4.0)
           + _ss(t, 45.0, 47.0) * np.exp(-np.clip(t - 47.0, 0, None) / 5.0)) * np.sin(2 * np.pi * 0.45 * t)
    alpha = 8.2 * DEG + (48 - 8.2) * DEG * _ss(t, 5.0, 10.0) * (1 - _ss(t, 45.5, 49.0)) - 3 * DEG * _ss(t, 46, 49) \
        + 4 * DEG * osc
    beta = -4 * DEG * spin + 6 * DEG * osc
    gamma = -6.7 * DEG + (-88 + 6.7) * DEG * _ss(t, 6.0, 14.0) + (88 - 2) * DEG * _ss(t, 51.0, 62.0)
    chi_dot = 2 * np.pi / 2.3 * spin + 0.25 * _ss(t, 6.0, 7.0) * (1 - _ss(t, 7.0, 9.0))
    chi = np.concatenate([[0.0], np.cumsum(0.5 * (chi_dot[1:] + chi_dot[:-1]) * dt)])
    # end 45 deg starboard of the initial heading
    want = 45 * DEG + 2 * np.pi * math.floor(chi[-1] / (2 * np.pi))
    chi = chi + (want - chi[-1]) * _ss(t, 49.0, 62.0)
    vel = np.column_stack([V * np.cos(gamma) * np.cos(chi), V * np.cos(gamma) * np.sin(chi), -V * np.sin(gamma)])
    pos = np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * dt, axis=0)])
    phi = 10 * DEG * osc + 15 * DEG * spin
    theta = gamma + alpha
    psi = chi + 0.4 * beta
    quat = np.array([quaternion_from_euler(a, b_, c) for a, b_, c in zip(phi, theta, psi)])
    n = len(t)
    x = np.zeros((n, 13))
    x[:, IX["V"]], x[:, IX["alpha"]], x[:, IX["beta"]] = V, alpha, beta
    x[:, IX["q0"]:IX["q3"] + 1] = quat
    x[:, IX["north"]], x[:, IX["east"]] = pos[:, 0], pos[:, 1]
    x[:, IX["altitude"]] = 10000 * FT - pos[:, 2]
    y = np.zeros((n, len(OUTPUT_NAMES)))
    for i in range(n):
        C = np.array(dcm_body_from_ned(*quat[i]))
        w = C @ np.array([0.0, 0.0, chi_dot[i]]) + np.array([0.3, 0.1, -0.2]) * osc[i]
        xw = np.array([math.cos(alpha[i]) * math.cos(beta[i]), math.sin(beta[i]),
                       math.sin(alpha[i]) * math.cos(beta[i])])
        Om = float(w @ xw)
        x[i, IX["p"]:IX["r"] + 1] = w
        y[i, IY["Omega"]], y[i, IY["omega_star"]] = Om, Om * b / (2 * V[i])
        y[i, [IY["p_rot"], IY["q_rot"], IY["r_rot"]]] = Om * xw
        y[i, [IY["phi"], IY["theta"], IY["psi"]]] = euler_from_quaternion(*quat[i])
    y[:, IY["gamma"]] = gamma
    y[:, IY["nz"]] = np.cos(gamma) + 0.8 * spin + 2.5 * _ss(t, 52, 56) * (1 - _ss(t, 58, 64)) + 0.3 * osc
    u = np.zeros((n, 4))
    u[:, IU["de"]] = -2.6 * DEG + (-25 + 2.6) * DEG * _ss(t, 5.0, 5.3) * (1 - _ss(t, 48.5, 48.8))
    u[:, IU["dr"]] = (1.8 * DEG + (-25 - 1.8) * DEG * _ss(t, 6.1, 6.4) + 50 * DEG * _ss(t, 45.0, 45.3)
                      - (25 - 1.8) * DEG * _ss(t, 48.5, 48.8))
    u[:, IU["da"]] = -1.9 * DEG
    return FakeTrajectory(t, x, u, y, LABEL)


@pytest.fixture(scope="module")
def fake():
    return fake_trajectory()


@pytest.fixture(scope="module")
def rendered(fake, tmp_path_factory):
    out = tmp_path_factory.mktemp("plots")
    return out, trajectory.plot_manoeuvre(fake, out, events=EVENTS)


def test_fake_is_the_report_manoeuvre(fake):
    alt_ft = fake.x[:, IX["altitude"]] / FT
    assert 7000 < alt_ft[0] - alt_ft[-1] < 12000
    assert np.allclose(np.linalg.norm(fake.x[:, 6:10], axis=1), 1.0)


def test_every_figure_written_and_not_blank(rendered):
    from matplotlib.image import imread

    out, paths = rendered
    expected = list(trajectory.FIGURE_NAMES) + list(flightpath.FIGURE_NAMES)
    assert [p.name for p in paths] == expected
    assert len(paths) == 10
    for p in paths:
        assert p.parent == out and p.is_file()
        assert p.stat().st_size > 10_000, p.name
        img = imread(p)
        assert img.ndim == 3 and img.shape[0] > 400 and img.shape[1] > 400
        assert float(img[..., :3].var()) > 1e-3, p.name


def test_event_free_call_and_label_fallback(fake, tmp_path):
    n = int(np.searchsorted(fake.t, 30.0))  # shorter (faster); no events: windows from time fractions
    short = FakeTrajectory(fake.t[:n], fake.x[:n], fake.u[:n], fake.y[:n], fake.label)
    paths = trajectory.plot_manoeuvre(short, tmp_path)
    assert len(paths) == 10 and all(p.stat().st_size > 10_000 for p in paths)


def test_flightpath_alone_with_other_interval(fake, tmp_path):
    n = int(np.searchsorted(fake.t, 20.0))  # only the entry: the later windows clip to the span
    short = FakeTrajectory(fake.t[:n], fake.x[:n], fake.u[:n], fake.y[:n], fake.label)
    paths = flightpath.plot_flightpath_3d(short, tmp_path, label="explicit label", events=EVENTS, every_s=4.0)
    assert [p.name for p in paths] == list(flightpath.FIGURE_NAMES)
    with pytest.raises(ValueError):
        flightpath.plot_flightpath_3d(fake, tmp_path, every_s=0.0)


def _nose_direction(phi, theta, psi):
    q = quaternion_from_euler(phi, theta, psi)
    geo = flightpath.aircraft_geometry(q, position_ned=(100.0, -50.0, -3000.0), scale=3.0)
    d = geo["nose"] - geo["tail"]
    return geo, d / np.linalg.norm(d)


def test_aircraft_image_nose_east_at_heading_90():
    geo, d = _nose_direction(0.0, 0.0, 90 * DEG)
    np.testing.assert_allclose(d, [0.0, 1.0, 0.0], atol=1e-12)
    # level: wing tips at the same height, starboard wing tip to the south (right of an eastward nose)
    assert geo["starboard_tip"][0] < geo["port_tip"][0]
    assert abs(geo["starboard_tip"][2] - geo["port_tip"][2]) < 1e-9
    # fin up (altitude = -down), the image 3 times life size
    assert geo["fin_top"][2] < geo["tail"][2]
    span = np.linalg.norm(geo["starboard_tip"] - geo["port_tip"])
    np.testing.assert_allclose(span, 3.0 * flightpath.SPAN_M, rtol=0.02)


def test_aircraft_image_nose_down_at_theta_minus_90():
    _, d = _nose_direction(0.0, -90 * DEG, 30 * DEG)
    np.testing.assert_allclose(d, [0.0, 0.0, 1.0], atol=1e-7)


def test_aircraft_image_bank_right_lowers_starboard_wing():
    geo, _ = _nose_direction(30 * DEG, 0.0, 0.0)
    assert geo["starboard_tip"][2] > geo["port_tip"][2]  # down is +


def test_unnormalised_quaternion_same_image():
    q = quaternion_from_euler(0.2, -0.4, 1.0)
    a = flightpath.aircraft_geometry(q, scale=2.0)
    b = flightpath.aircraft_geometry(2.5 * q, scale=2.0)
    np.testing.assert_allclose(a["wing"], b["wing"], atol=1e-12)


def test_label_from_simulate_style_fields():
    from spin_ocp.plots import style

    @dataclass(frozen=True)
    class Other:
        aircraft_label: str = "Wamira-like trainer"
        provenance: str = "SYNTHETIC data"

    assert style.provenance(Other()) == "Wamira-like trainer - SYNTHETIC data"
    assert style.provenance(Other(), label="given") == "given"
    assert "SYNTHETIC" in style.provenance(fake_trajectory(dt=1.0))


def test_calibration_history_draws_a_search_that_meets_every_band(tmp_path):
    """A set that meets every band scores exactly 0: the history's axis must still draw it (a pure
    log axis has no place for 0 and warns, which this suite turns into an error)."""
    from spin_ocp.plots.calibration import plot_history

    png = plot_history([40.0, 0.3, 2e-5, 0.0, 0.0], {"a": 0.0, "b": 0.0}, tmp_path / "h.png", "test")
    assert png.stat().st_size > 10_000
    png = plot_history([0.0], {"a": 0.0}, tmp_path / "h1.png")  # one evaluation, already feasible
    assert png.stat().st_size > 10_000
    png = plot_history([40.0, 0.3], {"a": 0.1, "b": 0.0}, tmp_path / "h2.png")
    assert png.stat().st_size > 10_000
