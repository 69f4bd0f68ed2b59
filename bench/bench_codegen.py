"""Benchmark of the generated C model: one RK4 step and a 70 s simulation.

Run as ``python bench/bench_codegen.py [--out DIR]``. Measured side by side in one run:

* C:      ``spin_rk4`` in a C loop (generated ``bench_rk4`` program, ns/step, gcc -O3);
* fast C: ``spin_rk4_fast`` (spin_ocp.codegen_fast) in the same C loop (``bench_rk4_fast``), with
          its arithmetic counted from its work counters, and the gap of its 70 s simulation to
          the CasADi step's;
* VM:     the CasADi virtual machine, ``spin_rk4.map(1000)`` called from Python, per step
          (batch, so the tens of microseconds of a Python call are spread over 1000 steps),
          and ``spin_rk4.mapaccum(7000)`` for the 70 s simulation (one call);
* JSBSim: ``FGFDMExec.run()`` of the c172x shipped with the pip package at its default
          dt (1/120 s), called from Python (so it includes one Python->C++ call per step);
* tables: one evaluation of each B-spline table alone, in C, to show what limits the C step.

Writes ``bench/results/codegen.json`` (medians, ratios, machine). Takes about a minute
(most of it compiling the C file).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import machine_info

import numpy as np

HERE = Path(__file__).resolve().parent
N_STEPS_70 = 7000  # 70 s at dt 0.01

TABLE_BENCH_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "tables_gen.h"
static double now(void) { struct timespec ts; clock_gettime(CLOCK_MONOTONIC, &ts); return ts.tv_sec + 1e-9 * ts.tv_nsec; }
typedef int (*fun_t)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
typedef int (*work_t)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
static double bench(const char* name, fun_t f, work_t wk, int n_in, long n, int reps) {
  casadi_int na, nr, niw, nw; wk(&na, &nr, &niw, &nw);
  const casadi_real** arg = malloc(na * sizeof(*arg)); casadi_real** res = malloc(nr * sizeof(*res));
  casadi_int* iw = malloc((niw + 1) * sizeof(*iw)); casadi_real* w = malloc((nw + 1) * sizeof(*w));
  casadi_real in[64][8], out[16], acc = 0, best = 1e30;
  int i, j, r; long k;
  srand(1);
  for (i = 0; i < 64; ++i) for (j = 0; j < 8; ++j) in[i][j] = 0.9 * ((double)rand() / RAND_MAX - 0.5);
  res[0] = out;
  for (r = 0; r < reps; ++r) {
    double t0 = now();
    for (k = 0; k < n; ++k) { arg[0] = in[k & 63]; f(arg, res, iw, w, 0); acc += out[0]; }
    double t = (now() - t0) / n; if (t < best) best = t;
  }
  printf("%s %.6g %g\n", name, 1e9 * best, acc);
  free(arg); free(res); free(iw); free(w);
  return best;
}
int main(int argc, char** argv) {
  long n = 200000;
  BENCH_CALLS
  return 0;
}
"""


def run(cmd, cwd, timeout=900):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{cmd} failed:\n{proc.stdout}\n{proc.stderr}")
    return proc.stdout


def bench_c(out, x0, u0, repeats=7):
    (out / "bench_state.txt").write_text(" ".join(f"{v:.17g}" for v in [*x0, *u0]) + "\n")

    def times(n):
        lines = run([str(out / "bench_rk4"), str(n), str(repeats), "0.01"], out).splitlines()
        ns = [float(ln.split()[1]) for ln in lines if ln.startswith("ns_per_step")]
        tot = [float(ln.split()[3]) for ln in lines if ln.startswith("ns_per_step")]
        return ns, tot

    ns, _ = times(2000)
    _, tot70 = times(N_STEPS_70)
    return statistics.median(ns), statistics.median(tot70)


def bench_fast(out, x0, u0, repeats=7):
    """Median ns per ``spin_rk4_fast`` step (2000 steps), median s of 7000 steps, the work
    counters and the final state of the last 7000-step run (fresh workspace per run), and the
    median ns per step and counters with the elevator changing every step (blocks rebuilt)."""
    from spin_ocp.codegen_fast import COUNTERS

    (out / "bench_state.txt").write_text(" ".join(f"{v:.17g}" for v in [*x0, *u0]) + "\n")

    def times(n, *mode):
        lines = run([str(out / "bench_rk4_fast"), str(n), str(repeats), "0.01", *mode], out).splitlines()
        ns = [float(ln.split()[1]) for ln in lines if ln.startswith("ns_per_step")]
        tot = [float(ln.split()[3]) for ln in lines if ln.startswith("ns_per_step")]
        counts = next(dict(zip(COUNTERS, map(int, ln.split()[1:]))) for ln in lines if ln.startswith("counts"))
        final = next([float(v) for v in ln.split()[1:]] for ln in lines if ln.startswith("final"))
        return ns, tot, counts, final

    ns, _, _, _ = times(2000)
    _, tot70, counts, final = times(N_STEPS_70)
    ns_changing, _, counts_changing, _ = times(2000, "changing")
    return (statistics.median(ns), statistics.median(tot70), counts, final, statistics.median(ns_changing),
            counts_changing)


def c_final_state(out, x0, u0):
    """Final state of 7000 ``spin_rk4`` steps in C (the CasADi-generated step)."""
    (out / "bench_state.txt").write_text(" ".join(f"{v:.17g}" for v in [*x0, *u0]) + "\n")
    lines = run([str(out / "bench_rk4"), str(N_STEPS_70), "1", "0.01"], out).splitlines()
    return next([float(v) for v in ln.split()[1:]] for ln in lines if ln.startswith("final"))


def fast_gap_70s(ctx, every=50):
    """Gap of 7000 fast steps to CasADi's ``spin_rk4.mapaccum(7000)`` (the same step on the VM),
    for the starboard spin and its mirror image: t (s) and max over components of
    |fast - casadi| / (range of the component over the run), every ``every`` steps."""
    from spin_ocp.codegen_fast import FastStep
    from spin_ocp.dynamics import SpinModel

    model = SpinModel(ctx["aircraft"])
    fast = FastStep(ctx["out"])
    sim = ctx["funs"]["spin_rk4"].mapaccum(N_STEPS_70)
    out = {"t_s": [0.01 * k for k in range(every, N_STEPS_70 + 1, every)]}
    for name, (x, u) in (("starboard", (ctx["x0"], ctx["u0"])),
                         ("port", (model.mirror_state(ctx["x0"]), model.mirror_control(ctx["u0"])))):
        fast.reset()
        F = fast.simulate(x, u, 0.01, N_STEPS_70)[1:]
        R = np.asarray(sim(x, u, 0.01)).T
        gap = (np.abs(F - R) / np.abs(R).max(axis=0)).max(axis=1)
        out[name] = [float(np.max(gap[:k])) for k in range(every, N_STEPS_70 + 1, every)]
    return out


def bench_vm(funs, x0, u0, repeats=7):
    rk4 = funs["spin_rk4"]
    F = rk4.map(1000)
    X = np.tile(np.asarray(x0)[:, None], (1, 1000))
    U = np.tile(np.asarray(u0)[:, None], (1, 1000))
    F(X, U, 0.01)
    per_step = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        F(X, U, 0.01)
        per_step.append((time.perf_counter() - t0) / 1000)
    sim = rk4.mapaccum(N_STEPS_70)
    t70 = []
    for _ in range(3):
        t0 = time.perf_counter()
        sim(x0, u0, 0.01)
        t70.append(time.perf_counter() - t0)
    single = []
    for _ in range(200):  # one Python-level call of one step, for reference
        t0 = time.perf_counter()
        rk4(x0, u0, 0.01)
        single.append(time.perf_counter() - t0)
    return statistics.median(per_step), statistics.median(t70), statistics.median(single)


def bench_jsbsim(repeats=5):
    try:
        import jsbsim
    except ImportError:
        return None
    try:
        jsbsim.FGJSBBase().debug_lvl = 0
    except Exception:  # noqa: BLE001 - banner suppression is optional
        pass
    # c172x asks for a CSV log (JSBout172B.csv) in the working folder: run it in a scratch folder
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="spin_jsbsim_") as scratch:
        os.chdir(scratch)
        try:
            return _bench_jsbsim(jsbsim, repeats)
        finally:
            os.chdir(cwd)


def _bench_jsbsim(jsbsim, repeats):
    fdm = jsbsim.FGFDMExec(None)  # default root: jsbsim.get_default_root_dir()
    fdm.load_model("c172x")
    fdm.disable_output()
    fdm["ic/h-sl-ft"] = 10000.0
    fdm["ic/vc-kts"] = 100.0
    fdm.run_ic()
    dt = fdm.get_delta_t()
    n70 = int(round(70.0 / dt))
    per_step, t70 = [], []
    for _ in range(repeats):
        fdm.run_ic()
        t0 = time.perf_counter()
        for _ in range(n70):
            fdm.run()
        t = time.perf_counter() - t0
        t70.append(t)
        per_step.append(t / n70)
    return {"model": "c172x", "dt_s": dt, "step_s": statistics.median(per_step),
            "sim70_s": statistics.median(t70), "steps_70s": n70,
            "root": jsbsim.get_default_root_dir(), "version": getattr(jsbsim, "__version__", "?")}


def bench_tables(aircraft, out, n_it):
    """ns per evaluation, in C, of each table (with its input clamping) and of the alpha-dot loop
    of one ``f`` (the (Cx, Cz) tables contracted to Omega* once, then ``n_it`` 1-D B-splines)."""
    import casadi as ca

    aero = aircraft.aero

    def loop(*x):
        g = aero.rotary_xz_in_omega(*x[:5])
        return sum(g(x[5] + 1e-3 * i) for i in range(n_it))

    tabs = {"base": (5, aero.base), "aileron": (3, aero.aileron), "damping": (2, aero.damping_table),
            "alpha_dot_loop": (6, loop)}
    gen = ca.CodeGenerator("tables_gen.c", {"with_header": True})
    calls = []
    for name, (n_in, tab) in tabs.items():
        # inputs in [-0.45, 0.45] (rad, Omega*): inside the tested ranges
        x = ca.MX.sym("x", n_in)
        gen.add(ca.Function(f"tab_{name}", [x], [tab(*ca.vertsplit(x))]))
        calls.append(f'bench("{name}", tab_{name}, tab_{name}_work, {n_in}, n, 5);')
    gen.generate(str(out) + "/")
    src = TABLE_BENCH_C.replace("BENCH_CALLS", "\n  ".join(calls))
    (out / "bench_tables.c").write_text(src)
    run(["gcc", "-O3", "-fPIC", "-o", "bench_tables", "bench_tables.c", "tables_gen.c", "-lm"], out)
    res = {}
    for ln in run([str(out / "bench_tables")], out).splitlines():
        name, ns, _ = ln.split()
        res[name] = float(ns)
    return res


# --- arithmetic count of one RK4 step -------------------------------------------------------------

_FREE_OPS = ("OP_INPUT", "OP_OUTPUT", "OP_CONST", "OP_PARAMETER", "OP_GETNONZEROS", "OP_SETNONZEROS",
             "OP_VERTCAT", "OP_HORZCAT", "OP_RESHAPE", "OP_TRANSPOSE", "OP_SUBREF", "OP_SUBASSIGN",
             "OP_GETNONZEROS_PARAM", "OP_ADDNONZEROS", "OP_SPLIT", "OP_HORZSPLIT", "OP_VERTSPLIT",
             "OP_DIAGCAT", "OP_DIAGSPLIT", "OP_PROJECT", "OP_ASSIGN", "OP_DENSIFY", "OP_SPARSIFY")


def bspline_flops(degrees, m):
    """Arithmetic of one tensor B-spline evaluation: de Boor basis per axis, 3 (k+1)^2 each, plus
    the contraction of prod(k+1) coefficients for each of m outputs (a multiply-add, 2 flops)
    and the prod(k+1) basis products."""
    n = int(np.prod([k + 1 for k in degrees]))
    return sum(3 * (k + 1) ** 2 for k in degrees) + n * (2 * m + 1)


def function_flops(fun, degrees_of):
    """Floating-point operations of one call of CasADi Function ``fun``, by walking its MX
    instructions (calls recursed into): element-wise ops count one per nonzero (a sine or a
    division counts 1), ``mtimes`` 2 per multiply-add, a 3x3 ``solve`` 45, a ``dot`` 2n, a B-spline
    :func:`bspline_flops` with the degrees ``degrees_of(n_inputs, n_outputs)`` gives."""
    import casadi as ca

    names = {getattr(ca, n): n for n in dir(ca) if n.startswith("OP_")}
    total = 0
    for k in range(fun.n_instructions()):
        op = names.get(fun.instruction_id(k), "?")
        if op in _FREE_OPS:
            continue
        mx = fun.instruction_MX(k)
        if op == "OP_CALL":
            total += function_flops(mx.which_function(), degrees_of)
        elif op == "OP_BSPLINE":
            total += bspline_flops(degrees_of(mx.dep(0).nnz(), mx.nnz()), mx.nnz())
        elif op == "OP_MTIMES":
            a, b = mx.dep(1), mx.dep(2)
            total += 2 * a.size1() * a.size2() * b.size2()
        elif op == "OP_SOLVE":
            total += 45
        elif op == "OP_DOT":
            total += 2 * mx.dep(0).nnz()
        else:
            total += mx.nnz()
    return total


def rk4_step_flops(model):
    """Estimated flops of one ``spin_rk4`` step of ``model``: 4 f calls plus the RK4 combination."""
    aero = model.aero
    tabs = [aero.base, aero.base_xz, aero.aileron, aero.aileron_xz, aero.damping_table]
    by_shape = {}
    for t in tabs:
        n_last = len(t.last_axis_knots) - t.degrees[-1] - 1
        by_shape[(len(t.axes), len(t.outputs))] = t.degrees
        by_shape[(len(t.axes) - 1, n_last * len(t.outputs))] = t.degrees[:-1]
        by_shape[(1, len(t.outputs))] = t.degrees[-1:]

    def degrees_of(n_in, m):
        return by_shape.get((n_in, m), (3,) * n_in)

    f_flops = function_flops(model.f, degrees_of)
    return {"f_flops": f_flops, "rk4_flops": 4 * f_flops + 13 * 10, "note": "estimate from the MX instructions; "
            "B-splines by the de Boor formula (see bench_codegen.bspline_flops)"}


def scalar_peak_flops():
    """Scalar double-precision peak of one core: clock x 2 FMA ports x 2 flops (x86-64 with FMA)."""
    mhz = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                mhz = float(line.split(":")[1])
                break
    except OSError:
        pass
    return (mhz or 2600.0) * 1e6 * 4, mhz


def prepare(aircraft_name="wamira_like", out=None):
    """Generate and build the C model in ``out`` (a temporary folder if None).

    Returns a dict: aircraft, out (Path), tmp (TemporaryDirectory or None), funs (CasADi
    Functions), x0, u0, c_file_bytes, generate_s, make_O3_s.
    """
    import spin_ocp
    from spin_ocp import codegen

    aircraft = spin_ocp.load_aircraft(aircraft_name)
    tmp = None
    if out is None:
        tmp = tempfile.TemporaryDirectory(prefix="spin_codegen_bench_")
        out = Path(tmp.name)
    else:
        out = Path(out)
    t0 = time.perf_counter()
    codegen.generate_c(aircraft, out, force=tmp is not None)  # never overwrite a user's folder
    t_gen = time.perf_counter() - t0
    t0 = time.perf_counter()
    codegen.build(out)
    t_build = time.perf_counter() - t0
    x0, u0 = codegen.example_initial_state(aircraft)
    return {"aircraft": aircraft, "out": out, "tmp": tmp, "funs": codegen.build_functions(aircraft),
            "x0": x0, "u0": u0, "c_file_bytes": (out / codegen.C_FILE).stat().st_size,
            "generate_s": t_gen, "make_O3_s": t_build}


def measure_steps(ctx, repeats=7, jsbsim_repeats=5, with_jsbsim=True):
    """C loop, CasADi VM and JSBSim c172x timings (s) on a prepared context (see prepare).

    c_step_s / vm_step_s: one RK4 step (dt 0.01) of the C loop / of ``map(1000)`` per step;
    c_70_s / vm_70_s: 7000 steps (70 s); vm_single_s: one Python call of one step.
    """
    c_step, c_70 = bench_c(ctx["out"], ctx["x0"], ctx["u0"], repeats=repeats)
    fast_step, fast_70, counts, fast_final, fast_changing, counts_changing = bench_fast(
        ctx["out"], ctx["x0"], ctx["u0"], repeats=repeats)
    c_final = c_final_state(ctx["out"], ctx["x0"], ctx["u0"])
    vm_step, vm_70, vm_single = bench_vm(ctx["funs"], ctx["x0"], ctx["u0"], repeats=repeats)
    js = bench_jsbsim(repeats=jsbsim_repeats) if with_jsbsim else None
    gap = np.abs(np.subtract(fast_final, c_final)) / np.maximum(np.abs(c_final), 1.0)
    return {"c_step_s": c_step * 1e-9, "c_70_s": c_70, "fast_step_s": fast_step * 1e-9, "fast_70_s": fast_70,
            "fast_counts_7000": counts, "fast_vs_c_70s_max_gap": float(gap.max()),
            "fast_step_changing_controls_s": fast_changing * 1e-9, "fast_counts_changing_2000": counts_changing,
            "vm_step_s": vm_step, "vm_70_s": vm_70, "vm_single_s": vm_single, "jsbsim": js}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=None, help="build folder (default: a temporary folder)")
    ap.add_argument("--aircraft", default="wamira_like")
    args = ap.parse_args(argv)

    from spin_ocp.dynamics import SpinModel

    ctx = prepare(args.aircraft, args.out)
    aircraft, out, tmp = ctx["aircraft"], ctx["out"], ctx["tmp"]
    t_gen, t_build, c_size = ctx["generate_s"], ctx["make_O3_s"], ctx["c_file_bytes"]
    m = measure_steps(ctx)
    c_step, c_70 = m["c_step_s"] * 1e9, m["c_70_s"]
    fast_step, fast_70 = m["fast_step_s"], m["fast_70_s"]
    vm_step, vm_70, vm_single, js = m["vm_step_s"], m["vm_70_s"], m["vm_single_s"], m["jsbsim"]
    tdir = out / "tables"
    tdir.mkdir(exist_ok=True)
    n_it = SpinModel(aircraft).iterations
    tabs = bench_tables(aircraft, tdir, n_it)
    table_ns_per_step = 4 * sum(tabs.values())  # 4 f per RK4 step, each table hot in cache

    res = {
        "machine": machine_info(),
        "aircraft": aircraft.name, "label": aircraft.label,
        "codegen": {"c_file_bytes": c_size, "generate_s": t_gen, "make_O3_s": t_build},
        "rk4_step_s": {"c_loop": c_step * 1e-9, "fast_c_loop": fast_step,
                       "fast_c_loop_changing_controls": m["fast_step_changing_controls_s"],
                       "casadi_vm_map1000": vm_step,
                       "casadi_single_python_call": vm_single,
                       "jsbsim_run_python": js["step_s"] if js else None},
        "sim_70s_s": {"c_rk4_dt0.01": c_70, "fast_c_rk4_dt0.01": fast_70, "casadi_vm_mapaccum7000": vm_70,
                      "jsbsim_c172x_default_dt": js["sim70_s"] if js else None},
        "jsbsim": js,
        "tables_ns_per_eval_c": tabs,
        "tables_ns_per_rk4_step": table_ns_per_step,
        "alpha_dot_iterations": n_it,
    }
    ratios = {"vm_over_c_step": vm_step / (c_step * 1e-9), "vm_over_c_70s": vm_70 / c_70,
              "c_over_fast_step": c_step * 1e-9 / fast_step}
    if js:
        ratios.update({"jsbsim_over_c_step": js["step_s"] / (c_step * 1e-9),
                       "jsbsim_over_c_70s": js["sim70_s"] / c_70,
                       "jsbsim_over_fast_step": js["step_s"] / fast_step})
    ratios["tables_share_of_c_step"] = table_ns_per_step / c_step
    res["ratios"] = ratios

    print(f"C file {c_size / 1e6:.1f} MB; generate {t_gen:.1f} s; make (-O3) {t_build:.1f} s")
    print(f"{'':34s}{'per step':>14s}{'70 s simulation':>18s}")
    print(f"{'generated C, C loop (dt 0.01)':34s}{c_step / 1e3:11.2f} us{c_70 * 1e3:15.2f} ms")
    print(f"{'fast C spin_rk4_fast, C loop':34s}{fast_step * 1e6:11.2f} us{fast_70 * 1e3:15.2f} ms"
          f"   C/fast = {ratios['c_over_fast_step']:.2f} per step")
    print(f"{'  the same, elevator changing':34s}{m['fast_step_changing_controls_s'] * 1e6:11.2f} us"
          f"{'':18s}   blocks rebuilt every step (worst case of the cache)")
    print(f"{'CasADi VM map(1000)/mapaccum':34s}{vm_step * 1e6:11.2f} us{vm_70 * 1e3:15.2f} ms"
          f"   VM/C = {ratios['vm_over_c_step']:.2f} per step, {ratios['vm_over_c_70s']:.2f} per 70 s")
    print(f"{'CasADi one Python call':34s}{vm_single * 1e6:11.2f} us")
    if js:
        print(f"{'JSBSim c172x run() dt ' + format(js['dt_s'], '.4g'):34s}{js['step_s'] * 1e6:11.2f} us"
              f"{js['sim70_s'] * 1e3:15.2f} ms   C/JSBSim = {1 / ratios['jsbsim_over_c_step']:.1f} per step, "
              f"{1 / ratios['jsbsim_over_c_70s']:.1f} per 70 s ({js['steps_70s']} JSBSim steps, 7000 C steps)")
    if js:
        print(f"JSBSim/fast = {ratios['jsbsim_over_fast_step']:.2f} per step (target >= 2)")
    print(f"fast vs CasADi C after 7000 steps: max |gap| / max(|x|, 1) = {m['fast_vs_c_70s_max_gap']:.2g}")
    print("one evaluation in C (ns): " + ", ".join(f"{k} {v:.0f}" for k, v in tabs.items()))
    print(f"tables per RK4 step (4 f, {n_it} alpha-dot iterations per f): {table_ns_per_step / 1e3:.1f} us "
          f"({100 * ratios['tables_share_of_c_step']:.0f}% of the C step)")
    fl = rk4_step_flops(SpinModel(aircraft))
    peak, mhz = scalar_peak_flops()
    res["arithmetic"] = {**fl, "scalar_peak_flops_per_s": peak, "cpu_mhz": mhz,
                         "achieved_flops_per_s": fl["rk4_flops"] / (c_step * 1e-9),
                         "fraction_of_scalar_peak": fl["rk4_flops"] / (c_step * 1e-9) / peak}
    print(f"arithmetic: about {fl['rk4_flops']:,} flops per RK4 step ({fl['f_flops']:,} per f); "
          f"{res['arithmetic']['achieved_flops_per_s'] / 1e9:.2f} GFLOP/s = "
          f"{100 * res['arithmetic']['fraction_of_scalar_peak']:.1f}% of the scalar peak "
          f"({peak / 1e9:.1f} GFLOP/s: {mhz or 2600:.0f} MHz x 2 FMA x 2); the step cannot be faster than "
          f"{fl['rk4_flops'] / peak * 1e6:.2f} us")
    from spin_ocp import codegen_fast

    ff = codegen_fast.step_flops(SpinModel(aircraft), m["fast_counts_7000"])
    res["arithmetic_fast"] = {**ff, "counts_7000_steps": m["fast_counts_7000"],
                              "achieved_flops_per_s": ff["flops_per_step"] / fast_step,
                              "fraction_of_scalar_peak": ff["flops_per_step"] / fast_step / peak,
                              "flops_ratio_casadi_over_fast": fl["rk4_flops"] / ff["flops_per_step"]}
    res["fast_vs_c_70s_max_gap"] = m["fast_vs_c_70s_max_gap"]
    fc = codegen_fast.step_flops(SpinModel(aircraft), m["fast_counts_changing_2000"])
    res["arithmetic_fast_changing_controls"] = fc
    print(f"fast step, elevator changing every step: {fc['flops_per_step']:,.0f} flops per step "
          f"({fc['blocks_per_step']:.1f} blocks rebuilt per step)")
    res["fast_vs_casadi_gap_70s"] = fast_gap_70s(ctx)
    print("fast vs CasADi spin_rk4 over 70 s (max gap / component range): starboard spin "
          f"{res['fast_vs_casadi_gap_70s']['starboard'][-1]:.2g}, port spin {res['fast_vs_casadi_gap_70s']['port'][-1]:.2g}")
    print(f"fast step arithmetic: {ff['flops_per_step']:,.0f} flops per RK4 step ({fl['rk4_flops'] / ff['flops_per_step']:.1f}x "
          f"fewer; {ff['blocks_per_step']:.4f} blocks rebuilt per step over 70 s); "
          f"{res['arithmetic_fast']['achieved_flops_per_s'] / 1e9:.2f} GFLOP/s = "
          f"{100 * res['arithmetic_fast']['fraction_of_scalar_peak']:.1f}% of the scalar peak; bound "
          f"{ff['flops_per_step'] / peak * 1e6:.2f} us")
    print(f"load average during the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    path = HERE / "results" / "codegen.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    from spin_ocp.results import write_json

    write_json(path, res)
    print(f"wrote {path}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
