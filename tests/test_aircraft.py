"""Aircraft definitions: loading by name and path, and clear errors for bad aircraft.toml files."""

import shutil

import numpy as np
import pytest

from spin_ocp import load_aircraft
from spin_ocp.aircraft import TABLES_DIR
from spin_ocp.errors import AircraftError, ControlLimitError
from spin_ocp.units import DEG


def test_load_by_name_and_by_path_agree():
    a = load_aircraft("wamira_like")
    b = load_aircraft(TABLES_DIR / "wamira_like")
    assert a.geometry == b.geometry and a.mass == b.mass
    assert a.synthetic and "SYNTHETIC" in a.label


def test_inertia_tensor_is_symmetric_positive_and_physical(aircraft):
    inertia = aircraft.mass.inertia
    assert np.allclose(inertia, inertia.T)
    ev = np.linalg.eigvalsh(inertia)
    assert ev.min() > 0 and 2 * ev.max() <= ev.sum()


def test_instances_do_not_share_models():
    a, b = load_aircraft("wamira_like"), load_aircraft("wamira_like")
    assert a.aero is not b.aero and a.aero is a.aero


def test_unknown_aircraft_names_the_shipped_ones():
    with pytest.raises(AircraftError, match="unknown aircraft 'nope'.*wamira_like"):
        load_aircraft("nope")


@pytest.fixture
def copy_dir(tmp_path):
    dst = tmp_path / "ac"
    shutil.copytree(TABLES_DIR / "wamira_like", dst, ignore=shutil.ignore_patterns("raw"))
    return dst


@pytest.mark.parametrize("old,new,message", [
    ("Ixx_kgm2 = ", "Ixx_kgm2 = 30000.0  # instead of ", "inertia tensor is not physical"),
    ("b_m = 11.0", "b_m = -11.0", "'b_m' must be positive"),
    ("[thrust]", "colour = 'red'\n[thrust]", r"unknown key\(s\) \['colour'\]"),
    ("de_deg = [-25.0, 23.0]", "de_deg = [5.0, 23.0]", "must be \\[min, max\\] with min < 0 < max"),
    ("damping = \"diagonal\"", "damping = \"sometimes\"", "damping must be 'diagonal' or 'full'"),
    ("S_m2 = 20.0\n", "", "missing key 'S_m2'"),
])
def test_bad_aircraft_toml_gives_specific_error(copy_dir, old, new, message):
    f = copy_dir / "aircraft.toml"
    text = f.read_text()
    assert old in text
    f.write_text(text.replace(old, new))
    with pytest.raises(AircraftError, match=message):
        load_aircraft(copy_dir)


def test_not_toml(copy_dir):
    (copy_dir / "aircraft.toml").write_text("this is [not toml")
    with pytest.raises(AircraftError, match="not valid TOML"):
        load_aircraft(copy_dir)


def test_control_limit_check_names_control_and_limits(aircraft):
    aircraft.controls.check("dr", -25 * DEG)
    with pytest.raises(ControlLimitError, match=r"dr = -30 deg is outside its limits \[-25, 25\] deg"):
        aircraft.controls.check("dr", -30 * DEG)


def test_control_limits_beyond_the_tables_are_refused(copy_dir):
    f = copy_dir / "aircraft.toml"
    f.write_text(f.read_text().replace("dr_deg = [-25.0, 25.0]", "dr_deg = [-30.0, 25.0]"))
    ac = load_aircraft(copy_dir)
    with pytest.raises(AircraftError, match="control limits of dr .* exceed the table range"):
        ac.aero


@pytest.mark.parametrize("old,new,message", [
    ("max_N = 6000.0", "max_N = -1.0", "'max_N' must be >= 0"),
    ("max_N = 6000.0", "max_N = \"lots\"", "'max_N' must be a number"),
    ("n_min = -3.0", "n_min = [1, 2]", r"\[envelope\]: key 'n_min' must be a number"),
])
def test_non_numeric_or_negative_values_are_refused(copy_dir, old, new, message):
    f = copy_dir / "aircraft.toml"
    f.write_text(f.read_text().replace(old, new))
    with pytest.raises(AircraftError, match=message):
        load_aircraft(copy_dir)
