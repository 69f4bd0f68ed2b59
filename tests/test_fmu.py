"""The spin model as an FMU, checked by FMPy (a client spin_ocp did not write).

The FMUs are built once per module (FMI 2.0 and FMI 3.0, model exchange + co-simulation, with
directional derivatives). FMPy validates them, flies the Table-1 spin and the anti-spin rudder
with its own drivers (CVODE for model exchange), and the results are compared with SpinModel integrated by
CasADi CVODES (rtol = atol = 1e-10) to V 1e-4 m/s, angles 1e-4 deg, rates 1e-5 rad/s.

FMPy sets continuous inputs only at communication (output) points and holds them in between
(its input derivatives for co-simulation assume 9 inputs in FMPy 0.3.32 and fail here), so the
schedule test gives FMPy and SpinModel the same explicit staircase: the rate-limited anti-spin
ramp sampled every output interval. The FMU's own input interpolation
(fmi2SetRealInputDerivatives) is checked separately against the exact ramp.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import fmpy  # a declared test dependency (the test extra): FMI client spin_ocp did not write
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.validation import validate_fmu

import spin_ocp
from spin_ocp.dynamics import CONTROL_NAMES, OUTPUT_NAMES, STATE_NAMES
from spin_ocp.fmu import FmuError, build_fmu
from spin_ocp.fmu.build import fmi_platform
from spin_ocp.fmu.check import held_schedule, recovery_schedule
from spin_ocp.simulate import ControlSchedule, simulate
from spin_ocp.units import DEG, FT

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(shutil.which("gcc") is None, reason="building the FMU needs gcc")]

TOL_V, TOL_ANGLE, TOL_RATE = 1e-4, 1e-4 * DEG, 1e-5  # m/s, rad, rad/s
T_FINAL, DT = 10.0, 1 / 60  # s; output (communication) interval
ANGLES = ("phi", "theta", "psi")


@pytest.fixture(scope="module")
def fmu(aircraft, tmp_path_factory):
    return str(build_fmu(aircraft, tmp_path_factory.mktemp("fmu")))


@pytest.fixture(scope="module")
def spin(model):
    """The Table-1 spin mode (de = dr = -25 deg, da = 0, 10 000 ft): (x0, u)."""
    from spin_ocp.spin.modes import find_spin_modes

    u = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
    modes = [m for m in find_spin_modes(model, u, 10000 * FT) if m.stable and m.alpha > 40 * DEG]
    assert len(modes) == 1
    return modes[0].x, u


def start_values(x0, u):
    sv = {f"x0_{n}": float(v) for n, v in zip(STATE_NAMES, x0)}
    sv.update({n: float(v) for n, v in zip(CONTROL_NAMES, u)})
    return sv


def fly(fmu, kind, x0, u, signal=None, **kw):
    """FMPy's simulate_fmu with ``kind`` 'CoSimulation' or 'ModelExchange' (CVODE, rtol 1e-10)."""
    opts = dict(fmi_type=kind, stop_time=T_FINAL, output_interval=DT, start_values=start_values(x0, u),
                output=list(STATE_NAMES) + list(ANGLES), input=signal)
    if kind == "ModelExchange":
        opts.update(relative_tolerance=1e-10, record_events=False)
    return fmpy.simulate_fmu(fmu, **{**opts, **kw})


def reference(model, x0, schedule):
    return simulate(model, x0, schedule, T_FINAL, dt_out=DT, rtol=1e-10, atol=1e-10)


def assert_agrees(res, ref):
    np.testing.assert_allclose(res["time"], ref.t, atol=1e-9)
    X = np.column_stack([res[n] for n in STATE_NAMES])
    d = np.abs(X - ref.x)
    assert d[:, 0].max() <= TOL_V
    assert d[:, 1:3].max() <= TOL_ANGLE
    assert d[:, 3:6].max() <= TOL_RATE
    for name in ANGLES:
        err = np.abs(np.angle(np.exp(1j * (res[name] - ref.column(name)))))  # psi wraps at +-pi
        assert err.max() <= TOL_ANGLE, name


def staircase(aircraft, u, t_anti=1.0):
    """The report's anti-spin rudder (dr -25 -> +25 deg at the rate limit from t_anti), rudder and
    elevator centred 3.5 s later (``check.recovery_schedule``), sampled every DT and held:
    (ControlSchedule without rate limits, FMPy input signal)."""
    return held_schedule(aircraft, recovery_schedule(aircraft, u, t_anti), T_FINAL, DT)


# ------------------------------------------------------------------------------------ structure
def test_fmpy_validates(fmu):
    assert validate_fmu(fmu) == []


def test_model_description(fmu, aircraft):
    md = fmpy.read_model_description(fmu)
    assert md.fmiVersion == "2.0" and md.modelExchange and md.coSimulation
    assert md.numberOfContinuousStates == len(STATE_NAMES) == 13
    assert md.modelExchange.providesDirectionalDerivative and md.coSimulation.canInterpolateInputs
    v = {s.name: s for s in md.modelVariables}
    assert [d.variable.name for d in md.derivatives] == [f"der({n})" for n in STATE_NAMES]
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATE_NAMES)
    assert [o.variable.name for o in md.outputs] == list(OUTPUT_NAMES)
    lim = aircraft.controls.limits
    for name in ("de", "dr", "da"):
        assert v[name].causality == "input" and v[name].unit == "rad"
        assert (float(v[name].min), float(v[name].max)) == lim[name]
    assert (float(v["thrust"].min), float(v["thrust"].max)) == (0.0, aircraft.thrust.max_N)
    assert v["thrust"].unit == "N" and v["V"].unit == "m/s" and v["p"].unit == "rad/s"
    assert v["qbar"].unit == "Pa" and v["der(V)"].unit == "m/s2" and v["theta"].displayUnit == "deg"
    units = {u.name: u for u in md.unitDefinitions}
    assert units["N"].baseUnit.kg == 1 and units["N"].baseUnit.s == -2
    assert all(v[f"x0_{n}"].causality == "parameter" for n in STATE_NAMES)
    with zipfile.ZipFile(fmu) as zf:
        names = set(zf.namelist())
    assert {"sources/spin_fmu.c", "sources/spin_fmu_model.c", "sources/fmi2Functions.h",
            "binaries/{}/wamira_like{}".format(*fmi_platform("2")), "documentation/index.html",
            "documentation/licenses/fmi2_headers.txt"} <= names


def test_provenance_synthetic(fmu, aircraft):
    md = fmpy.read_model_description(fmu)
    meta = (aircraft.folder / "metadata.toml").read_text()
    assert "SYNTHETIC" in md.description
    with zipfile.ZipFile(fmu) as zf:
        doc = zf.read("documentation/index.html").decode()
    import tomllib

    statement = tomllib.loads(meta)["statement"]
    assert statement in md.description and statement.replace("'", "&#x27;") in doc
    assert "NASA" not in md.description


def test_provenance_notice_from_metadata(aircraft, tmp_path):
    """An aircraft with NASA-style metadata: its notice, licence and notice file go into the FMU."""
    import tomllib
    from html import escape

    folder = tmp_path / "noticed"
    shutil.copytree(aircraft.folder, folder, ignore=shutil.ignore_patterns("raw"))
    meta = tomllib.loads((folder / "metadata.toml").read_text())
    notice = "Copyright 2009 Example Agency. All Other Rights Reserved."
    (folder / "metadata.toml").write_text(
        f'statement = "Converted example data base, not synthetic"\nlicence = "Example Licence 1.3"\n'
        f'notice = "{notice}"\naircraft = "{meta["aircraft"]}"\n')
    (folder / "aircraft.toml").write_text((folder / "aircraft.toml").read_text()
                                          .replace("synthetic = true", "synthetic = false")
                                          .replace('name = "wamira_like"', 'name = "noticed-1"'))
    (folder / "EXAMPLE_NOTICE.md").write_text("notice file\n")
    ac = spin_ocp.load_aircraft(folder)
    path = build_fmu(ac, tmp_path / "out", kind="cs", directional=False)
    assert path.name == "noticed_1.fmu"
    md = fmpy.read_model_description(str(path))
    assert notice in md.description and md.copyright == notice and md.license == "Example Licence 1.3"
    assert "SYNTHETIC" not in md.description and not md.modelExchange
    with zipfile.ZipFile(path) as zf:
        assert zf.read("documentation/licenses/EXAMPLE_NOTICE.md") == b"notice file\n"
        assert escape(notice) in zf.read("documentation/index.html").decode()
    assert validate_fmu(str(path)) == []
    res = fmpy.simulate_fmu(str(path), stop_time=0.1, output_interval=0.05)  # built without ME, flies as CS
    assert np.all(np.isfinite(res["theta"]))


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_rebuilds_the_binary_from_sources(aircraft, tmp_path, monkeypatch, version):
    """FMPy's own CMake build of sources/ (what another platform would do) gives the same FMU."""
    import sys

    from fmpy.build import build_platform_binary

    monkeypatch.setenv("PATH", os.path.dirname(sys.executable) + os.pathsep + os.environ.get("PATH", ""))
    if shutil.which("cmake") is None:
        pytest.skip("FMPy's rebuild needs cmake (installed with fmpy from the package index)")
    path = build_fmu(aircraft, tmp_path / "built", fmi_version=version, directional=False)
    rebuilt = tmp_path / "rebuilt"
    with zipfile.ZipFile(path) as zf:
        zf.extractall(rebuilt)
    shutil.rmtree(rebuilt / "binaries")
    (tmp_path / "cmake").mkdir()
    build_platform_binary(str(rebuilt), build_dir=str(tmp_path / "cmake"))
    plat, suffix = fmi_platform(str(version))
    assert (rebuilt / "binaries" / plat / ("wamira_like" + suffix)).exists()
    for kind in ("CoSimulation", "ModelExchange"):
        a, b = (fmpy.simulate_fmu(str(f), fmi_type=kind, stop_time=1.0, output_interval=0.1, output=list(STATE_NAMES))
                for f in (path, rebuilt))
        for n in STATE_NAMES:
            np.testing.assert_allclose(b[n], a[n], rtol=1e-12, atol=1e-12)


def _gtm_mat():
    name = "T2_polynomial_aerodatabase.mat"
    for d in (os.environ.get("SPIN_OCP_GTM_DIR"), Path(__file__).resolve().parents[2] / "shared" / "data" / "gtm_t2"):
        if d and (Path(d) / name).is_file():
            return Path(d) / name
    return None


@pytest.mark.skipif(_gtm_mat() is None, reason="NASA's T2_polynomial_aerodatabase.mat not found (set SPIN_OCP_GTM_DIR)")
def test_imported_gtm_fmu_carries_nasa_notice(tmp_path):
    """The real importer's metadata: NASA's notice, NOSA 1.3 and NOSA_NOTICE.md travel with the FMU."""
    from spin_ocp.importers import import_gtm
    from spin_ocp.importers.gtm import LICENCE, NASA_NOTICE

    ac = spin_ocp.load_aircraft(import_gtm(_gtm_mat(), tmp_path / "gtm_t2"))
    path = build_fmu(ac, tmp_path / "out", kind="cs", directional=False)
    md = fmpy.read_model_description(str(path))
    assert NASA_NOTICE in md.description and md.copyright == NASA_NOTICE and md.license == LICENCE
    assert "SYNTHETIC" not in md.description
    with zipfile.ZipFile(path) as zf:
        assert "documentation/licenses/NOSA_NOTICE.md" in zf.namelist()
    assert validate_fmu(str(path)) == []
    res = fmpy.simulate_fmu(str(path), stop_time=0.5, output_interval=0.1, output=["V", "altitude"])
    assert np.all(np.isfinite(res["V"])) and res["altitude"][-1] < res["altitude"][0]


# ------------------------------------------------------------------------ flying it with FMPy
@pytest.mark.parametrize("kind", ["CoSimulation", "ModelExchange"])
def test_table1_spin_matches_spinmodel(fmu, model, spin, kind):
    x0, u = spin
    ref = reference(model, x0, ControlSchedule.build(model.aircraft, [0.0], [u]))
    assert_agrees(fly(fmu, kind, x0, u), ref)


@pytest.mark.parametrize("kind", ["CoSimulation", "ModelExchange"])
def test_anti_spin_rudder_matches_spinmodel(fmu, model, spin, kind):
    x0, u = spin
    sched, sig = staircase(model.aircraft, u)
    ref = reference(model, x0, sched)
    assert np.ptp(ref.column("r")) > 0.5  # the rudder really changes the motion
    assert_agrees(fly(fmu, kind, x0, u, signal=sig), ref)


def test_input_derivatives_follow_the_ramp(fmu, model, spin):
    """fmi2SetRealInputDerivatives: the exact rate-limited ramp inside each communication step."""
    x0, u = spin
    ramp = ControlSchedule.from_events(model.aircraft, u, [(0.5, {"dr": 25 * DEG})])
    t_out = np.array([0.0, 0.5, 0.9, ramp.times[-1], 2.0])  # every breakpoint is a communication point
    ref = simulate(model, x0, ramp, 2.0, dt_out=0.01, rtol=1e-10, atol=1e-10)
    with slave(fmu, x0, u) as s:
        vr_u = [s.vr[n] for n in CONTROL_NAMES]
        for t0, t1 in zip(t_out[:-1], t_out[1:]):
            s.fmu.setReal(vr_u, list(ramp.value_right(t0)))
            slope = (ramp.value_left(t1) - ramp.value_right(t0)) / (t1 - t0)
            s.fmu.setRealInputDerivatives(vr_u, [1] * 4, list(slope))
            s.fmu.doStep(t0, t1 - t0)
        x = np.array(s.fmu.getReal([s.vr[n] for n in STATE_NAMES]))
        dr_end = s.fmu.getReal([s.vr["dr"]])[0]
    assert dr_end == pytest.approx(25 * DEG, abs=1e-12)
    ref_x = ref.x[-1]
    assert abs(x[0] - ref_x[0]) <= TOL_V
    assert np.abs(x[1:3] - ref_x[1:3]).max() <= TOL_ANGLE
    assert np.abs(x[3:6] - ref_x[3:6]).max() <= TOL_RATE


def test_directional_derivatives_are_the_jacobian(fmu, model, spin):
    import casadi as ca

    x0, u = spin
    xs, us = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
    xu = ca.vertcat(xs, us)
    jac = ca.Function("j", [xs, us], [ca.jacobian(model.f(xs, us), xu), ca.jacobian(model.outputs(xs, us), xu)])
    J_f, J_y = (np.asarray(m) for m in jac(x0, u))
    with model_instance(fmu, x0, u) as m:
        known = [m.vr[n] for n in STATE_NAMES] + [m.vr[n] for n in CONTROL_NAMES]
        unknown_f = [m.vr[f"der({n})"] for n in STATE_NAMES]
        unknown_y = [m.vr[n] for n in OUTPUT_NAMES]
        rng = np.random.default_rng(13)
        for _ in range(3):
            seed = rng.normal(size=17)
            d_f = np.array(m.fmu.getDirectionalDerivative(unknown_f, known, list(seed)))
            d_y = np.array(m.fmu.getDirectionalDerivative(unknown_y, known, list(seed)))
            np.testing.assert_allclose(d_f, J_f @ seed, rtol=1e-10, atol=1e-10 * np.abs(J_f).max())
            np.testing.assert_allclose(d_y, J_y @ seed, rtol=1e-10, atol=1e-10 * np.abs(J_y).max())


# ------------------------------------------------------------------------------ bad use
class _Instance:
    def __init__(self, fmu, cls, x0, u):
        md = fmpy.read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.dir = fmpy.extract(fmu)
        ident = (md.coSimulation if cls is FMU2Slave else md.modelExchange).modelIdentifier
        self.fmu = cls(guid=md.guid, unzipDirectory=self.dir, modelIdentifier=ident, instanceName="t")
        self.x0, self.u = x0, u

    def __enter__(self):
        f = self.fmu
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.setReal([self.vr[f"x0_{n}"] for n in STATE_NAMES], list(self.x0))
        f.setReal([self.vr[n] for n in CONTROL_NAMES], list(self.u))
        f.enterInitializationMode()
        f.exitInitializationMode()
        if isinstance(f, FMU2Model):
            f.enterContinuousTimeMode()
        return self

    def __exit__(self, *exc):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def slave(fmu, x0, u):
    return _Instance(fmu, FMU2Slave, x0, u)


def model_instance(fmu, x0, u):
    return _Instance(fmu, FMU2Model, x0, u)


@pytest.mark.parametrize("name, value, words", [
    ("dr", 26 * DEG, "outside its limits"), ("de", -0.5, "outside its limits"),
    ("thrust", -1.0, "outside its limits"), ("da", float("nan"), "not a finite number"),
    ("de", float("inf"), "not a finite number"),
])
def test_bad_inputs_are_fmi_errors(fmu, spin, capsys, name, value, words):
    x0, u = spin
    for ctx in (slave(fmu, x0, u), model_instance(fmu, x0, u)):
        with ctx as s:
            before = s.fmu.getReal([s.vr[name]])
            with pytest.raises(FMICallException, match="fmi2SetReal.*error"):
                s.fmu.setReal([s.vr[name]], [value])
            assert name in capsys.readouterr().out.split(words)[0]
            assert s.fmu.getReal([s.vr[name]]) == before  # refused, not clamped
            if isinstance(s.fmu, FMU2Slave):
                s.fmu.doStep(0.0, 0.01)  # still usable
                assert np.isfinite(s.fmu.getReal([s.vr["V"]])[0])


@pytest.mark.parametrize("h", [0.0, -0.01, float("nan")])
def test_bad_communication_step_is_fmi_error(fmu, spin, capsys, h):
    x0, u = spin
    with slave(fmu, x0, u) as s:
        with pytest.raises(FMICallException, match="fmi2DoStep.*error"):
            s.fmu.doStep(0.0, h)
        assert "must be positive" in capsys.readouterr().out
        s.fmu.doStep(0.0, 0.01)
        assert s.fmu.getReal([s.vr["V"]])[0] == pytest.approx(x0[0], abs=0.1)


def test_bad_parameters_and_states_are_fmi_errors(fmu, spin, capsys):
    x0, u = spin
    with model_instance(fmu, x0, u) as m:
        with pytest.raises(FMICallException):
            m.fmu.setReal([m.vr["x0_V"]], [50.0])  # fixed after initialisation
        with pytest.raises(FMICallException):
            m.fmu.setContinuousStates((ctypes.c_double * 13)(*[math.nan] * 13), 13)
        with pytest.raises(FMICallException):
            m.fmu.setReal([m.vr["V"]], [50.0])  # states are not set by fmi2SetReal
    out = capsys.readouterr().out
    assert "fixed after initialisation" in out and "not finite" in out
    md = fmpy.read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    with pytest.raises(FMICallException):
        s.setReal([vr["rk4_step"]], [0.0])
    assert "rk4_step" in capsys.readouterr().out
    s.freeInstance()
    shutil.rmtree(s.unzipDirectory, ignore_errors=True)


def test_initial_state_parameters(fmu, spin, capsys):
    """States follow x0_* before initialisation (quaternion normalised); a zero quaternion is refused."""
    x0, u = spin
    md = fmpy.read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = fmpy.extract(fmu)
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    x = np.array(x0, float)
    x[6:10] *= 3.0
    s.setReal([vr[f"x0_{n}"] for n in STATE_NAMES], list(x))
    s.enterInitializationMode()
    got = np.array(s.getReal([vr[n] for n in STATE_NAMES]))
    np.testing.assert_allclose(got, x0, rtol=1e-15, atol=1e-15)
    s.setReal([vr[f"x0_q{i}"] for i in range(4)], [0.0] * 4)
    with pytest.raises(FMICallException, match="fmi2ExitInitializationMode"):
        s.exitInitializationMode()
    assert "quaternion" in capsys.readouterr().out
    s.freeInstance()
    shutil.rmtree(d, ignore_errors=True)


def test_wrong_guid_is_refused(fmu):
    md = fmpy.read_model_description(fmu)
    d = fmpy.extract(fmu)
    s = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier)
    with pytest.raises(Exception, match="instantiate"):
        s.instantiate()
    s.freeLibrary()
    shutil.rmtree(d, ignore_errors=True)


# ------------------------------------------------------------------------- API and CLI
def test_build_refusals(aircraft, tmp_path):
    with pytest.raises(FmuError, match="unknown FMI version"):
        build_fmu(aircraft, tmp_path, fmi_version=4)
    with pytest.raises(FmuError, match="kind"):
        build_fmu(aircraft, tmp_path, kind="hybrid")
    with pytest.raises(FmuError, match="step"):
        build_fmu(aircraft, tmp_path, step=0.0)
    with pytest.raises(FmuError, match="outside its limits"):
        build_fmu(aircraft, tmp_path, u0=[-30 * DEG, 0, 0, 0])
    assert not list(tmp_path.iterdir())


def test_cli(tmp_path, capsys, fmu):
    from spin_ocp import fmu as fmu_api
    from spin_ocp.cli import fmu as fmu_cli
    from spin_ocp.cli import main

    assert fmu_cli.DEFAULT_STEP_S == fmu_api.DEFAULT_STEP_S

    shutil.copy(fmu, tmp_path / "wamira_like.fmu")
    assert main(["fmu", "--aircraft", "wamira_like", "--out", str(tmp_path)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err
    out = tmp_path / "cs"
    assert main(["fmu", "--aircraft", "wamira_like", "--out", str(out), "--kind", "cs",
                 "--no-directional-derivatives", "--check"]) == 0
    md = fmpy.read_model_description(str(out / "wamira_like.fmu"))
    assert md.coSimulation and not md.modelExchange and not md.coSimulation.providesDirectionalDerivative
    assert str(out / "wamira_like.fmu") in capsys.readouterr().out
    assert json.loads((out / "fmu.json").read_text())["synthetic"] is True
    check = json.loads((out / "fmu_check.json").read_text())["cases"]
    assert set(check) == {"spin", "anti_spin_rudder"} and all(set(c) == {"cs"} for c in check.values())
    for e in (c["cs"] for c in check.values()):
        assert e["V_mps"] <= TOL_V and e["alpha_beta_deg"] <= TOL_ANGLE / DEG and e["rates_radps"] <= TOL_RATE
    assert (out / "fmu_vs_spinmodel.png").stat().st_size > 10000


def test_xml_is_consistent_with_the_c_layout(fmu):
    """Value references are positions in ModelVariables (what the C wrapper assumes)."""
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        config = zf.read("sources/spin_fmu_config.h").decode()
    svs = root.find("ModelVariables").findall("ScalarVariable")
    assert [int(s.get("valueReference")) for s in svs] == list(range(len(svs)))
    assert f'#define SPIN_FMU_GUID "{root.get("guid")}"' in config
    assert f"#define VR_STEP {len(svs) - 2}" in config and f"#define VR_TIME {len(svs) - 1}" in config


# ------------------------------------------------------------------------------------ FMI 3.0
@pytest.fixture(scope="module")
def fmu3(aircraft, tmp_path_factory):
    return str(build_fmu(aircraft, tmp_path_factory.mktemp("fmu3"), fmi_version=3))


def test_fmi3_validates_and_describes(fmu3, aircraft):
    assert validate_fmu(fmu3) == []
    md = fmpy.read_model_description(fmu3)
    assert md.fmiVersion == "3.0" and md.modelExchange and md.coSimulation
    v = {s.name: s for s in md.modelVariables}
    assert v["time"].causality == "independent"
    assert (float(v["dr"].min), float(v["dr"].max)) == aircraft.controls.limits["dr"]
    assert [d.variable.derivative.name for d in md.derivatives] == list(STATE_NAMES)
    assert "SYNTHETIC" in md.description
    with zipfile.ZipFile(fmu3) as zf:
        names = set(zf.namelist())
        xml = zf.read("modelDescription.xml").decode()
    assert xml.count('providesDirectionalDerivatives="true"') == 2
    assert {"binaries/{}/wamira_like{}".format(*fmi_platform("3")), "sources/buildDescription.xml",
            "sources/fmi3Functions.h", "documentation/licenses/fmi3_headers.txt"} <= names


@pytest.mark.parametrize("kind", ["CoSimulation", "ModelExchange"])
def test_fmi3_flies_like_spinmodel(fmu3, model, spin, kind):
    x0, u = spin
    sched, sig = staircase(model.aircraft, u)
    assert_agrees(fly(fmu3, kind, x0, u, signal=sig), reference(model, x0, sched))


def test_fmi3_bad_use_and_derivatives(fmu3, model, spin, capsys):
    import casadi as ca
    from fmpy.fmi3 import FMU3Slave

    x0, u = spin
    md = fmpy.read_model_description(fmu3)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    d = fmpy.extract(fmu3)
    s = FMU3Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier)
    s.instantiate()
    s.setFloat64([vr[f"x0_{n}"] for n in STATE_NAMES], list(x0))
    s.setFloat64([vr[n] for n in CONTROL_NAMES], list(u))
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    with pytest.raises(FMICallException, match="fmi3SetFloat64"):
        s.setFloat64([vr["dr"]], [26 * DEG])
    with pytest.raises(FMICallException, match="fmi3SetFloat64"):
        s.setFloat64([vr["da"]], [math.nan])
    with pytest.raises(FMICallException, match="fmi3DoStep"):
        s.doStep(0.0, 0.0)
    out = capsys.readouterr().out
    assert "outside its limits" in out and "not a finite number" in out and "must be positive" in out
    xs, us = ca.MX.sym("x", 13), ca.MX.sym("u", 4)
    J = np.asarray(ca.Function("j", [xs, us], [ca.jacobian(model.f(xs, us), ca.vertcat(xs, us))])(x0, u))
    seed = np.random.default_rng(3).normal(size=17)
    known = [vr[n] for n in STATE_NAMES] + [vr[n] for n in CONTROL_NAMES]
    got = np.array(s.getDirectionalDerivative([vr[f"der({n})"] for n in STATE_NAMES], known, list(seed)))
    np.testing.assert_allclose(got, J @ seed, rtol=1e-10, atol=1e-10 * np.abs(J).max())
    s.doStep(0.0, 0.01)
    assert s.getFloat64([vr["time"]])[0] == pytest.approx(0.01)
    s.terminate()
    s.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
