"""Generated C code: compiled functions equal the CasADi ones; the example runs.

Accuracy measure. For each output component i (row of xdot, x_next, y, A, B) over a batch of
N random points, err_i = max_k |c_ik - p_ik| / max(max_k |p_ik|, FLOOR): the error relative to
the component's magnitude over the envelope (an inf-norm over the batch). A pointwise relative
error is meaningless where a component crosses zero (q-dot, sideslip rate, many Jacobian
entries), and a norm over the whole vector would let the large components (NED velocity,
about 100 m/s) hide errors in the small ones (angular accelerations). FLOOR = 1e-9 (in the
component's SI unit) only matters for components that are identically zero over the batch
(e.g. d(xdot)/d(thrust) for rates), where it turns the test into an absolute one.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess

import numpy as np
import pytest

import spin_ocp
from spin_ocp import codegen
from spin_ocp.dynamics import STATE_NAMES
from envelope import random_points  # tests/envelope.py

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("gcc") is None or shutil.which("make") is None,
                       reason="needs gcc and make"),
]

N = 2000
RTOL = 1e-12
FLOOR = 1e-9


@pytest.fixture(scope="module")
def aircraft():
    return spin_ocp.load_aircraft("wamira_like")


@pytest.fixture(scope="module")
def built(aircraft, tmp_path_factory):
    out = tmp_path_factory.mktemp("codegen")
    paths = codegen.generate_c(aircraft, out)
    # -O1 here, -O3 in the Makefile: -O3 of the 24 MB file took 21 s on an idle 2-CPU machine
    # but 51 s beside other jobs, too close to the test budget; -O1 took 14 s idle.
    # (The -O3 build matched the CasADi functions exactly too: bench/bench_codegen.py builds it.)
    codegen.build(out, opt="-O1")
    return out, paths


@pytest.fixture(scope="module")
def functions(aircraft, built):
    out, _ = built
    return codegen.build_functions(aircraft), codegen.load(out)


def rel_err(c, p):
    """Row-wise (per component) max error over the batch relative to the row's magnitude."""
    c, p = np.asarray(c, float), np.asarray(p, float)
    scale = np.maximum(np.abs(p).max(axis=1), FLOOR)
    return float((np.abs(c - p).max(axis=1) / scale).max())


def compare(py, ext, *inputs):
    n = inputs[0].shape[1]
    rp, rc = py.map(n)(*inputs), ext.map(n)(*inputs)
    rp = rp if isinstance(rp, (list, tuple)) else [rp]
    rc = rc if isinstance(rc, (list, tuple)) else [rc]
    assert all(np.all(np.isfinite(np.asarray(r))) for r in rp)
    return max(rel_err(c, p) for c, p in zip(rc, rp))


def test_files_and_header(aircraft, built):
    out, paths = built
    for p in paths.values():
        assert p.exists()
    h = (out / codegen.HEADER).read_text()
    assert "SYNTHETIC" in h and aircraft.provenance in h
    for i, name in enumerate(STATE_NAMES):
        assert f"{i:3d}  /* {name} [" in h
    assert "#error" not in (out / codegen.C_FILE).read_text()
    assert (out / codegen.LIBRARY).exists()


def test_dynamics_and_outputs_match(aircraft, functions):
    py, ext = functions
    X, U = random_points(aircraft)
    assert compare(py["spin_f"], ext["spin_f"], X, U) <= RTOL
    assert compare(py["spin_outputs"], ext["spin_outputs"], X, U) <= RTOL


def test_rk4_matches(aircraft, functions):
    py, ext = functions
    X, U = random_points(aircraft, seed=7)
    dt = np.random.default_rng(8).uniform(0.001, 0.05, (1, X.shape[1]))
    assert compare(py["spin_rk4"], ext["spin_rk4"], X, U, dt) <= RTOL


def test_jacobians_match(aircraft, functions):
    py, ext = functions
    X, U = random_points(aircraft, n=500, seed=9)
    n = X.shape[1]
    A_p, B_p = py["spin_f_jac"].map(n)(X, U)
    A_c, B_c = ext["spin_f_jac"].map(n)(X, U)
    # mapped 13x13 outputs are stacked side by side: compare entry by entry over the batch
    for c, p, k in ((A_c, A_p, 13), (B_c, B_p, 4)):
        c = np.asarray(c).reshape(13, n, k).transpose(0, 2, 1).reshape(13 * k, n)
        p = np.asarray(p).reshape(13, n, k).transpose(0, 2, 1).reshape(13 * k, n)
        assert np.all(np.isfinite(p))
        assert rel_err(c, p) <= RTOL
    # and the Jacobian is the one of spin_f (finite differences, loose)
    x0, u0 = codegen.example_initial_state(aircraft)
    A0 = np.asarray(ext["spin_f_jac"](x0, u0)[0])
    h = 1e-6
    col = (np.asarray(ext["spin_f"](x0 + h * np.eye(13)[0], u0)) -
           np.asarray(ext["spin_f"](x0 - h * np.eye(13)[0], u0))).ravel() / (2 * h)
    np.testing.assert_allclose(A0[:, 0], col, rtol=1e-5, atol=1e-7)


def test_residual(aircraft, built, functions):
    out, _ = built
    py, ext = functions
    manifest = json.loads((out / codegen.MANIFEST).read_text())
    assert "spin_residual" in manifest["functions"], manifest["notes"]
    rng = np.random.default_rng(10)
    deg = math.pi / 180
    n = 500
    Z = np.vstack([rng.uniform(25, 140, n), rng.uniform(-30 * deg, 120 * deg, n),
                   rng.uniform(-40 * deg, 40 * deg, n), rng.uniform(-4, 4, n),
                   rng.uniform(-80 * deg, 80 * deg, n), rng.uniform(-90 * deg, 90 * deg, n)])
    _, U = random_points(aircraft, n=n, seed=11)
    H = rng.uniform(0, 6000, (1, n))
    assert compare(py["spin_residual"], ext["spin_residual"], Z, U, H) <= RTOL


def test_example_runs(aircraft, built, functions):
    out, _ = built
    proc = subprocess.run([str(out / "example_spin")], capture_output=True, text=True, timeout=60, cwd=out)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert lines[0].split() == ["t", *STATE_NAMES]
    data = np.array([[float(v) for v in ln.split()] for ln in lines[1:]])
    assert data.shape == (11, 14)
    np.testing.assert_allclose(data[:, 0], np.arange(11) * 0.5)
    x = data[:, 1:]
    assert np.all(np.isfinite(x))
    assert np.all((x[:, 0] > 20) & (x[:, 0] < 100))                  # V, m/s
    assert np.all((x[:, 1] > np.radians(20)) & (x[:, 1] < np.radians(90)))  # still spinning
    assert np.all(np.abs(x[:, 2]) < np.radians(40))
    assert np.all(np.abs(x[:, 3:6]) < 6)
    np.testing.assert_allclose(np.linalg.norm(x[:, 6:10], axis=1), 1, atol=1e-6)
    assert np.all(np.diff(x[:, 12]) < 0) and x[-1, 12] > 2500       # descending from 3000 m
    # the same 500 steps with the CasADi function give the printed final state
    py, _ = functions
    x0, u0 = codegen.example_initial_state(aircraft)
    traj = np.asarray(py["spin_rk4"].mapaccum(500)(x0, u0, 0.01))
    np.testing.assert_allclose(x[-1], traj[:, -1], rtol=1e-8, atol=1e-8)


def test_refuses_overwrite_and_load_errors(aircraft, built, tmp_path):
    out, _ = built
    with pytest.raises(FileExistsError, match="--force"):
        codegen.generate_c(aircraft, out)
    with pytest.raises(codegen.CodegenError, match="build"):
        codegen.load(tmp_path)
    with pytest.raises(codegen.CodegenError, match="generate_c"):
        codegen.build(tmp_path)


def test_cli_generates(tmp_path, capsys):
    from spin_ocp.cli import main

    assert main(["codegen", "--aircraft", "wamira_like", "--out", str(tmp_path)]) == 0
    assert (tmp_path / codegen.C_FILE).exists() and (tmp_path / codegen.HEADER).exists()
    assert main(["codegen", "--out", str(tmp_path)]) == 2  # exists, no --force
    assert "--force" in capsys.readouterr().err


def test_fast_step_from_the_same_folder(aircraft, built, functions):
    """``make`` also builds the fast step; it equals the compiled CasADi ``spin_rk4`` (C vs C),
    pointwise to 1e-12 relative with a floor at 1e-3 of each component's range."""
    from spin_ocp.codegen_fast import FastStep

    out, paths = built
    assert (out / codegen.FAST_LIBRARY).exists() and paths["fast_c"].exists()
    _, ext = functions
    X, U = random_points(aircraft, n=300, seed=12)
    R = np.asarray(ext["spin_rk4"].map(X.shape[1])(X, U, 0.01))
    fast = FastStep(out)
    C = np.stack([fast.rk4(X[:, k], U[:, k], 0.01) for k in range(X.shape[1])], axis=1)
    floor = 1e-3 * np.abs(R).max(axis=1, keepdims=True)
    assert np.all(np.abs(C - R) <= RTOL * np.maximum(np.abs(R), floor))
    proc = subprocess.run([str(out / "bench_rk4_fast"), "100", "1"], capture_output=True, text=True,
                          timeout=60, cwd=out)
    assert proc.returncode == 0 and "ns_per_step" in proc.stdout, proc.stderr
