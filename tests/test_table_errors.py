"""One test per kind of bad table file: each error names the file, the table and the problem."""

import dataclasses
import re
import shutil

import numpy as np
import pytest

from spin_ocp.aerodata.database import AeroDatabase, load_database, write_database
from spin_ocp.aerodata.tables import DAMPING_FULL, FORCE_MOMENT, config_tag, read_block, write_block
from spin_ocp.errors import TableError
from spin_ocp.units import DEG

ALPHA = np.array([0.0, 10.0, 20.0]) * DEG
OM = np.array([-0.5, 0.0, 0.5])


def good_block(path):
    vals = {c: np.arange(9.0).reshape(3, 3) * (k + 1) for k, c in enumerate(FORCE_MOMENT)}
    return write_block(path, {"de": 0, "dr": -25, "beta": -10}, ALPHA, OM, vals, "test block")


def lines(path):
    return path.read_text().splitlines()


def edit(path, fn):
    ls = lines(path)
    path.write_text("\n".join(fn(ls)) + "\n")
    return path


def expect(path, pattern, table="base"):
    with pytest.raises(TableError) as e:
        read_block(path, FORCE_MOMENT, table)
    msg = str(e.value)
    assert str(path) in msg, msg
    assert f"table '{table}'" in msg, msg
    assert re.search(pattern, msg), msg
    return msg


@pytest.fixture
def blk(tmp_path):
    return good_block(tmp_path / "base_de+00_dr-25_beta-10.csv")


def test_good_block_reads(blk):
    b = read_block(blk, FORCE_MOMENT, "base")
    assert b.config == pytest.approx({"de": 0.0, "dr": -25 * DEG, "beta": -10 * DEG})
    assert b.values["Cm"].shape == (3, 3)


def test_missing_row(blk):
    edit(blk, lambda ls: ls[:4] + ls[5:])  # drop (alpha 0 deg, omega_star 0.5)
    expect(blk, r"wrong shape: no row for alpha 0 deg, omega_star 0.5")


def test_missing_last_row(blk):
    edit(blk, lambda ls: ls[:-1])
    expect(blk, r"wrong shape: no row for alpha 20 deg, omega_star 0.5")


def test_ragged_row(blk):
    edit(blk, lambda ls: ls[:3] + [ls[3] + ",1.0"] + ls[4:])
    expect(blk, r"line 4 has 12 fields, header has 11")


def test_non_monotonic_alpha(blk):
    def swap(ls):  # rows of alpha 10 before alpha 0
        return ls[:2] + ls[5:8] + ls[2:5] + ls[8:]
    expect(edit(blk, swap), r"alpha breakpoints not monotonic at line 6 \(10 then 0 deg\)")


def test_non_monotonic_omega(blk):
    edit(blk, lambda ls: ls[:2] + [ls[3], ls[2]] + ls[4:])
    expect(blk, r"omega_star breakpoints not monotonic at alpha 0 deg")


def test_repeated_omega_breakpoint(blk):
    edit(blk, lambda ls: ls[:3] + [ls[2]] + ls[4:])
    expect(blk, r"repeated omega_star breakpoint -0.5 at alpha 0 deg")


def test_repeated_alpha_breakpoint(blk):
    # alpha 10 rows written twice (alpha 20 dropped): shape is right, the grid is not
    edit(blk, lambda ls: ls[:8] + ls[5:8])
    expect(blk, r"repeated alpha breakpoint 10 deg")


def test_nan(blk):
    edit(blk, lambda ls: ls[:4] + [ls[4].rsplit(",", 1)[0] + ",nan"] + ls[5:])
    expect(blk, r"non-finite value \(nan\) in column 'Cn' at line 5")


def test_inf(blk):
    edit(blk, lambda ls: ls[:4] + [ls[4].rsplit(",", 1)[0] + ",-inf"] + ls[5:])
    expect(blk, r"non-finite value \(-inf\) in column 'Cn' at line 5")


def test_not_a_number(blk):
    edit(blk, lambda ls: ls[:4] + [ls[4].rsplit(",", 1)[0] + ",1.2.3"] + ls[5:])
    expect(blk, r"line 5: not a number")


def _drop_column(ls, name):
    j = ls[1].split(",").index(name)
    return ls[:1] + [",".join(v for k, v in enumerate(ln.split(",")) if k != j) for ln in ls[1:]]


def test_missing_coefficient_column(blk):
    edit(blk, lambda ls: _drop_column(ls, "Cm"))
    expect(blk, r"missing coefficient column\(s\) \['Cm'\]")


def test_unknown_unit(blk):
    edit(blk, lambda ls: ls[:1] + [ls[1].replace("alpha_deg", "alpha_grad")] + ls[2:])
    expect(blk, r"column 'alpha_grad': unknown unit 'grad'")


def test_unit_on_coefficient(blk):
    edit(blk, lambda ls: ls[:1] + [ls[1].replace("Cm", "Cm_deg")] + ls[2:])
    expect(blk, r"column 'Cm_deg': coefficients have no unit")


def test_unknown_column(blk):
    edit(blk, lambda ls: ls[:1] + [ls[1].replace("Cm", "Cmm")] + ls[2:])
    expect(blk, r"unknown column 'Cmm'")


def test_missing_axis_column(blk):
    edit(blk, lambda ls: _drop_column(ls, "omega_star"))
    expect(blk, r"missing axis column 'omega_star'")


def test_same_quantity_twice(blk):
    edit(blk, lambda ls: ls[:1] + [ls[1] + ",alpha_rad"] + [ln + ",0" for ln in ls[2:]])
    expect(blk, r"columns 'alpha_deg' and 'alpha_rad' give the same quantity 'alpha'")


def test_non_constant_configuration_column(blk):
    edit(blk, lambda ls: ls[:4] + [ls[4].replace("-10,", "0,", 1)] + ls[5:])
    expect(blk, r"configuration column 'beta_deg' is not constant \(-10 to 0\)")


def test_single_breakpoint(tmp_path):
    p = write_block(tmp_path / "b.csv", {"de": 0}, ALPHA[:1], OM,
                    {c: np.zeros((1, 3)) for c in FORCE_MOMENT}, "x")
    expect(p, r"axis 'alpha' has a single breakpoint")


# ------------------------------------------------------------------ data base folders
def small_db(de_deg=(-25.0, 0.0, 23.0), da_deg=(-18.0, 0.0, 18.0)):
    de = np.array(de_deg) * DEG
    dr, be = np.array([-25.0, 0.0, 25.0]) * DEG, np.array([-10.0, 0.0, 10.0]) * DEG
    rng = np.random.default_rng(0)
    base = rng.normal(size=(len(de), 3, 3, 3, 3, 6))
    ail = rng.normal(size=(len(da_deg), 3, 3, 6))
    ail[list(da_deg).index(0.0)] = 0.0
    damp = rng.normal(size=(3, 3, 9))
    return AeroDatabase((de, dr, be, ALPHA, OM), base, (np.array(da_deg) * DEG, ALPHA, OM), ail,
                        (ALPHA, OM), damp, True)


@pytest.fixture
def dbdir(tmp_path):
    folder = tmp_path / "processed"
    write_database(folder, small_db(), "test data base")
    return folder


def expect_db(folder, pattern, table, path):
    with pytest.raises(TableError) as e:
        load_database(folder)
    msg = str(e.value)
    assert str(path) in msg and f"table '{table}'" in msg and re.search(pattern, msg), msg
    return msg


def test_good_database_reads(dbdir):
    db = load_database(dbdir)
    ref = small_db()
    assert np.allclose(db.base, ref.base, atol=1e-9) and np.allclose(db.aileron, ref.aileron, atol=1e-9)
    assert db.damping_full


def test_missing_block(dbdir):
    (dbdir / "base_de+00_dr+25_beta-10.csv").unlink()
    expect_db(dbdir, r"missing block\(s\) for \('de', 'dr', 'beta'\) \(deg\) = \[\(0.0, 25.0, -10.0\)\]",
              "base", dbdir)


def test_duplicate_configuration(dbdir):
    shutil.copy(dbdir / "base_de+00_dr+25_beta-10.csv", dbdir / "base_copy.csv")
    msg = expect_db(dbdir, r"configuration repeated \(also in ", "base", dbdir / "base_copy.csv")
    assert "base_de+00_dr+25_beta-10.csv" in msg


def test_nonzero_da0_block(dbdir):
    p = dbdir / "aileron_da+00.csv"
    edit(p, lambda ls: ls[:3] + [ls[3].rsplit(",", 1)[0] + ",0.01"] + ls[4:])
    expect_db(dbdir, r"the da = 0 increment block is not zero \(in \['Cn'\]\)", "aileron", p)


def test_no_da0_block(dbdir):
    (dbdir / "aileron_da+00.csv").unlink()
    expect_db(dbdir, r"no da = 0 block", "aileron", dbdir)


def test_bad_block_inside_database_names_it(dbdir):
    p = dbdir / "base_de-25_dr-25_beta+00.csv"
    edit(p, lambda ls: ls[:1] + [ls[1].replace("alpha_deg", "alpha_grad")] + ls[2:])
    expect_db(dbdir, r"unknown unit 'grad'", "base", p)


def test_grid_mismatch_between_blocks(dbdir):
    p = dbdir / "base_de-25_dr-25_beta+00.csv"
    edit(p, lambda ls: ls[:2] + [ln.replace(",20,", ",25,", 1) for ln in ls[2:]])
    expect_db(dbdir, r"its \(alpha, omega_star\) grid differs from", "base", p)


def test_missing_damping(dbdir):
    (dbdir / "damping.csv").unlink()
    expect_db(dbdir, r"file not found", "damping", dbdir / "damping.csv")


def test_missing_folder(tmp_path):
    expect_db(tmp_path / "nope", r"folder not found.*tables build", "data base", tmp_path / "nope")


# ------------------------------------------------------------------ breakpoint counts (smooth splines need 3)
def test_single_da_breakpoint_is_refused(tmp_path):
    folder = tmp_path / "processed"
    write_database(folder, small_db(da_deg=(0.0,)), "no aileron data")
    msg = expect_db(folder, r"axis 'da' has 1 breakpoint \(0 deg\).*at least 3", "aileron", folder)
    assert "aileron_da+00.csv" in msg and "3 or more da breakpoints" in msg  # what to try


def test_two_breakpoint_control_axis_is_refused(tmp_path):
    folder = tmp_path / "processed"
    write_database(folder, small_db(de_deg=(-25.0, 0.0)), "two elevator breakpoints")
    expect_db(folder, r"axis 'de' has 2 breakpoints \(-25, 0 deg\).*at least 3", "base", folder)


def test_two_breakpoint_da_axis_is_refused(tmp_path):
    folder = tmp_path / "processed"
    write_database(folder, small_db(da_deg=(0.0, 18.0)), "two aileron breakpoints")
    expect_db(folder, r"axis 'da' has 2 breakpoints", "aileron", folder)


def test_two_breakpoint_grid_axis_is_refused(dbdir):
    p = dbdir / "damping.csv"
    edit(p, lambda ls: [ln for ln in ls if not ln.split(",")[0] == "20"])  # alpha 0, 10 only
    expect_db(dbdir, r"axis 'alpha' has 2 breakpoints \(0, 10 deg\)", "damping", p)


def test_build_interpolant_refuses_short_axis_with_table_error():
    from spin_ocp.aerodata.interpolants import build_interpolant

    bps = [np.array([0.0, 18.0]) * DEG, ALPHA, OM]
    with pytest.raises(TableError) as e:
        build_interpolant("dC_da", ("da", "alpha", "omega_star"), bps, np.zeros((2, 3, 3, 6)), FORCE_MOMENT,
                          source="some/folder")
    msg = str(e.value)
    assert "some/folder" in msg and "table 'dC_da'" in msg and "['da']" in msg and "at least 3" in msg
    with pytest.raises(TableError, match="interpolant 'x'"):
        build_interpolant("x", ("da", "alpha", "omega_star"), bps, np.zeros((2, 3, 3, 6)), FORCE_MOMENT, pad=False)


# ------------------------------------------------------------------ damping columns
def test_partial_off_diagonal_damping_is_refused(dbdir):
    p = dbdir / "damping.csv"
    edit(p, lambda ls: _drop_column(_drop_column(ls, "Cmr"), "Cnq"))
    msg = expect_db(dbdir, r"some off-diagonal damping terms are given", "damping", p)
    assert "'Cmr'" in msg and "'Cnq'" in msg


def test_diagonal_only_damping_reads_as_not_full(tmp_path):
    folder = tmp_path / "processed"
    db = dataclasses.replace(small_db(), damping_full=False)
    write_database(folder, db, "diagonal damping")
    back = load_database(folder)
    assert not back.damping_full
    off = [k for k, c in enumerate(DAMPING_FULL) if c not in ("Clp", "Cmq", "Cnr")]
    assert np.all(back.damping[..., off] == 0.0)


# ------------------------------------------------------------------ file names
def test_config_tag_keeps_whole_degrees_and_is_lossless_otherwise():
    assert [config_tag(v) for v in (0.0, -0.0, 18.0, -25.0, 2.5, 3.0, -2.25, 12.75)] == \
        ["+00", "+00", "+18", "-25", "+02.5", "+03", "-02.25", "+12.75"]


def test_fractional_breakpoints_get_distinct_files(tmp_path):
    folder = tmp_path / "processed"
    write_database(folder, small_db(de_deg=(-25.0, 2.5, 3.0)), "fractional elevator")
    assert (folder / "base_de+02.5_dr+00_beta+00.csv").exists()
    assert (folder / "base_de+03_dr+00_beta+00.csv").exists()
    back = load_database(folder)
    assert np.allclose(back.base_breakpoints[0] / DEG, [-25.0, 2.5, 3.0])


def test_colliding_file_names_are_refused_before_writing(tmp_path):
    folder = tmp_path / "processed"
    with pytest.raises(TableError, match="same file name 'base_de\\+02.5_dr-25_beta-10.csv'"):
        write_database(folder, small_db(de_deg=(-25.0, 2.5, 2.5 + 1e-12)), "colliding")
    assert not folder.exists() or not any(folder.iterdir())
