"""Compiled NLPs from the content-hashed C cache: hit, miss, corrupt and foreign entries, no
compiler, and the same optimum as CasADi's virtual machine (trim and a small recovery).

Every test points SPIN_OCP_CACHE at its own temporary folder. Cache hits are judged by the
cache's own record (the entry's meta.json and library are untouched, one entry), never by time.
"""

import json
import os
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from spin_ocp import compile_cache as cc
from spin_ocp import compiled


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv(cc.ENV_CACHE, str(folder))
    monkeypatch.delenv("CC", raising=False)
    return folder


needs_cc = pytest.mark.skipif(cc.find_compiler() is None, reason="no C compiler on this machine")


def toy_nlp(values):
    """A small NLP through a B-spline table (the same kind of object as the aircraft's tables)."""
    from spin_ocp.aerodata.interpolants import build_interpolant

    grid = (np.linspace(0, 1, 5), np.linspace(-1, 1, 4))
    tab = build_interpolant("toy", ("a", "b"), grid, values, ("c",), pad=False)
    x, p = ca.MX.sym("x", 2), ca.MX.sym("p")
    f = ca.sumsqr(x - p) + tab(x[0], x[1])[0]
    return {"x": x, "p": p, "f": f, "g": x[0] + x[1]}


TOY_VALUES = np.fromfunction(lambda i, j, k: 0.1 * (i - 2) ** 2 + 0.05 * j, (5, 4, 1))
OPTS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False}


def solve_toy(solver):
    sol = solver(x0=[0.5, 0.0], p=0.3, lbx=[0, -1], ubx=[1, 1], lbg=-0.5, ubg=0.5)
    return float(sol["f"]), np.asarray(sol["x"], float).ravel()


def test_cache_folder_follows_env_and_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv(cc.ENV_CACHE, str(tmp_path / "a"))
    assert cc.cache_dir() == tmp_path / "a"
    monkeypatch.delenv(cc.ENV_CACHE)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cc.cache_dir() == tmp_path / "xdg" / "spin_ocp"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cc.cache_dir() == Path.home() / ".cache" / "spin_ocp"


@needs_cc
def test_second_build_is_a_cache_hit(cache):
    msgs = []
    b1 = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=msgs.append)
    assert b1.compiled and not b1.cache_hit and b1.compile_time_s > 0
    entry = cache / b1.key
    meta1 = json.loads((entry / cc.META).read_text())
    stat1 = os.stat(entry / cc.LIBRARY)
    assert meta1["key"] == b1.key and meta1["library_sha256"] == cc._sha256_file(entry / cc.LIBRARY)
    assert meta1["codegen_time_s"] == pytest.approx(b1.codegen_time_s) and b1.codegen_time_s > 0
    b2 = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=msgs.append)
    assert b2.compiled and b2.cache_hit and b2.key == b1.key and b2.compile_time_s == 0.0
    # the cache's record is untouched: same entry, same library file, one entry
    assert json.loads((entry / cc.META).read_text()) == meta1
    stat2 = os.stat(entry / cc.LIBRARY)
    assert (stat2.st_ino, stat2.st_mtime_ns) == (stat1.st_ino, stat1.st_mtime_ns)
    assert [e["key"] for e in cc.list_entries()] == [b1.key]
    assert sum("compiled toy" in m for m in msgs) == 1  # compiled once, with progress
    # same optimum as the virtual machine
    vm = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=False)
    assert not vm.compiled
    f_vm, x_vm = solve_toy(vm.solver)
    f_c, x_c = solve_toy(b2.solver)
    assert f_c == pytest.approx(f_vm, rel=1e-9) and np.allclose(x_c, x_vm, atol=1e-9)


@needs_cc
def test_changed_table_is_a_miss(cache):
    b1 = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=lambda m: None)
    changed = TOY_VALUES.copy()
    changed[2, 1, 0] += 1e-6  # one table value
    b2 = compiled.build_nlpsol("toy", toy_nlp(changed), OPTS, compile=True, say=lambda m: None)
    assert not b2.cache_hit and b2.key != b1.key
    assert sorted(e["key"] for e in cc.list_entries()) == sorted([b1.key, b2.key])
    # and the new library computes with the new table
    f1, _ = solve_toy(b1.solver)
    f2, _ = solve_toy(b2.solver)
    f_vm, _ = solve_toy(compiled.build_nlpsol("toy", toy_nlp(changed), OPTS, compile=False).solver)
    assert f2 == pytest.approx(f_vm, rel=1e-12) and f2 != f1


@needs_cc
@pytest.mark.parametrize("damage", ["library", "record", "foreign"])
def test_corrupt_or_foreign_entry_is_rebuilt_not_loaded(cache, damage):
    b1 = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=lambda m: None)
    entry = cache / b1.key
    if damage == "library":  # a new file over the old name: the loaded library's pages stay intact
        data = bytearray((entry / cc.LIBRARY).read_bytes())
        data[len(data) // 2] ^= 0xFF
        (entry / "damaged").write_bytes(bytes(data))
        os.replace(entry / "damaged", entry / cc.LIBRARY)
    elif damage == "record":
        (entry / cc.META).write_text("{not json")
    else:
        meta = json.loads((entry / cc.META).read_text())
        meta["platform"] = "an-other-machine"
        (entry / cc.META).write_text(json.dumps(meta))
    assert cc.check_entry(entry) is not None  # detected
    msgs = []
    b2 = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=msgs.append)
    assert b2.compiled and not b2.cache_hit  # rebuilt, not loaded
    assert any("rejected" in m for m in msgs)
    assert cc.check_entry(entry, b1.key) is None
    f_vm, _ = solve_toy(compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=False).solver)
    assert solve_toy(b2.solver)[0] == pytest.approx(f_vm, rel=1e-12)


@pytest.mark.parametrize("how", ["CC", "PATH"])
def test_no_compiler_runs_the_vm_with_one_message(cache, monkeypatch, tmp_path, how):
    if how == "CC":
        monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    else:
        monkeypatch.setenv("PATH", str(tmp_path))  # an empty folder: no gcc, no cc
    assert cc.find_compiler() is None
    msgs = []
    b = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile="auto", say=msgs.append)
    assert not b.compiled and len(msgs) == 1 and "no C compiler found" in msgs[0]
    assert "virtual machine" in msgs[0] and b.message == msgs[0]
    assert not cache.exists()  # nothing written
    f, _ = solve_toy(b.solver)
    assert np.isfinite(f)
    with pytest.raises(cc.CompileError, match="no C compiler"):
        compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=msgs.append)


def test_compile_setting_is_validated(monkeypatch):
    assert compiled.compile_mode("auto") == "auto" and compiled.compile_mode(False) is False
    assert compiled.compile_mode("no") is False and compiled.compile_mode("1") is True
    monkeypatch.setenv(compiled.ENV_COMPILE, "0")
    assert compiled.compile_mode(None) is False
    with pytest.raises(compiled.SpinOcpError, match="compile must be"):
        compiled.compile_mode("sometimes")


def test_problem_file_compile_option(tmp_path, aircraft):
    from spin_ocp.errors import ProblemFileError
    from spin_ocp.recovery.problem import load_recovery_problem

    text = (Path(__file__).parents[1] / "problems" / "recovery_min_altitude.toml").read_text()
    p = tmp_path / "p.toml"
    p.write_text(text.replace("[transcription]\n", "[transcription]\ncompile = false\n"))
    assert load_recovery_problem(p, aircraft).options.compile is False
    p.write_text(text.replace("[transcription]\n", "[transcription]\ncompile = \"maybe\"\n"))
    with pytest.raises(ProblemFileError, match="compile"):
        load_recovery_problem(p, aircraft)


def test_key_follows_tables_and_problem_structure(aircraft, monkeypatch):
    """The content hash of the trim NLP changes with one table value (and is deterministic)."""
    from dataclasses import replace

    from spin_ocp.aero import TableAero
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.trim import RectilinearTrimmer

    comp = cc.Compiler(("gcc",), "gcc (test) 1")

    def key(model):
        vm = RectilinearTrimmer(model, compile=False).solver
        return cc.entry_key(compiled.content_of([vm.oracle()], vm.get_function()), comp)

    db = aircraft.aero.database
    base = db.base.copy()
    base[1, 1, 1, 4, 5, 2] += 1e-9
    changed = SpinModel(aircraft, aero=TableAero(replace(db, base=base)))
    k0 = key(SpinModel(aircraft))
    assert key(SpinModel(aircraft)) == k0  # deterministic
    assert key(changed) != k0


def test_recovery_key_follows_N_not_the_initial_altitude(aircraft):
    """The initial altitude is an NLP parameter (one library serves every altitude); N is structure."""
    from spin_ocp.dynamics import make_state
    from spin_ocp.recovery.problem import load_recovery_problem
    from spin_ocp.recovery.transcription import build_nlp, nlp_model

    comp = cc.Compiler(("gcc",), "gcc (test) 1")
    pr = load_recovery_problem(Path(__file__).parents[1] / "problems" / "recovery_min_altitude.toml",
                               aircraft).with_options(N=4, compile=False)
    model = nlp_model(pr)
    u0 = np.array([-0.436, -0.436, 0.0, 0.0])

    def key(problem, altitude):
        x0 = make_state(45.0, 0.85, -0.09, 1.0, 0.5, 2.0, theta=-0.7, altitude=altitude)
        nlp = build_nlp(problem, x0, u0, model)
        return cc.entry_key(compiled.content_of([nlp.solver.oracle()], nlp.solver.get_function()), comp)

    k = key(pr, 3000.0)
    assert key(pr, 4500.0) == k
    assert key(pr.with_options(N=5), 3000.0) != k


def test_flags_default_per_library_and_the_environment_wins(monkeypatch):
    """A library's own default flags (the spin trim's -O3) apply unless $SPIN_OCP_CFLAGS is set."""
    from spin_ocp.spin.trim import TRIM_CFLAGS

    monkeypatch.delenv(cc.ENV_FLAGS, raising=False)
    assert cc.default_flags() == cc.DEFAULT_FLAGS and cc.default_flags(TRIM_CFLAGS) == ("-O3",)
    monkeypatch.setenv(cc.ENV_FLAGS, "-O0 -g")
    assert cc.default_flags(TRIM_CFLAGS) == ("-O0", "-g") == cc.default_flags()


@pytest.fixture
def quick_flags(monkeypatch):
    """-O0: the agreement does not depend on the optimisation level, and it compiles fastest."""
    monkeypatch.setenv(cc.ENV_FLAGS, "-O0")


@needs_cc
@pytest.mark.slow
def test_compiled_trim_equals_vm(cache, quick_flags, model):
    from spin_ocp.trim import rectilinear_trim
    from spin_ocp.units import FT, KT

    vm = rectilinear_trim(model, 90 * KT, 10000 * FT, 0.0, compile=False)
    c = rectilinear_trim(model, 90 * KT, 10000 * FT, 0.0, compile=True)
    assert c.success and vm.success
    assert np.allclose([c.alpha, c.beta, c.theta, c.de, c.dr, c.da],
                       [vm.alpha, vm.beta, vm.theta, vm.de, vm.dr, vm.da], rtol=1e-9, atol=1e-12)
    # the same compiled solver serves another speed and altitude (parameters, no new compile)
    n = len(cc.list_entries())
    c2 = rectilinear_trim(model, 110 * KT, 5000 * FT, 0.0, compile=True)
    vm2 = rectilinear_trim(model, 110 * KT, 5000 * FT, 0.0, compile=False)
    assert len(cc.list_entries()) == n and c2.alpha == pytest.approx(vm2.alpha, rel=1e-9)


@needs_cc
@pytest.mark.slow
def test_compiled_recovery_equals_vm(cache, quick_flags, aircraft):
    """A small recovery (N 25): the same optimum (objective to 1e-6 relative) compiled and on the VM.

    (At N 20 the shipped problem reaches its optimum, objective to 8 digits, by iteration 30 and
    then stalls at a dual infeasibility near 0.1, on the VM and compiled alike; whether Ipopt
    exits within 500 iterations depends on rounding. N 25 converges in 50-60.)"""
    from spin_ocp.recovery.problem import load_recovery_problem
    from spin_ocp.recovery.solve import solve_recovery

    pr = load_recovery_problem("problems/recovery_min_altitude.toml", aircraft).with_options(N=25)
    out = {}
    for mode in (False, True):
        res = solve_recovery(pr.with_options(compile=mode), progress=None, resimulate=False, with_baselines=False)
        out[mode] = res
    vm, c = out[False], out[True]
    assert c.solver_kind.startswith("compiled C") and vm.solver_kind.startswith("virtual machine")
    assert c.stages[-1].objective == pytest.approx(vm.stages[-1].objective, rel=1e-6)
    assert c.altitude_lost_m == pytest.approx(vm.altitude_lost_m, abs=1e-3)
    assert c.ipopt_status == vm.ipopt_status == "Solve_Succeeded"


@needs_cc
@pytest.mark.slow
def test_compiled_spin_trim_and_its_newton_functions_equal_vm(cache, quick_flags, model):
    """The spin trim's solver, residual, Jacobians and the mode finder's stability Jacobian (one
    library) give the VM's spin mode, values and eigenvalues, and the same continuation branch
    (points, eigenvalues, stability, turning points, bifurcations)."""
    from spin_ocp.spin.modes import ModeFinder
    from spin_ocp.spin.trim import spin_mode_from_z
    from spin_ocp.units import DEG

    u = np.array([-25 * DEG, -25 * DEG, 0.0, 0.0])
    guess = np.array([45.7, 48.7 * DEG, -5.3 * DEG, 2.75, -41 * DEG, -1.6 * DEG])
    fvm, fc = ModeFinder(model, compile=False), ModeFinder(model, compile=True)
    vm, c = fvm.trimmer, fc.trimmer
    assert c.build.compiled and not vm.build.compiled
    zv = vm.solve(u, 3048.0, guess)[0]
    zc = c.solve(u, 3048.0, guess)[0]
    assert np.allclose(zc, zv, rtol=1e-9, atol=1e-12)
    z1, e = zv * 1.01, np.array([0.0, 1.0, 0.0, 0.0])
    scale, tangent = np.array([50.0, 1, 1, 1, 1, 1, 1]), np.ones(7) / np.sqrt(7.0)
    w_pred = np.append(zv, u[1]) / scale + 0.01 * tangent
    for fv, fcc, args in ((vm.residual, c.residual, (z1, u, 3048.0)), (vm.jacobian, c.jacobian, (z1, u, 3048.0)),
                          (vm.jacobian_along, c.jacobian_along, (z1, u, 3048.0, e)),
                          (vm.corrector, c.corrector, (w_pred, tangent, u, 3048.0, e, scale))):
        a, b = fv(*args), fcc(*args)
        for x, y in zip(a if isinstance(a, (list, tuple)) else [a], b if isinstance(b, (list, tuple)) else [b]):
            assert np.allclose(np.asarray(y), np.asarray(x), rtol=1e-12, atol=1e-14)
    mv = fvm.stability(spin_mode_from_z(model, zv, u, 3048.0))
    mc = fc.stability(spin_mode_from_z(model, zv, u, 3048.0))
    assert np.allclose(mc.eigenvalues, mv.eigenvalues, rtol=1e-10, atol=1e-12) and mc.stable == mv.stable
    # continuation on the compiled corrector and stability Jacobian, and on the VM: the same branch
    from spin_ocp.spin.continuation import continue_spin

    bv, bc = (continue_spin(model, u, 3048.0, zv, "dr", 0.0, finder=f) for f in (fvm, fc))
    assert len(bc.mu) == len(bv.mu) > 10 and bc.stop_reason == bv.stop_reason
    assert np.allclose(bc.z, bv.z, rtol=1e-10, atol=1e-12) and np.allclose(bc.mu, bv.mu, rtol=0, atol=1e-12)
    assert np.allclose(np.array(bc.eigenvalues), np.array(bv.eigenvalues), rtol=1e-10, atol=1e-10)
    assert np.array_equal(bc.stable, bv.stable) and bv.turning_points and bv.bifurcations
    assert [t["index"] for t in bc.turning_points] == [t["index"] for t in bv.turning_points]
    assert [(b["index"], b["type"]) for b in bc.bifurcations] == [(b["index"], b["type"]) for b in bv.bifurcations]


def test_build_lock_makes_a_second_holder_wait_and_says_so(cache):
    """While one holder has an entry's build lock, another waits (and says so) until it is released."""
    import threading
    import time

    held, release, events = threading.Event(), threading.Event(), []

    def first():
        with cc.build_lock("k" * 64, "toy"):
            events.append("first in")
            held.set()
            release.wait(10)
            events.append("first out")

    t = threading.Thread(target=first)
    t.start()
    held.wait(10)
    msgs = []
    threading.Timer(0.5, release.set).start()
    t0 = time.perf_counter()
    with cc.build_lock("k" * 64, "toy", say=msgs.append, poll_s=0.05):
        events.append("second in")
    t.join()
    assert events == ["first in", "first out", "second in"]
    assert msgs and "another process is compiling toy" in msgs[0] and time.perf_counter() - t0 >= 0.4
    with cc.build_lock("j" * 64, "other", say=msgs.append):  # another entry's lock: no wait
        pass
    assert len(msgs) == 1
    assert cc.clear() == 0 and not list(cache.glob(".lock-*"))  # clear removes the lock files


def _build_toy_in_a_process(barrier, results, cache):
    os.environ[cc.ENV_CACHE] = str(cache)
    barrier.wait(60)
    b = compiled.build_function(toy_function(), compile=True, say=lambda m: None)
    results.put((b.cache_hit, b.compile_time_s > 0, b.library))


def toy_function():
    x = ca.MX.sym("x", 3)
    return ca.Function("toy_fn", [x], [ca.sin(x) * ca.sumsqr(x)])


@needs_cc
def test_processes_missing_the_same_entry_compile_it_once(cache):
    """Two processes that miss the same entry at the same moment: one compiles it, the other
    waits for the build lock and loads that library (without the lock both would compile)."""
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    barrier, results = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_build_toy_in_a_process, args=(barrier, results, cache)) for _ in range(2)]
    for p in procs:
        p.start()
    got = [results.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(30)
    assert sorted(hit for hit, _, _ in got) == [False, True]  # one miss that compiled, one hit
    assert sorted(compiled_ for _, compiled_, _ in got) == [False, True]
    assert len({lib for _, _, lib in got}) == 1 and len(cc.list_entries()) == 1


@needs_cc
def test_cli_cache_list_and_clear(cache, capsys):
    from spin_ocp.cli import main

    b = compiled.build_nlpsol("toy", toy_nlp(TOY_VALUES), OPTS, compile=True, say=lambda m: None)
    assert main(["cache", "list"]) == 0
    out = capsys.readouterr().out
    assert str(cache) in out and b.key[:12] in out and "toy" in out and " ok" in out
    assert main(["cache", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [e["key"] for e in listed["entries"]] == [b.key] and listed["entries"][0]["valid"]
    assert main(["cache", "clear"]) == 0
    assert "removed 1 entry" in capsys.readouterr().out
    assert cc.list_entries() == [] and not (cache / b.key).exists()


@pytest.mark.parametrize("argv", [["recover", "problems/recovery_min_altitude.toml"], ["spin-modes"], ["continuation"],
                                  ["atlas"], ["trim", "rectilinear", "--speed-kt", "90", "--altitude-ft", "10000"]])
def test_solver_commands_take_compile_and_no_compile(argv):
    """--compile / --no-compile set the compile setting; neither leaves it to the library default."""
    from spin_ocp.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(argv + ["--out", "x", "--no-compile"]).compile is False
    assert parser.parse_args(argv + ["--out", "x", "--compile"]).compile is True
    assert parser.parse_args(argv + ["--out", "x"]).compile is None
    with pytest.raises(SystemExit):
        parser.parse_args(argv + ["--out", "x", "--compile", "--no-compile"])


def _spline(rng, x, degrees_breakpoints, m):
    """A tensor B-spline table of random values on [-1, 1] per axis at x (MX)."""
    from spin_ocp.aerodata.interpolants import spline_coefficients

    bps = [np.linspace(-1.0, 1.0, n) for n in degrees_breakpoints]
    degrees = [3 if len(b) >= 4 else 2 for b in bps]
    knots, coeffs = spline_coefficients(bps, rng.normal(size=[len(b) for b in bps] + [m]), degrees)
    return ca.bspline(x, ca.DM(np.moveaxis(coeffs, -1, 0).ravel(order="F")), [list(k) for k in knots], degrees, m, {})


def _spline_function(rng, degrees_breakpoints, m):
    """A tensor B-spline table (random values) with its Jacobian and a weighted Hessian."""
    x, w = ca.MX.sym("x", len(degrees_breakpoints)), ca.MX.sym("w", m)
    y = _spline(rng, x, degrees_breakpoints, m)
    return ca.Function("tab", [x, w], [y, ca.jacobian(y, x), ca.hessian(ca.dot(w, y), x)[0]])


def _shared_library(text, folder, name):
    import subprocess

    src, lib = folder / f"{name}.c", folder / f"lib{name}.so"
    src.write_text(text)
    subprocess.run(list(cc.find_compiler().command) + ["-O1", "-fPIC", "-shared", str(src), "-o", str(lib), "-lm"],
                   check=True, capture_output=True)
    return ca.external("tab", str(lib))


def _split_library(units, folder):
    """The code units compiled at -O1 each and linked into one library (the function ``tab``)."""
    import subprocess

    cmd = list(cc.find_compiler().command)
    for i, u in enumerate(units):
        (folder / f"u{i}.c").write_text(u)
        subprocess.run(cmd + ["-O1", "-fPIC", "-c", f"u{i}.c", "-o", f"u{i}.o"], cwd=folder, check=True,
                       capture_output=True)
    subprocess.run(cmd + ["-shared", "-o", "libsplit.so"] + [f"u{i}.o" for i in range(len(units))] + ["-lm"],
                   cwd=folder, check=True, capture_output=True)
    return ca.external("tab", str(folder / "libsplit.so"))


@needs_cc
@pytest.mark.parametrize("sizes,m", [((3, 4, 5, 4, 3), 6), ((5, 3, 4), 2), ((4,), 3), ((3, 3), 1),
                                     ((4,), 6), ((3, 4), 6), ((3, 4, 5, 4), 34)])
def test_loop_contraction_is_bit_for_bit_casadis_recursion(tmp_path, sizes, m):
    """Tables of 1 to 5 axes, degrees 2 and 3, with and without the six-output path: value,
    Jacobian and Hessian (whose splines have rows of 1 and 2 basis values) from the loop form of
    the B-spline contraction equal CasADi's own generated C exactly, at random points."""
    from spin_ocp.c_runtime import with_loop_contraction

    rng = np.random.default_rng(len(sizes))
    gen = ca.CodeGenerator("tab", {})
    gen.add(_spline_function(rng, sizes, m))
    text = gen.dump()
    loop, replaced = with_loop_contraction(text)
    assert replaced and loop != text
    ref, new = _shared_library(text, tmp_path, "ref"), _shared_library(loop, tmp_path, "loop")
    for _ in range(200):
        x, w = rng.uniform(-1.0, 1.0, len(sizes)), rng.normal(size=m)
        x[rng.random(len(sizes)) < 0.1] = 1.0  # on the last knot too
        for a, b in zip(ref(x, w), new(x, w)):
            assert np.array_equal(np.asarray(a), np.asarray(b))


def test_loop_contraction_leaves_other_text_alone():
    from spin_ocp.c_runtime import RECURSIVE_TTV, with_loop_contraction

    other = RECURSIVE_TTV.replace("weight * w[i]", "w[i] * weight")
    assert with_loop_contraction("int f(void);\n" + other) == ("int f(void);\n" + other, False)


@needs_cc
def test_register_products_are_bit_for_bit_casadis_loops(tmp_path):
    """The dense product with its sums in registers gives CasADi's loops' z exactly, for both
    orientations, shapes with 1 to 9 rows (the 4-, 2- and 1-row blocks), and arguments that
    overlap z (where CasADi's own loops must run: their result depends on the overlap)."""
    import ctypes
    import subprocess

    from spin_ocp.c_runtime import PLAIN_MTIMES, with_register_products

    new, replaced = with_register_products("#include <math.h>\n" + PLAIN_MTIMES)
    assert replaced
    ref = PLAIN_MTIMES.replace("void casadi_mtimes_dense(", "void reference_mtimes(", 1)
    src, lib = tmp_path / "mt.c", tmp_path / "libmt.so"
    src.write_text("typedef double casadi_real;\ntypedef long long int casadi_int;\n" + new + ref)
    subprocess.run(list(cc.find_compiler().command) + ["-O3", "-fPIC", "-shared", str(src), "-o", str(lib)],
                   check=True, capture_output=True)
    so = ctypes.CDLL(str(lib))
    dp, ll = ctypes.POINTER(ctypes.c_double), ctypes.c_longlong
    for fn in (so.casadi_mtimes_dense, so.reference_mtimes):
        fn.argtypes, fn.restype = [dp, ll, ll, dp, ll, dp, ll], None

    def run(fn, buf, ix, iy, iz, nr, nc, ny, tr):
        b = buf.copy()
        at = b.ctypes.data_as(dp)
        fn(ctypes.cast(ctypes.addressof(at.contents) + 8 * ix, dp), nr, nc,
           ctypes.cast(ctypes.addressof(at.contents) + 8 * iy, dp), ny,
           ctypes.cast(ctypes.addressof(at.contents) + 8 * iz, dp), tr)
        return b

    rng = np.random.default_rng(3)
    for nr, nc, ny, tr in [(2, 17, 1, 0), (1, 17, 1, 0), (17, 2, 1, 0), (2, 1, 17, 0), (3, 3, 1, 0), (6, 5, 1, 0),
                           (34, 4, 1, 0), (9, 4, 3, 0), (5, 7, 2, 1), (1, 1, 1, 1), (7, 3, 4, 1)]:
        nx, ny_el, nz = nr * nc, (nr if tr else nc) * ny, (nc if tr else nr) * ny
        buf = rng.normal(size=nx + ny_el + nz) * 10.0 ** rng.integers(-8, 8, nx + ny_el + nz)
        apart = (0, nx, nx + ny_el)  # x, y, z one after another
        for ix, iy, iz in [apart, (0, nx, max(nx - 1, 0)), (nz // 2, nz // 2 + nx, 0)]:  # then z overlapping x
            a = run(so.casadi_mtimes_dense, buf, ix, iy, iz, nr, nc, ny, tr)
            b = run(so.reference_mtimes, buf, ix, iy, iz, nr, nc, ny, tr)
            assert np.array_equal(a, b), (nr, nc, ny, tr, ix, iy, iz)
    assert with_register_products("int f(void);\n") == ("int f(void);\n", False)


@needs_cc
def test_table_memo_is_bit_for_bit_and_hits(tmp_path):
    """The per-thread memo of constant tables gives the unmemoised library's value, Jacobian and
    Hessian exactly: two tables (5 axes with 6 outputs, 4 axes with 34) behind a Function, so its
    derivative functions read them again at the same points, over more distinct points than the memo
    has slots, points met before and points one ulp from them, on two threads of a thread map, from
    code split into two units. It does hit (the library compiled with its counters)."""
    import ctypes
    import subprocess

    from spin_ocp.c_runtime import MEMO_SLOTS, with_loop_contraction, with_table_memo

    rng = np.random.default_rng(11)
    x = ca.MX.sym("x", 5)
    table = ca.Function("table", [x], [ca.vertcat(_spline(rng, x, (3, 4, 5, 4, 3), 6), _spline(rng, x[:4], (3, 4, 5, 4), 34))],
                        {"never_inline": True})  # its derivative functions are generated apart, as in f's
    y = table(x)
    point = ca.Function("point", [x], [y, ca.jacobian(y, x), ca.hessian(ca.sumsqr(y), x)[0]])
    X = ca.MX.sym("X", 5, 64)
    outs = point.map(64, "thread", 2)(X)
    fun = ca.Function("tab", [X], list(outs))
    gen = ca.CodeGenerator("memo", {})
    gen.add(fun)
    plain = with_loop_contraction(gen.dump())[0]
    memo, replaced = with_table_memo(plain)
    assert replaced and "CASADI_PREFIX(nd_boor_memo)(" in memo and with_table_memo("int f(void);\n") == (
        "int f(void);\n", False)
    units = cc.split_code(memo, parts=2, min_bytes=0)
    assert len(units) == 2
    cmd = list(cc.find_compiler().command) + ["-O1", "-fPIC", "-DSPIN_OCP_MEMO_STATS"]
    for i, u in enumerate(units):
        (tmp_path / f"u{i}.c").write_text(u)
        subprocess.run(cmd + ["-c", f"u{i}.c", "-o", f"u{i}.o"], cwd=tmp_path, check=True, capture_output=True)
    subprocess.run(cmd + ["-shared", "-o", "libmemo.so", "u0.o", "u1.o", "-lm", "-lpthread"], cwd=tmp_path,
                   check=True, capture_output=True)
    new, ref = ca.external("tab", str(tmp_path / "libmemo.so")), _shared_library(plain, tmp_path, "ref")
    counts = ctypes.CDLL(str(tmp_path / "libmemo.so"))
    hits, misses = (ctypes.c_longlong.in_dll(counts, n) for n in ("spin_ocp_memo_hits", "spin_ocp_memo_misses"))
    for _ in range(3 * MEMO_SLOTS // 64):
        pts = rng.uniform(-1.0, 1.0, (5, 64))  # the map's first thread takes columns 0-31, the second 32-63
        pts[:, 16:32] = pts[:, :16]
        for j in range(16):  # points one ulp away from one before them, in one coordinate
            pts[j % 5, 16 + j] = np.nextafter(pts[j % 5, 16 + j], 2.0)
        pts[:, 48:] = pts[:, 32:48]  # points met before
        for a, b in zip(new(pts), ref(pts)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    assert hits.value > 0 and misses.value > 0


@needs_cc
def test_hot_helpers_marked_and_bit_for_bit(tmp_path):
    """The B-spline and dense-product helpers are marked -O3 (their definitions only, the macro
    once); the marked library (here with its AVX2 clones where the CPU has AVX2) gives exactly the
    unmarked one's value, Jacobian and Hessian, and
    a later translation unit of split_code still holds its own static copies of the helpers."""
    from spin_ocp.c_runtime import HOT_HELPERS, HOT_MACRO, LEAF_HELPERS, with_hot_helpers, with_loop_contraction

    rng = np.random.default_rng(7)
    gen = ca.CodeGenerator("tab", {})
    gen.add(_spline_function(rng, (3, 4, 5, 4, 3), 6))
    text = with_loop_contraction(gen.dump())[0]
    hot = with_hot_helpers(text)
    assert hot.count(HOT_MACRO) == 1 and hot.count("#define SPIN_OCP_HOT") == 3  # x86-64 glibc, GCC, others
    marked = [h for h in HOT_HELPERS if f"SPIN_OCP_HOT\nvoid {h}(" in hot]
    assert set(marked) == {h for h in HOT_HELPERS if f"\nvoid {h}(" in text} and "casadi_tensor_ttv" in marked
    leaf = [h for h in LEAF_HELPERS if re.search(rf"SPIN_OCP_LEAF\n(void|casadi_real|casadi_int) {h}\(", hot)]
    assert set(leaf) == {h for h in LEAF_HELPERS if re.search(rf"\n(void|casadi_real|casadi_int) {h}\(", text)}
    assert "casadi_clear" in leaf and "casadi_copy" in leaf
    assert with_hot_helpers("int f(void);\n") == "int f(void);\n"
    ref, new = _shared_library(text, tmp_path, "ref"), _shared_library(hot, tmp_path, "hot")
    for _ in range(100):
        x, w = rng.uniform(-1.0, 1.0, 5), rng.normal(size=6)
        for a, b in zip(ref(x, w), new(x, w)):
            assert np.array_equal(np.asarray(a), np.asarray(b))
    units = cc.split_code(hot, parts=2, min_bytes=0)
    assert len(units) == 2 and "SPIN_OCP_HOT\nstatic void casadi_tensor_ttv(" in units[1]


def _alpha_dot_like_function():
    """Dense 2 x 17 and 3 x 3 products of a spline basis, fed back three times (the shape of the
    alpha-dot loop), with its Jacobian and a weighted Hessian: CasADi writes them with literal-size
    dense products, clears and copies of work vectors."""
    x, w = ca.MX.sym("x", 3), ca.MX.sym("w", 2)
    knots = [[-1.0] * 4 + list(np.linspace(-0.9, 0.9, 13)) + [1.0] * 4]
    W = ca.reshape(ca.sin(x[0] * ca.DM(np.arange(1.0, 35.0)) / 7.0), 2, 17)
    R = ca.reshape(ca.cos(x[2] * ca.DM(np.arange(1.0, 10.0))), 3, 3)
    y, s = ca.vertcat(0.1, -0.2), x[1]
    for _ in range(3):
        basis = ca.bspline(ca.fmin(ca.fmax(s, -1.0), 1.0), np.eye(17).ravel().tolist(), knots, [3], 17, {})
        y = ca.mtimes(W, basis)
        s = x[1] + 0.3 * ca.tanh(y[0]) - 0.1 * (R @ ca.vertcat(y, x[2]))[1]
    out = ca.vertcat(y, s)
    return ca.Function("tab", [x, w], [out, ca.jacobian(out, x), ca.hessian(ca.dot(w, out[:2]), x)[0]])


@needs_cc
def test_shaped_products_inline_moves_and_small_functions_at_o2_are_bit_for_bit(tmp_path):
    """The dense products of literal size go to functions of their shape, the clears and copies
    between work vectors become builtins, and split units mark their small functions -O2: the
    library (one unit, and split in two) gives exactly the value, Jacobian and Hessian of the
    text without these edits."""

    from spin_ocp.c_runtime import with_inline_moves, with_register_products, with_shaped_products

    gen = ca.CodeGenerator("tab", {})
    gen.add(_alpha_dot_like_function())
    ref = with_register_products(gen.dump())[0]
    shaped, did_shape = with_shaped_products(ref)
    new, did_move = with_inline_moves(shaped)
    assert did_shape and did_move
    body = new[new.find("\nstatic const casadi_"):]
    assert "spin_ocp_mtimes_dense_2_17_1_0(" in body and "spin_ocp_mtimes_dense_3_3_1_0(" in body
    assert not re.search(r"casadi_mtimes_dense\([^;]*, \d+, \d+, [^;]*, \d+, [^;]*, [01]\);", body)
    assert "SPIN_OCP_CLEAR(" in body and "SPIN_OCP_COPY(" in body
    assert not re.search(r"\bcasadi_(clear|copy)\((w\d+|\(&w\d+\))(\+\d+)?, \d+\);", body)
    assert with_shaped_products("int f(void);\n") == ("int f(void);\n", False)
    assert with_inline_moves("int f(void);\n") == ("int f(void);\n", False)
    units = [cc.with_small_functions_at_o2(u, limit=10_000) for u in cc.split_code(new, parts=2, min_bytes=0)]
    assert len(units) == 2 and all(u.startswith(cc.SMALL_AT_O2) for u in units)
    assert any("SPIN_OCP_SMALL_FUNCTION int casadi_f" in u for u in units)
    split = _split_library(units, tmp_path)
    reference, one_unit = _shared_library(ref, tmp_path, "ref"), _shared_library(new, tmp_path, "new")
    rng = np.random.default_rng(11)
    for _ in range(50):
        x, w = rng.uniform(-1.2, 1.2, 3), rng.normal(size=2)
        for a, b, c in zip(reference(x, w), one_unit(x, w), split(x, w)):
            assert np.array_equal(np.asarray(a), np.asarray(b)) and np.array_equal(np.asarray(a), np.asarray(c))


@needs_cc
def test_code_units_dealt_by_cost_link_to_the_same_library(tmp_path):
    """split_code deals the functions to units by cost, not in runs: the units still compile and
    link (prototypes of the other units' functions), each thread-map worker stays in its map
    function's unit, each heading comment with its function, and the split library gives exactly
    the single unit's value, Jacobian and Hessian."""
    import re

    x, Z = ca.MX.sym("x", 3), ca.MX.sym("z", 24)
    inner = ca.Function("inner", [x], [ca.sin(x) * ca.exp(x[0]) + ca.sumsqr(x) * ca.cos(x[2])])
    total = ca.sum2(ca.sum1(inner.map(8, "thread", 2)(ca.reshape(Z, 3, 8)) ** 2))
    fun = ca.Function("tab", [Z], [total, ca.jacobian(total, Z), ca.hessian(total, Z)[0]])
    gen = ca.CodeGenerator("split", {})
    gen.add(fun)
    text = gen.dump()
    units = cc.split_code(text, parts=3, min_bytes=0)
    assert len(units) == 3
    for u in units:
        if "thread_args[" in u:
            assert "_args_t {" in u  # the worker's struct is where its map function is
        for m in re.finditer(r"^int (casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, casadi_int\* iw, "
                             r"casadi_real\* w, int mem\) \{", u, re.MULTILINE):
            assert u[:m.start()].rstrip().endswith("*/")  # its heading comment
    split, single = _split_library(units, tmp_path), _shared_library(text, tmp_path, "single")
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = rng.uniform(-1.0, 1.0, 24)
        for a, b in zip(split(z), single(z)):
            assert np.array_equal(np.asarray(a), np.asarray(b))


def test_constant_tables_assemble_to_the_same_doubles():
    """The tables' decimal literals become raw doubles, each the correctly rounded value of its
    literal (what a C compiler makes of it), in order, one symbol per table."""
    values = [0.1, -2.5e-300, 1.0 / 3.0, 6.02214076e23, -0.0]
    body = ", ".join(repr(v) for v in values)
    data = f"/* tables */\nconst double pre_c1[5] =\n  {{{body}}};\nconst double pre_c7[2] =\n  {{1.5,\n  -2.25}};\n"
    asm, raw = cc.data_assembly(data)
    got, want = np.frombuffer(raw, "<f8"), np.array(values + [1.5, -2.25])
    assert np.array_equal(got.view("<i8"), want.view("<i8"))  # bit for bit (also the sign of -0.0)
    assert ".globl pre_c1" in asm and ".globl pre_c7" in asm and f'"{cc.DATA_BIN}", 40, 16' in asm
    assert cc.data_assembly(data.replace("[2]", "[3]")) is None  # a size that does not match: the C path
    assert cc.data_assembly(data.replace("-2.25", "-2.25x")) is None  # a literal that does not parse: the C path
    # sparsity patterns: 64-bit integers after the doubles, where casadi_int is long long int
    ints = data + "const casadi_int pre_s3[4] =\n  {3, 0,\n  9007199254740993, 7};\n"
    asm, raw = cc.data_assembly("#define casadi_int long long int\n" + ints)
    assert np.frombuffer(raw[56:], "<i8").tolist() == [3, 0, 9007199254740993, 7]  # exact beyond 2**53
    assert ".globl pre_s3" in asm and f'"{cc.DATA_BIN}", 56, 32' in asm
    assert cc.data_assembly("#define casadi_int int\n" + ints) is None  # another width: the C path


def test_sparsity_patterns_and_tables_move_to_the_data_unit():
    """Large tables and sparsity patterns leave the code for extern declarations of the same
    names; small ones stay; the data unit defines them with the code's casadi_int."""
    gen = ca.CodeGenerator("moved", {})
    gen.add(sparse_and_table_function())
    code, data = cc.split_constants(gen.dump())
    moved = re.findall(r"^extern const (casadi_real|casadi_int) (casadi_[cs]\d+)\[(\d+)\];$", code, re.MULTILINE)
    assert {k for k, _, _ in moved} == {"casadi_real", "casadi_int"}
    assert all(int(n) >= 1000 for _, _, n in moved)
    assert re.search(r"^static const casadi_int casadi_s\d+\[\d+\] = ", code, re.MULTILINE)  # small ones stay
    assert "#define casadi_int long long int" in data
    for kind, name, n in moved:
        c_type = "double" if kind == "casadi_real" else "casadi_int"
        assert f"const {c_type} moved_{name[len('casadi_'):]}[{n}] =" in data


def big_table_function():
    """A B-spline with more coefficients than split_constants moves into the data unit."""
    from spin_ocp.aerodata.interpolants import build_interpolant

    grid = (np.linspace(0, 1, 40), np.linspace(-1, 1, 30))
    vals = np.sin(3 * grid[0])[:, None, None] * np.cos(2 * grid[1])[None, :, None] + np.arange(2) * 0.1
    tab = build_interpolant("big", ("a", "b"), grid, vals, ("c", "d"), pad=False)
    x = ca.MX.sym("x", 2)
    y = tab(x[0], x[1])
    return ca.Function("big_table", [x], [y, ca.jacobian(y, x)])


def sparse_and_table_function():
    """:func:`big_table_function` with a large sparse output (a sparsity pattern of 3 003 integers)."""
    big = big_table_function()
    x = ca.MX.sym("x", 2)
    y, jac = big(x)
    diag = ca.diag(ca.repmat(y[0] * x[1], 1500, 1) + ca.DM(np.arange(1500.0)))
    return ca.Function("big_table", [x], [y, jac, diag])


@needs_cc
@pytest.mark.parametrize("platform", ["linux", "darwin"])
def test_data_unit_assembled_or_compiled_gives_the_vm_values(cache, quick_flags, monkeypatch, platform):
    """The constant tables and sparsity patterns as assembled raw numbers (ELF) or as C
    (elsewhere): same values and output patterns as the VM."""
    import sys

    monkeypatch.setattr(sys, "platform", platform)
    fun = sparse_and_table_function()
    built = compiled.build_function(fun, compile=True, say=lambda m: None)
    assert built.compiled
    units = json.loads((Path(built.library).parent / cc.META).read_text())["units"]
    assert ("data.s" if platform == "linux" else "data.c") in units
    for i in range(fun.n_out()):
        assert built.solver.sparsity_out(i) == fun.sparsity_out(i)
    for x in np.random.default_rng(3).uniform([0, -1], [1, 1], (50, 2)):
        for a, b in zip(fun(x), built.solver(x)):
            assert a.sparsity() == b.sparsity()
            assert np.allclose(np.asarray(b.nonzeros()), np.asarray(a.nonzeros()), rtol=1e-14, atol=1e-15)
