"""Continuation of the spin trim in the rudder, and the spin-mode atlas (process pool vs Dask).

SYNTHETIC tables: checks are agreement between methods and bifurcation physics, not numbers.
"""

import math

import numpy as np
import pytest

from spin_ocp.spin.continuation import continue_spin
from spin_ocp.spin.modes import ModeFinder, find_spin_modes
from spin_ocp.spin.trim import RESIDUAL_TOL, spin_trim
from spin_ocp.units import ft2m

ALT = ft2m(10000.0)
U = np.array([math.radians(-25), math.radians(-25), 0.0, 0.0])


@pytest.fixture(scope="module")
def finder(model):
    return ModeFinder(model)


@pytest.fixture(scope="module")
def flat_branch(model, finder):
    modes = find_spin_modes(model, U, ALT, finder=finder)
    m = min(modes, key=lambda m: abs(math.degrees(m.alpha) - 49.6))
    return continue_spin(model, U, ALT, m.z, "dr", 0.0, finder=finder)


def test_branch_points_are_trims_and_match_pointwise_trims(model, finder, flat_branch):
    br = flat_branch
    assert len(br.mu) > 5
    assert np.all(br.residual_norm <= RESIDUAL_TOL)
    for i in np.linspace(0, len(br.mu) - 1, 6).astype(int):
        u = U.copy()
        u[1] = br.mu[i]
        guess = br.z[i] * np.array([1.02, 1.0, 1.0, 1.02, 1.0, 1.0]) + np.array([0, 0.01, 0.005, 0, 0.01, 0.005])
        mode = spin_trim(model, u, ALT, guess, trimmer=finder.trimmer)
        assert np.allclose(mode.z, br.z[i], atol=1e-7), f"point {i}: pointwise trim left the branch"


def test_branch_records_the_residual_and_eigenvalues_at_its_points(model, finder, flat_branch):
    """The residual stored per point (the corrector's last evaluation) and the eigenvalues equal a
    fresh evaluation at the point (residual Function; stability of the SpinMode built from it)."""
    from spin_ocp.spin.trim import spin_mode_from_z

    br = flat_branch
    for i in np.linspace(0, len(br.mu) - 1, 5).astype(int):
        u = U.copy()
        u[1] = br.mu[i]
        fresh = float(np.linalg.norm(np.asarray(finder.trimmer.residual(br.z[i], u, ALT), float)))
        assert br.residual_norm[i] == pytest.approx(fresh, abs=1e-14)
        mode = finder.stability(spin_mode_from_z(model, br.z[i], u, ALT))
        assert np.allclose(np.sort_complex(mode.eigenvalues), np.sort_complex(br.eigenvalues[i]), atol=1e-12)


def test_jacobian_along_a_control_is_the_full_jacobian_times_the_direction(finder, flat_branch):
    br = flat_branch
    z, u, e = br.z[len(br.mu) // 2], U.copy(), np.array([0.3, -1.0, 0.5, 1e-3])
    r, jz, ju = (np.asarray(a, float) for a in finder.trimmer.jacobian(z, u, ALT))
    r2, jz2, jdir = (np.asarray(a, float) for a in finder.trimmer.jacobian_along(z, u, ALT, e))
    assert np.array_equal(r, r2) and np.allclose(jz, jz2, rtol=1e-13, atol=1e-15)
    assert np.allclose(jdir.ravel(), ju @ e, rtol=1e-12, atol=1e-15)


def test_turning_point_is_a_fold(model, finder, flat_branch):
    """At a turning point d(dr)/ds changes sign and det(F_z) changes sign (a simple fold)."""
    br = flat_branch
    assert br.turning_points, "the flat-spin branch should turn back before dr = 0 (no flat spin at neutral rudder)"
    j = br.turning_points[0]["index"]
    dets = []
    for i in (max(j - 2, 0), min(j + 2, len(br.mu) - 1)):
        u = U.copy()
        u[1] = br.mu[i]
        _, Jz, _ = finder.trimmer.jacobian(br.z[i], u, ALT)
        dets.append(np.linalg.det(np.asarray(Jz, float)))
    assert dets[0] * dets[1] < 0
    # the turning point is a local extremum of the control along the branch
    nb = br.mu[max(j - 1, 0):j + 2]
    assert np.isclose(br.mu[j], nb.max()) or np.isclose(br.mu[j], nb.min())
    # and a real eigenvalue of the full dynamics crosses zero there: a fold/branch marker nearby
    folds = [b for b in br.bifurcations if b["type"] == "fold/branch"]
    assert folds and abs(folds[0]["dr_deg"] - br.turning_points[0]["dr_deg"]) < 0.5


def test_stability_markers_are_consistent(flat_branch):
    br = flat_branch
    for b in br.bifurcations:
        i = b["index"]
        assert br.stable[i - 1] != br.stable[i] or b["type"] in ("Hopf", "fold/branch")
        if b["type"] == "Hopf":
            ev = np.concatenate([br.eigenvalues[i - 1], br.eigenvalues[i]])
            crossing = ev[np.argsort(-ev.real)[:2]]
            assert np.all(np.abs(crossing.imag) > 1e-6)  # a complex pair is the one near the axis
    # stable flags agree with the eigenvalues
    assert np.all(br.stable == (br.max_real < 0))


def test_cli_continuation(tmp_path):
    import json

    from spin_ocp.cli import main

    out = tmp_path / "c"
    assert main(["continuation", "--aircraft", "wamira_like", "--de", "-25", "--da", "0", "--param", "dr",
                 "--from", "-25", "--to", "-22", "--altitude-ft", "10000", "--out", str(out)]) == 0
    d = json.loads((out / "continuation.json").read_text())
    assert d["branches"] and all(max(b["residual_norm"]) <= RESIDUAL_TOL for b in d["branches"])
    assert (out / "continuation.png").stat().st_size > 0


def test_atlas_dask_matches_process_pool():
    """Two cells, on a local Dask cluster and on the default process pool: identical modes."""
    from dask.distributed import Client, LocalCluster

    from spin_ocp.spin.atlas import spin_atlas

    lines = []
    ref = spin_atlas("wamira_like", [-25.0], [-25.0, 0.0], 0.0, ALT, workers=2, progress=lines.append)
    assert len(lines) == 2
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as client:
            dask = spin_atlas("wamira_like", [-25.0], [-25.0, 0.0], 0.0, ALT, executor=client.get_executor(),
                              progress=None)
    assert len(ref.cells) == len(dask.cells) == 2
    for a, b in zip(ref.cells, dask.cells):
        assert (a["de_deg"], a["dr_deg"]) == (b["de_deg"], b["dr_deg"])
        assert len(a["modes"]) == len(b["modes"])
        for ma, mb in zip(a["modes"], b["modes"]):
            assert ma["alpha_deg"] == pytest.approx(mb["alpha_deg"], abs=1e-9)
            assert ma["stable"] == mb["stable"]
    n, ns, alpha = ref.grids()
    assert n[0, 0] >= 1  # full pro-spin rudder spins


def test_atlas_queue_workers_share_the_cells_and_report_a_failure(tmp_path):
    """The local pool's workers take every cell exactly once, one result per cell; a worker that
    fails (here: an aircraft folder that is not there) raises in the caller instead of hanging."""
    from spin_ocp.errors import SpinOcpError
    from spin_ocp.spin.atlas import _run_local

    controls = {(0, j): (math.radians(-25), math.radians(dr), 0.0) for j, dr in enumerate((-25, -5, 5))}
    got = []
    _run_local(controls, 2, ("wamira_like", ALT, False, False, None), lambda k, c: got.append((k, c)))
    assert sorted(k for k, _ in got) == sorted(controls)
    for k, cell in got:
        assert cell["dr_deg"] == pytest.approx(math.degrees(controls[k][1]))
    missing = ("wamira_like", ALT, False, False, None)
    missing = (str(tmp_path / "no_such_aircraft"),) + missing[1:]
    with pytest.raises(SpinOcpError, match="no_such_aircraft"):
        _run_local(controls, 2, missing, lambda k, c: None)
    # a cell that fails in its worker (rudder beyond its travel) raises too
    bad = {(0, 0): (math.radians(-25), math.radians(60), 0.0), (0, 1): controls[(0, 0)]}
    with pytest.raises(SpinOcpError, match="60"):
        _run_local(bad, 2, ("wamira_like", ALT, False, False, None), lambda k, c: None)


def test_atlas_queue_stop_leaves_one_stop_sign_per_worker():
    """After a failure the queue is emptied and each worker finds a stop sign after its current cell."""
    import queue

    from spin_ocp.spin.atlas import _stop_workers

    q = queue.Queue()
    for item in [((0, j), (0.0, 0.0, 0.0)) for j in range(5)] + [None, None]:
        q.put(item)
    _stop_workers(q, 2)
    assert [q.get_nowait() for _ in range(2)] == [None, None] and q.empty()


def test_atlas_results_pass_worker_messages_on_and_return_the_next_cell():
    """A worker's compile progress comes through the results queue to ``tell``, in order, and
    does not count as a cell."""
    import queue

    from spin_ocp.spin.atlas import MESSAGE, _next_result

    q, told = queue.Queue(), []
    for item in [(MESSAGE, "compiling spin_trim: 15 s ..."), ((0, 1), {"modes": []}), (MESSAGE, "done")]:
        q.put(item)
    assert _next_result(q, [], told.append) == ((0, 1), {"modes": []})
    assert told == ["compiling spin_trim: 15 s ..."]
    q.put(((1, 1), {"modes": [1]}))
    assert _next_result(q, [], told.append) == ((1, 1), {"modes": [1]})
    assert told == ["compiling spin_trim: 15 s ...", "done"] and q.empty()
    q.put((MESSAGE, "no one listens"))
    q.put(((2, 0), {}))
    assert _next_result(q, []) == ((2, 0), {})  # without tell, messages are dropped here


def test_atlas_batches_cover_every_cell_once_in_order():
    from spin_ocp.spin.atlas import batches

    for n, workers in ((16, 2), (1, 2), (7, 3), (100, 2)):
        keys = list(range(n))
        b = batches(keys, workers)
        assert [k for batch in b for k in batch] == keys
        assert max(len(x) for x in b) <= 8
        assert len(b) >= min(n, workers)  # no worker idles while another has two batches


def test_atlas_batch_reusing_one_model_equals_cells_built_alone():
    """A batch builds the model and mode finder once; its cells equal cells built one by one."""
    from spin_ocp.spin.atlas import atlas_cell, atlas_cells

    controls = [(math.radians(-25), math.radians(-25), 0.0), (math.radians(0), math.radians(-15), 0.0)]
    batch = atlas_cells("wamira_like", controls, ALT)
    for ctrl, b in zip(controls, batch):
        alone = atlas_cell("wamira_like", *ctrl, ALT)
        assert len(alone["modes"]) == len(b["modes"])
        for ma, mb in zip(alone["modes"], b["modes"]):
            assert ma["alpha_deg"] == pytest.approx(mb["alpha_deg"], abs=1e-9)
            assert ma["stable"] == mb["stable"]


def test_one_call_corrector_equals_newton_steps_on_the_bordered_system(finder, flat_branch):
    """The corrector Function's iterates are plain Newton steps on [res; t.(w - w_pred)] = 0,
    skipped once the bordered residual is below CORRECTOR_TOL: the same point as the steps taken
    one by one from Python, quadratic decrease of the norms; its tangent is the SVD null vector."""
    from spin_ocp.spin.continuation import _SCALE, _UNIT, _eval, _tangent
    from spin_ocp.spin.trim import CORRECTOR_TOL, BufferedFunction

    br, k = flat_branch, 1
    jac = BufferedFunction(finder.trimmer.jacobian_along)
    for i, h in ((len(br.mu) // 3, 0.03), (len(br.mu) // 2, 0.002)):
        w0 = np.append(br.z[i], br.mu[i]) / _SCALE
        t = _tangent(_eval(jac, w0, U, ALT, k)[1])
        wp = w0 + h * t
        w, res, J, norms, t_next = (np.asarray(a, float)
                                    for a in finder.trimmer.corrector(wp, t, U, ALT, _UNIT[k], _SCALE))
        norms = norms.ravel()
        assert norms[0] > 1e-8 and norms[-1] < CORRECTOR_TOL and norms[1] < norms[0] ** 1.5
        wn, steps, python_norms = wp.copy(), 0, []
        for _ in range(len(norms)):
            F, Jp = _eval(jac, wn, U, ALT, k)
            G = np.append(F, t @ (wn - wp))
            python_norms.append(np.linalg.norm(G))
            if python_norms[-1] < CORRECTOR_TOL or steps == len(norms) - 1:
                break
            wn = wn - np.linalg.solve(np.vstack([Jp, t]), G)
            steps += 1
        # the norms after convergence repeat the converged one (the skipped steps)
        python_norms += [python_norms[-1]] * (len(norms) - len(python_norms))
        assert np.allclose(norms, python_norms, rtol=1e-6, atol=1e-14)
        assert steps < len(norms) - 1 and norms[-1] == norms[-2]  # converged early: the last step skipped
        assert np.allclose(w.ravel(), wn, rtol=0, atol=1e-12)
        assert np.allclose(res.ravel(), F, atol=1e-13) and np.allclose(J, Jp, rtol=1e-10, atol=1e-12)
        assert np.allclose(t_next.ravel(), _tangent(Jp, t), rtol=0, atol=1e-12)


def test_branch_equals_a_plain_python_continuation(finder, flat_branch):
    """The same branch from a plain continuation in numpy with one Function call per Newton step:
    the SVD null vector as tangent, the same step-size rule (x1.5 after a point that converged
    within three steps, up to 0.05; halved when the corrector fails or jumps more than 3 steps),
    Newton on the bordered system until its residual is below CORRECTOR_TOL, and
    ModeFinder.eigenvalues: the same points, eigenvalues, stability and turning points as
    continue_spin's one-call corrector (its tangent, its skipped steps, its buffered calls)."""
    from spin_ocp.spin.continuation import _SCALE, _eval, _tangent
    from spin_ocp.spin.trim import CORRECTOR_TOL, BufferedFunction

    br, k = flat_branch, 1
    jac = BufferedFunction(finder.trimmer.jacobian_along)
    W = np.column_stack([br.z, br.mu]) / _SCALE
    t = _tangent(_eval(jac, W[0], U, ALT, k)[1])
    pts, dmu, h = [W[0]], [], 0.02
    t = t if t[6] > 0 else -t  # towards dr = 0
    dmu.append(t[6])
    while len(pts) < len(W) - 1:  # the last point is placed on the end value at fixed dr
        wp = pts[-1] + h * t
        wn, ok = wp.copy(), False
        for it in range(12):
            F, J = _eval(jac, wn, U, ALT, k)
            G = np.append(F, t @ (wn - wp))
            if np.linalg.norm(G) < CORRECTOR_TOL:
                ok = True
                break
            wn = wn - np.linalg.solve(np.vstack([J, t]), G)
        if not ok or np.linalg.norm(wn - pts[-1]) > 3 * h:
            h /= 2
            continue
        t = _tangent(J, t)
        pts.append(wn)
        dmu.append(t[6])
        h = min(h * (1.5 if it <= 3 else 1.0), 0.05)
    assert np.allclose(np.array(pts), W[:-1], rtol=0, atol=1e-10)
    turning = [i if abs(dmu[i]) < abs(dmu[i - 1]) else i - 1 for i in range(1, len(dmu)) if dmu[i - 1] * dmu[i] < 0]
    assert turning and turning == [tp["index"] for tp in br.turning_points if tp["index"] < len(dmu) - 1]
    for i in range(len(W)):
        u = U.copy()
        u[1] = br.mu[i]
        ev = finder.eigenvalues(br.z[i], u, ALT)
        assert np.allclose(ev, br.eigenvalues[i], rtol=0, atol=1e-10) and br.stable[i] == (ev.real.max() < 0)
