"""The report's stall-spin-recovery manoeuvre on the shipped (SYNTHETIC) tables, starboard and
port, against the requirement bands of Hill & Martin (1990) section 6.2 and Table 1.

Every number is computed here from the time history (independently of
``spin_ocp.synthetic.targets``, which is cross-checked against it). The bands are requirements;
the ones the shipped tables miss are marked ``xfail(strict=True)`` with the measured miss,
so the test suite says which they are and notices when one starts to pass.
"""

import math

import numpy as np
import pytest

from spin_ocp.units import DEG, FT, KT

#: the requirements (report section 6.2, figs 11-20, and Table 1)
BANDS = {
    "entry_max_speed_kt": (-math.inf, 95.0),
    "entry_min_speed_kt": (65.0, 85.0),
    "entry_time_to_alpha40_s": (-math.inf, 12.0),
    "spin_alpha_deg": (46.0, 51.0),
    "spin_omega_star": (0.33, 0.39),
    "spin_period_s": (2.1, 2.5),
    "recovery_time_s": (-math.inf, 4.0),
    "peak_speed_after_anti_spin_s": (0.0, math.inf),
    "peak_speed_kt": (190.0, 250.0),
    "max_gamma_after_50s_deg": (-math.inf, 15.0),
    "abs_final_gamma_deg": (-math.inf, 20.0),
    "heading_change_deg": (15.0, 75.0),
    "altitude_lost_ft": (7500.0, 10500.0),
}
TABLE1 = {"alpha_deg": (46.0, 52.0), "omega_star": (0.30, 0.38), "V_mps": (42.0, 48.0),
          "beta_deg": (-7.0, -3.0), "Rs_m": (0.8, 1.5)}
GLIDE = {"alpha_deg": (7.0, 9.5), "gamma_deg": (-7.5, -5.5), "de_deg": (-4.0, -1.5)}

#: (direction, quantity) -> why the shipped tables miss it (measured; MODEL.md). The v6 tables meet every
#: band in both directions (MODEL.md section 18); v5 missed both recoveries and the port end heading.
KNOWN_MISSES = {}
#: directions that do not develop a spin on the shipped tables
NO_SPIN = {}


def _metrics(traj, summary, sign, b):
    """The requirement quantities from the time history (sign +1 starboard, -1 port; b span, m)."""
    t, V, alpha, gamma = traj.t, traj.column("V"), traj.column("alpha"), traj.column("gamma")
    psi = np.unwrap(traj.column("psi"))
    h = traj.column("altitude")
    Omega = traj.column("Omega")
    t_pro, t_anti = summary["stall_time_s"], summary["anti_spin_time_s"]
    out = {}
    k40 = np.nonzero((t >= t_pro) & (alpha > 40 * DEG))[0]
    t40 = t[k40[0]] if k40.size else np.nan
    entry = (t >= t_pro) & (t <= (t40 if k40.size else t_anti))
    out["entry_time_to_alpha40_s"] = t40 - t_pro
    out["entry_max_speed_kt"] = V[entry].max() / KT
    out["entry_min_speed_kt"] = V[entry].min() / KT
    win = (t >= t_anti - 10.0) & (t <= t_anti)
    turns = sign * (psi[win][-1] - psi[win][0]) / (2 * np.pi)
    out["spin_alpha_deg"] = alpha[win].mean() / DEG
    # Omega* = Omega b / 2V with Omega the rate about the flight path
    out["spin_omega_star"] = sign * np.mean(Omega[win] * b / (2 * V[win]))
    out["spin_period_s"] = 10.0 / turns if turns > 0.5 else np.nan
    # recovered: |Omega| < 0.2 rad/s from then on for at least 1 s
    rec = np.nan
    for k in np.nonzero((t >= t_anti) & (np.abs(Omega) < 0.2))[0]:
        hold = (t >= t[k]) & (t <= t[k] + 1.0)
        if t[k] + 1.0 <= t[-1] and np.all(np.abs(Omega[hold]) < 0.2):
            rec = t[k] - t_anti
            break
    out["recovery_time_s"] = rec
    k = int(np.argmax(V))
    out["peak_speed_kt"] = V[k] / KT
    out["peak_speed_after_anti_spin_s"] = t[k] - t_anti
    out["max_gamma_after_50s_deg"] = gamma[t > 50.0].max() / DEG
    out["abs_final_gamma_deg"] = abs(gamma[-1]) / DEG
    d = sign * (psi[-1] - psi[0]) / DEG
    out["heading_change_deg"] = (d + 180.0) % 360.0 - 180.0
    out["altitude_lost_ft"] = (h[0] - h[-1]) / FT
    return out


@pytest.fixture(scope="module")
def flights():
    from spin_ocp import load_aircraft
    from spin_ocp.synthetic.targets import fly

    ac = load_aircraft("wamira_like")
    out = {}
    for direction, port in (("stbd", False), ("port", True)):
        traj, summary, met = fly(ac, port=port)
        out[direction] = (traj, summary, met, _metrics(traj, summary, -1.0 if port else 1.0, ac.geometry.b_m))
    return out


def _cases():
    for direction in ("stbd", "port"):
        for name in BANDS:
            why = KNOWN_MISSES.get((direction, name))
            marks = [pytest.mark.xfail(strict=True, reason=why)] if why else []
            yield pytest.param(direction, name, marks=marks, id=f"{direction}-{name}")


def test_bands_are_the_calibration_targets():
    from spin_ocp.synthetic import targets

    assert targets.MANOEUVRE_BANDS == BANDS
    assert {k: v for k, v in targets.TABLE1_BANDS.items() if k != "stable"} == TABLE1
    assert targets.GLIDE_BANDS == GLIDE


def test_metrics_agree_with_the_calibration_code(flights):
    for direction, (_, _, met, mine) in flights.items():
        for name, v in mine.items():
            theirs = met[name]
            if np.isnan(v):
                assert theirs is None, (direction, name)
            else:
                assert theirs == pytest.approx(v, rel=1e-6, abs=1e-9), (direction, name)


@pytest.mark.parametrize("direction, name", list(_cases()))
def test_manoeuvre_band(flights, direction, name):
    value = flights[direction][3][name]
    lo, hi = BANDS[name]
    assert lo <= value <= hi, f"{direction} {name} = {value:.4g}, band [{lo}, {hi}]"


def test_quiet_window_rate_counts_both_ends_of_the_hold_window():
    from spin_ocp.synthetic.targets import quiet_rate

    t = np.round(np.arange(0.0, 10.0001, 0.05), 10)
    Omega = np.where((t >= 3.0) & (t <= 4.0), -0.1, 0.3)  # quiet for exactly 1 s, from 3 s on
    assert quiet_rate(t, Omega, 0.0, 3.0, 1.0) == pytest.approx(0.1)
    assert quiet_rate(t, Omega, 0.0, 2.95, 1.0) == pytest.approx(0.3)  # no quiet window starts by then
    Omega[t == 4.0] = 0.3  # quiet 0.95 s: no longer held 1 s
    assert quiet_rate(t, Omega, 0.0, 3.0, 1.0) == pytest.approx(0.3)
    assert quiet_rate(t, Omega, 9.5, 3.0, 1.0) is None  # no 1-s window fits in the record


@pytest.mark.parametrize("direction", ["stbd", "port"])
def test_quiet_window_rate_meets_the_threshold_exactly_when_the_recovery_time_does(flights, direction):
    """The calibration scores the recovery band by the quiet-window rate: below 0.2 rad/s exactly
    when the recovery time is within the limit, for limits on both sides of the measured time."""
    from spin_ocp.synthetic.targets import quiet_rate

    traj, summary, met, mine = flights[direction]
    t_anti = summary["anti_spin_time_s"]
    limits = np.arange(0.5, 12.01, 0.25)
    # recovered within T exactly when this file's own recovery time (the first quiet start) is at most T
    answers = [bool(mine["recovery_time_s"] <= T) for T in limits]
    assert any(answers) and not all(answers)  # the limits straddle the recovery
    for T, recovered in zip(limits, answers):
        q = quiet_rate(traj.t, traj.column("Omega"), t_anti, T, summary["recovery_hold_s"])
        assert (q < 0.2) == recovered, (direction, T, q)
    assert (met["recovery_quiet_Omega_radps"] < 0.2) == (met["recovery_time_s"] <= BANDS["recovery_time_s"][1])


@pytest.mark.parametrize("direction, sign", [
    pytest.param(d, s, marks=[pytest.mark.xfail(strict=True, reason=NO_SPIN[d])] if d in NO_SPIN else [], id=d)
    for d, s in (("stbd", 1.0), ("port", -1.0))])
def test_both_directions_spin_the_right_way(flights, direction, sign):
    summary = flights[direction][1]
    assert np.sign(summary["turns"]) == sign and abs(summary["turns"]) > 4, direction
    assert summary["spin_direction"].startswith("starboard" if sign > 0 else "port")


@pytest.fixture(scope="module")
def table1_mode(model):
    from spin_ocp.spin.modes import find_spin_modes

    modes = find_spin_modes(model, np.array([-25 * DEG, -25 * DEG, 0.0, 0.0]), 10000 * FT)
    flat = [m for m in modes if 40 * DEG <= m.alpha <= 70 * DEG]
    assert flat, f"no flat mode; modes at alpha {[round(m.alpha / DEG, 1) for m in modes]} deg"
    return min(flat, key=lambda m: abs(m.alpha - 49 * DEG))


def test_table1_flat_mode(table1_mode):
    m = table1_mode
    got = {"alpha_deg": m.alpha / DEG, "omega_star": m.omega_star, "V_mps": m.V, "beta_deg": m.beta / DEG,
           "Rs_m": m.Rs}
    for name, (lo, hi) in TABLE1.items():
        assert lo <= got[name] <= hi, (name, got[name])
    assert m.stable and max(e.real for e in m.eigenvalues) < 0


def test_glide_trim_90kt(model):
    from spin_ocp.trim import rectilinear_trim

    tr = rectilinear_trim(model, 90 * KT, 10000 * FT, 0.0).to_json()
    for name, (lo, hi) in GLIDE.items():
        assert lo <= tr[name] <= hi, (name, tr[name])


def test_port_problem_file_is_the_mirror_of_the_report_manoeuvre():
    import tomllib

    from spin_ocp.synthetic.targets import MANOEUVRE_FILE, port_problem

    stbd = tomllib.loads(MANOEUVRE_FILE.read_text())
    port = tomllib.loads((MANOEUVRE_FILE.parent / "hill_martin_manoeuvre_port.toml").read_text())
    mirrored = port_problem(stbd)
    assert [e.get("dr_deg") for e in port["events"]] == [e.get("dr_deg") for e in mirrored["events"]]
    assert [e.get("dr_deg") for e in port["events"]] == [None, 25.0, -25.0, "trim"]
    for key in ("trim", "stall", "t_final_s", "dt_out_s", "rate_limits"):
        assert port[key] == stbd[key]
