"""Propagation of table uncertainty to the spin modes: model file, first order vs Monte Carlo."""

import concurrent.futures as cf
import multiprocessing
import re

import numpy as np
import pytest

from spin_ocp.units import DEG, ft2m

U = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
H = ft2m(10000.0)
MODEL = "problems/uncertainty_default.toml"


@pytest.fixture(scope="module")
def flat(aircraft, model):
    from spin_ocp.spin.modes import find_spin_modes
    from spin_ocp.uncertainty.sensitivity import spin_sensitivities

    modes = [m for m in find_spin_modes(model, U, H) if m.alpha > 40 * DEG]
    res, engine = spin_sensitivities(aircraft, U, H, modes=modes)
    return res, engine


def test_first_order_matches_monte_carlo(flat):
    """Small perturbations (0.1 x the default sigmas): the flat spin persists in every draw and the
    first-order sigma of each quantity agrees with the Monte Carlo sigma within 25 %."""
    from spin_ocp.uncertainty.model import FieldSampler, load_uncertainty_model
    from spin_ocp.uncertainty.propagation import first_order_sigma, mc_statistics, monte_carlo
    from spin_ocp.uncertainty.sensitivity import QUANTITY_NAMES

    res, engine = flat
    um = load_uncertainty_model(MODEL, engine.tables).scaled(0.1)
    s1 = first_order_sigma(FieldSampler(um, engine.tables), res[0])
    mc = monte_carlo("wamira_like", MODEL, res, 150, seed=3, sigma_scale=0.1, progress=False)
    st = mc_statistics(mc["samples"])[0]
    assert st["persist_fraction"] >= 0.95
    for q in QUANTITY_NAMES:
        assert abs(st["sigma"][q] / s1[q] - 1.0) < 0.25, (q, st["sigma"][q], s1[q])


def test_fields_are_smooth_and_have_the_declared_sigma(flat):
    """Draws have the declared sigma per node and are correlated between neighbouring alpha nodes."""
    from spin_ocp.uncertainty.model import FieldSampler, load_uncertainty_model

    _, engine = flat
    t = engine.tables
    sampler = FieldSampler(load_uncertainty_model(MODEL, t), t)
    rng = np.random.default_rng(0)
    d = np.array([sampler.draw(rng)["base"][0, 0, 1, :, 5, 5] - t.nominal_values["base"][0, 0, 1, :, 5, 5]
                  for _ in range(400)])
    sigma = sampler.umodel.fields[("base", "Cn")].sigma
    assert np.std(d, axis=0) == pytest.approx(np.full(d.shape[1], sigma), rel=0.15)
    c = np.corrcoef(d[:, 4], d[:, 5])[0, 1]
    da = np.diff(t.layouts["base"].breakpoints[3][4:6])[0]
    L = sampler.umodel.fields[("base", "Cn")].corr_alpha
    assert c == pytest.approx(np.exp(-0.5 * (da / L) ** 2), abs=0.1)
    a0 = sampler.draw(rng)["aileron"]
    zero = np.abs(t.layouts["aileron"].breakpoints[0]) < 1e-12
    assert np.all(a0[zero] == 0.0)  # the da = 0 increment stays zero


@pytest.mark.parametrize("text, what", [
    ("", "missing section [base]"),
    ("[base]\n", "[base] Cx is missing"),
    ("[base\n", "not valid TOML"),
    ("[other]\n", "unknown section"),
])
def test_malformed_model_file(tmp_path, flat, text, what):
    from spin_ocp.errors import SpinOcpError
    from spin_ocp.uncertainty.model import load_uncertainty_model

    p = tmp_path / "u.toml"
    p.write_text(text)
    with pytest.raises(SpinOcpError, match=re.escape(what)):
        load_uncertainty_model(p, flat[1].tables)


@pytest.mark.parametrize("old, new, what", [
    ("Cn = { sigma = 0.002,", "Cn = { sigma = -0.002,", "must be >= 0"),
    ("Cm = { sigma = 0.005, corr_alpha_deg = 10.0", "Cm = { sigma = 0.005, corr_alpha_deg = 0.0", "must be > 0"),
    ("Cy = { sigma = 0.01,", "Cy = { sigma = \"big\",", "not a number"),
    ("Cnr = { sigma = 0.03, corr_alpha_deg = 20.0, corr_omega_star = 0.3 }", "Cnr = { sigma = 0.03 }", "missing"),
    ("Clp = {", "Cxx = 1\nClp = {", "unknown coefficient"),
])
def test_bad_entries_are_named(tmp_path, flat, old, new, what):
    from pathlib import Path

    from spin_ocp.errors import SpinOcpError
    from spin_ocp.uncertainty.model import load_uncertainty_model

    text = Path(MODEL).read_text()
    assert old in text
    p = tmp_path / "u.toml"
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(SpinOcpError, match=what):
        load_uncertainty_model(p, flat[1].tables)


@pytest.mark.slow
def test_process_pool_gives_the_serial_draws(flat):
    """Per-draw seeds: a process pool with small chunks returns exactly the serial samples."""
    from spin_ocp.uncertainty.propagation import monte_carlo

    res, _ = flat
    serial = monte_carlo("wamira_like", MODEL, res, 6, seed=5, progress=False)["samples"]
    with cf.ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        pooled = monte_carlo("wamira_like", MODEL, res, 6, seed=5, executor=ex, chunk=2, progress=False)["samples"]
    assert np.array_equal(np.isnan(serial), np.isnan(pooled))
    assert np.allclose(np.nan_to_num(serial), np.nan_to_num(pooled), rtol=0, atol=1e-12)


def test_cli_uncertainty(tmp_path):
    import json

    from spin_ocp.cli import main

    out = tmp_path / "u"
    assert main(["uncertainty", "--draws", "4", "--workers", "0", "--sigma-scale", "0.1", "--out", str(out)]) == 0
    data = json.loads((out / "uncertainty.json").read_text())
    assert len(data["modes"]) >= 2 and "alpha_rad" in data["modes"][0]["sigma_first_order"]
    assert (out / "propagation.png").stat().st_size > 10000
    bad = tmp_path / "bad.toml"
    bad.write_text("[base]\n")
    assert main(["uncertainty", "--draws", "4", "--workers", "0", "--model", str(bad), "--out", str(tmp_path / "v")]) == 2
