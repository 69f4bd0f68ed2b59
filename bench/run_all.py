"""All spin_ocp benchmarks side by side, in one run on this machine: medians and ratios.

    python bench/run_all.py [--quick] [--out bench/results/all.json]

Rows (see bench/README.md):

1. one RK4 step (dt 0.01): generated C in a C loop, the fast C step (``spin_rk4_fast``) in a C
   loop, CasADi VM (``map(1000)``, per step),
   JSBSim ``run()`` (c172x and the linear-aero twin tests/jsbsim_model) called from Python;
2. 70 s: ``run_manoeuvre`` of problems/hill_martin_manoeuvre.toml (trim, stall search,
   pre-stall and main simulation; the aircraft tables loaded once before), the bare main
   ``simulate`` call (CVODES), 7000 C / VM RK4 steps, and JSBSim flying 70 s;
3. steady-spin trim: Ipopt with exact Jacobians vs scipy least_squares finite differences;
4. recovery OCP: Ipopt solve time at N = 40 (and N = 100 unless --quick), on CasADi's virtual
   machine and from compiled, cached C (spin_ocp.compiled; first compile timed apart; at N = 100
   three runs of each, the two modes alternating, medians and each pair's ratio), with the
   rockit peer (the same OCP in rockit's MultipleShooting + Ipopt) and the CLI wall time of
   ``spin-ocp recover`` with a cold and a warm cache;
5. continuation: equilibria per second along the delta_r branch from the flat spin;
6. the README's 16-cell spin-mode atlas on 2 worker processes.

The compiled-code cache is a fresh temporary folder (SPIN_OCP_CACHE) for the run, so the first
compile is measured cold; --cache DIR keeps one.

Writes bench/results/all.json (medians, ratios, repeats, machine). Never part of pytest.
Default run about 17 minutes on 2 CPUs (11 of them the rockit peer; --no-rockit leaves about 6);
--quick about 2-3 minutes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
# BLAS threads as the spin-ocp command line sets them (importing it sets them, before numpy loads)
from spin_ocp.cli import BLAS_THREADS  # noqa: E402,F401

import bench_codegen  # noqa: E402
import bench_jsbsim_anchor  # noqa: E402
import bench_recovery  # noqa: E402
import bench_rockit  # noqa: E402
import bench_spin_trim  # noqa: E402
from machine import machine_info  # noqa: E402

JSBSIM_DT = 1 / 120  # c172x's default rate; both JSBSim models flown at it


def med(xs):
    return statistics.median(xs)


def log(msg):
    print(msg, file=sys.stderr, flush=True)


# --- 2: the 70 s manoeuvre ------------------------------------------------------------------------

def bench_manoeuvre(repeats):
    """Median wall time of run_manoeuvre and of its main 70 s simulate call (s), first run apart.

    The simulate call's own wall time is in the trajectory metadata (``summary['simulation']``).
    """
    from spin_ocp import load_aircraft
    from spin_ocp.manoeuvre import load_manoeuvre, run_manoeuvre

    problem = load_manoeuvre(ROOT / "problems" / "hill_martin_manoeuvre.toml")
    load_aircraft(problem.aircraft)  # the one-off table load, outside the timing
    walls, bare = [], []
    for _ in range(repeats + 1):  # the first run (CasADi function construction warm-up) apart
        t0 = time.perf_counter()
        _, summary = run_manoeuvre(problem)
        walls.append(time.perf_counter() - t0)
        bare.append(summary["simulation"]["wall_time_s"])
    return {"run_manoeuvre_s": med(walls[1:]), "run_manoeuvre_runs_s": walls[1:], "first_run_s": walls[0],
            "simulate_s": med(bare[1:]), "simulate_runs_s": bare[1:], "repeats": repeats,
            "t_final_s": problem.t_final}


# --- 5: continuation ------------------------------------------------------------------------------

def bench_continuation(repeats, compile=False):
    """Points per second of continue_spin in dr from the flat spin (de = dr = -25 deg) to dr = 0;
    ``compile``: the spin trim's solver, residual and Jacobian from compiled C (spin_ocp.compiled)."""
    import numpy as np

    from spin_ocp import load_aircraft
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.spin.continuation import continue_spin
    from spin_ocp.spin.modes import ModeFinder, find_spin_modes
    from spin_ocp.units import ft2m

    model = SpinModel(load_aircraft("wamira_like"))
    u = np.radians([-25.0, -25.0, 0.0, 0.0])
    h = ft2m(10000.0)
    finder = ModeFinder(model, compile=compile)
    t0 = time.perf_counter()
    modes = find_spin_modes(model, u, h, finder=finder)
    t_modes = time.perf_counter() - t0
    flat = max(modes, key=lambda m: m.alpha)
    continue_spin(model, u, h, flat.z, "dr", 0.0, finder=finder)  # warm-up
    walls, npts, reason = [], [], ""
    for _ in range(repeats):
        t0 = time.perf_counter()
        br = continue_spin(model, u, h, flat.z, "dr", 0.0, finder=finder)
        walls.append(time.perf_counter() - t0)
        npts.append(len(br.mu))
        reason = br.stop_reason
    rates = [n / w for n, w in zip(npts, walls)]
    return {"points_per_s": med(rates), "rates": rates, "wall_s": med(walls), "points": npts[-1],
            "repeats": repeats, "start_alpha_deg": float(np.degrees(flat.alpha)), "start_stable": bool(flat.stable),
            "dr_end_deg": float(np.degrees(br.mu[-1])), "stop_reason": reason, "find_spin_modes_s": t_modes}


# --- 4: the CLI, cold and warm cache, and the compile -------------------------------------------

def bench_cli_recover(out_root):
    """Wall time of ``spin-ocp recover problems/recovery_min_altitude.toml`` (a new process each):
    cold compiled cache (the run compiles), warm cache, and --no-compile. Seconds."""
    import subprocess

    from spin_ocp.compile_cache import clear

    problem = str(ROOT / "problems" / "recovery_min_altitude.toml")
    out = {}
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("SPIN_OCP_COMPILE", None)
    clear()  # the run's own cache (SPIN_OCP_CACHE), never the user's
    for label, extra in (("cold_cache_s", []), ("warm_cache_s", []), ("no_compile_s", ["--no-compile"])):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "spin_ocp", "recover", problem, "--out",
                            str(Path(out_root) / label), "--force"] + extra, env=env, capture_output=True, text=True)
        out[label] = time.perf_counter() - t0
        if r.returncode != 0:
            raise RuntimeError(f"spin-ocp recover failed ({label}): {r.stderr[-2000:]}")
        out[label.replace("_s", "_summary")] = r.stdout.strip().splitlines()[-2] if r.stdout.strip() else ""
    return out


def compile_record(name):
    """The newest cache entry of ``name`` (its compile time, CPU, sizes), or {}."""
    from spin_ocp.compile_cache import list_entries

    es = [e for e in list_entries() if e.get("name") == name]
    return es[0] if es else {}


# --- 6: atlas -------------------------------------------------------------------------------------

def bench_atlas(workers=2, compile=None):
    """Wall time of the README's 16-cell atlas (de -25 -12.5 0 23 x dr -25 -20 -15 0, 10 000 ft);
    ``compile=True``: the mode finder from compiled C (the continuation row compiled it already)."""
    from spin_ocp.spin.atlas import spin_atlas
    from spin_ocp.units import ft2m

    t0 = time.perf_counter()
    at = spin_atlas("wamira_like", [-25, -12.5, 0, 23], [-25, -20, -15, 0], 0.0, ft2m(10000.0),
                    workers=workers, progress=None, compile=compile)
    return {"wall_s": time.perf_counter() - t0, "cells": len(at.cells), "workers": workers,
            "modes": sum(len(c["modes"]) for c in at.cells)}


# --- table ----------------------------------------------------------------------------------------

def fmt_t(s):
    if s is None:
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.2f} us"
    if s < 1:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, recovery at N = 40 only (~2 min)")
    ap.add_argument("--out", default=str(HERE / "results" / "all.json"))
    ap.add_argument("--cache", default=None, help="compiled-code cache folder (default: a fresh temporary one)")
    ap.add_argument("--no-rockit", action="store_true", help="skip the rockit peer (minutes at N = 100)")
    ap.add_argument("--no-cli", action="store_true", help="skip the CLI cold/warm wall times")
    args = ap.parse_args(argv)
    q = args.quick
    import tempfile

    scratch = tempfile.TemporaryDirectory(prefix="spin_ocp_bench_")
    os.environ["SPIN_OCP_CACHE"] = args.cache or str(Path(scratch.name) / "cache")
    os.environ.pop("SPIN_OCP_COMPILE", None)
    R = {"steps": 5 if q else 7, "jsbsim": 3 if q else 7, "manoeuvre": 3 if q else 5, "trim_starts": 20 if q else 50,
         "recovery_runs": {40: 1} if q else {40: 1, 100: 3}, "continuation": 3 if q else 5}
    machine = machine_info()
    machine["load_average_before"] = list(os.getloadavg())
    wall0 = time.perf_counter()
    log(f"machine: {machine['cpu_model']}, {machine['cpu_count']} CPUs, load {machine['load_average_before']}")

    log("[1] generating and compiling the C model (one-off, not timed in the table) ...")
    ctx = bench_codegen.prepare("wamira_like")
    log(f"    generate {ctx['generate_s']:.1f} s, make -O3 {ctx['make_O3_s']:.1f} s; timing C / VM steps ...")
    st = bench_codegen.measure_steps(ctx, repeats=R["steps"], with_jsbsim=False)
    if ctx["tmp"] is not None:
        ctx["tmp"].cleanup()
    log("    JSBSim ...")
    js = {m: bench_jsbsim_anchor.jsbsim_step_time(m, dt=JSBSIM_DT, repeats=R["jsbsim"])
          for m in ("c172x", "spin_linear")}
    log("[2] manoeuvre ...")
    man = bench_manoeuvre(R["manoeuvre"])
    log("[3] spin trim ...")
    trim_summary, trim_ratio, _ = bench_spin_trim.measure(R["trim_starts"])
    log("[4] recovery OCP (virtual machine and compiled C) ...")
    N_big = max(R["recovery_runs"])
    cli = None
    if not args.no_cli and not q:  # first: its cold run compiles the N = 100 NLP into the run's cache
        log("    CLI spin-ocp recover: cold cache (compiles), warm cache, --no-compile ...")
        cli = bench_cli_recover(Path(scratch.name) / "cli")
        log(f"    CLI: {cli}")
    rec = []
    for n, runs in R["recovery_runs"].items():
        modes = (False, True) if (n == N_big or q) else (False,)
        rec += bench_recovery.measure([n], runs, verbose=True, modes=modes, resimulate_last=True)
    rec_compile = compile_record("spin_recovery")
    peer = None
    if not args.no_rockit:
        log(f"    rockit peer, N = {N_big} ...")
        from spin_ocp.recovery import load_recovery_problem

        peer = bench_rockit.solve_rockit(load_recovery_problem(ROOT / "problems" / "recovery_min_altitude.toml")
                                         .with_options(N=N_big))
        log(f"    rockit: {peer}")
    log("[5] continuation ...")
    cont = bench_continuation(R["continuation"])
    cont_c = bench_continuation(R["continuation"], compile=True)
    log("[6] atlas, 16 cells on 2 workers ...")
    atlas = bench_atlas(2)
    atlas_c = bench_atlas(2, compile=True)
    machine["load_average_after"] = list(os.getloadavg())
    total = time.perf_counter() - wall0

    c, vm = st["c_step_s"], st["vm_step_s"]
    jc, jl = js["c172x"], js["spin_linear"]
    ip, sp = trim_summary["ipopt"], trim_summary["scipy_least_squares_fd"]
    ref70 = jc["flight"]
    rows = [  # (section, what, median, unit-kind, repeats, ratio, ratio meaning)
        ("1", "generated C RK4 step (C loop)", c, "t", R["steps"], 1.0, "/ C step"),
        ("1", "fast C RK4 step spin_rk4_fast (C loop)", st["fast_step_s"], "t", R["steps"], st["fast_step_s"] / c,
         "/ C step"),
        ("1", "  JSBSim c172x step / fast C step", jc["step"] / st["fast_step_s"], "x", R["steps"],
         jc["step"] / st["fast_step_s"], "target >= 2"),
        ("1", "CasADi VM RK4 step (map(1000), per step)", vm, "t", R["steps"], vm / c, "/ C step"),
        ("1", "CasADi VM RK4 step (one Python call)", st["vm_single_s"], "t", 200, st["vm_single_s"] / c, "/ C step"),
        ("1", "JSBSim c172x run() step (dt 1/120)", jc["step"], "t", R["jsbsim"], jc["step"] / c, "/ C step"),
        ("1", "JSBSim spin_linear run() step (dt 1/120)", jl["step"], "t", R["jsbsim"], jl["step"] / c, "/ C step"),
        ("2", "run_manoeuvre, Hill & Martin 70 s", man["run_manoeuvre_s"], "t", R["manoeuvre"],
         man["run_manoeuvre_s"] / ref70, "/ JSBSim c172x 70 s"),
        ("2", "bare simulate (CVODES) main 70 s call", man["simulate_s"], "t", R["manoeuvre"],
         man["simulate_s"] / ref70, "/ JSBSim c172x 70 s"),
        ("2", "generated C RK4, 7000 steps", st["c_70_s"], "t", R["steps"], st["c_70_s"] / ref70, "/ JSBSim c172x 70 s"),
        ("2", "fast C RK4, 7000 steps", st["fast_70_s"], "t", R["steps"], st["fast_70_s"] / ref70,
         "/ JSBSim c172x 70 s"),
        ("2", "CasADi VM mapaccum(7000)", st["vm_70_s"], "t", 3, st["vm_70_s"] / ref70, "/ JSBSim c172x 70 s"),
        ("2", "JSBSim c172x flying 70 s (8400 run())", ref70, "t", R["jsbsim"], 1.0, "/ JSBSim c172x 70 s"),
        ("2", "JSBSim spin_linear flying 70 s (8400 run())", jl["flight"], "t", R["jsbsim"], jl["flight"] / ref70,
         "/ JSBSim c172x 70 s"),
        ("3", f"spin trim Ipopt, L-BFGS Hessian (success {ip['success_rate']:.0%})", ip["median_time_s"], "t",
         ip["n"], 1.0, "/ Ipopt trim"),
        ("3", f"spin trim scipy least_squares FD (success {sp['success_rate']:.0%})", sp["median_time_s"], "t",
         sp["n"], trim_ratio, "/ Ipopt trim"),
    ]
    if "ipopt_compiled" in trim_summary:
        ic, ie = trim_summary["ipopt_compiled"], trim_summary["ipopt_exact_hessian_compiled"]
        rows.append(("3", f"spin trim Ipopt, exact Hessian (mode finder), compiled C (success {ie['success_rate']:.0%})",
                     ie["median_time_s"], "t", ie["n"], ie["median_time_s"] / ip["median_time_s"], "/ Ipopt trim"))
        rows.append(("3", f"spin trim Ipopt, L-BFGS Hessian, compiled C (success {ic['success_rate']:.0%})",
                     ic["median_time_s"], "t", ic["n"], ic["median_time_s"] / ip["median_time_s"], "/ Ipopt trim"))
        rows.append(("3", "  scipy FD / compiled Ipopt trim", sp["median_time_s"] / ic["median_time_s"], "x",
                     ic["n"], sp["median_time_s"] / ic["median_time_s"], "target >= 5"))
    vm_rows = {r["N"]: r for r in rec if r["compile"] is False}
    for r in rec:
        ref = vm_rows[r["N"]]["median_solve_time_s"]
        kind = "compiled C" if r["compile"] else "virtual machine"
        rows.append(("4", f"recovery N={r['N']} {kind} ({statistics.median(r['iterations']):.0f} it, "
                          f"{statistics.median(r['altitude_lost_m']):.1f} m, trusted {r['trusted']})",
                     r["median_solve_time_s"], "t", r["runs"], r["median_solve_time_s"] / ref, f"/ VM N={r['N']}"))
    if rec_compile:
        rows.append(("4", f"  first compile of the recovery NLP ({rec_compile['c_bytes'] / 1e6:.0f} MB C, "
                          f"{' '.join(rec_compile['flags'])}, {rec_compile['compile_cpu_s']:.0f} s CPU)",
                     rec_compile["compile_time_s"], "t", 1, rec_compile["compile_time_s"] / 60.0, "/ 60 s target"))
        if rec_compile.get("codegen_time_s") is not None:
            first = rec_compile["compile_time_s"] + rec_compile["codegen_time_s"]
            rows.append(("4", f"  the same with hashing and generating the C ({rec_compile['codegen_time_s']:.1f} s)",
                         first, "t", 1, first / 60.0, "/ 60 s target"))
    if peer is not None:
        ref = vm_rows[N_big]["median_solve_time_s"]
        rows.append(("4", f"rockit peer N={peer['N']} ({peer['iterations']} it, {peer['status'][:18]}, "
                          f"{peer['altitude_lost_m']:.1f} m)", peer["solve_time_s"], "t", 1,
                     peer["solve_time_s"] / ref, f"/ VM N={N_big}"))
    if cli is not None:
        for k in ("cold_cache_s", "warm_cache_s", "no_compile_s"):
            rows.append(("4", f"CLI spin-ocp recover (N=100), {k[:-2].replace('_', ' ')}", cli[k], "t", 1,
                         cli[k] / cli["no_compile_s"], "/ --no-compile"))
    per_pt = cont["wall_s"] / cont["points"]
    rows.append(("5", f"continuation dr branch ({cont['points']} pts), points/s", cont["points_per_s"], "rate",
                 cont["repeats"], per_pt / ip["median_time_s"], "s/pt / Ipopt trim"))
    rows.append(("5", f"continuation, compiled C ({cont_c['points']} pts), points/s", cont_c["points_per_s"], "rate",
                 cont_c["repeats"], cont_c["points_per_s"] / cont["points_per_s"], "x VM continuation"))
    rows.append(("6", f"atlas {atlas['cells']} cells, {atlas['workers']} workers ({atlas['modes']} modes)",
                 atlas["wall_s"], "t", 1, atlas["wall_s"] / 10.0, "/ 10 s target"))
    rows.append(("6", f"atlas, compiled C mode finder ({atlas_c['modes']} modes)",
                 atlas_c["wall_s"], "t", 1, atlas_c["wall_s"] / 10.0, "/ 10 s target"))

    lines = [f"{'#':2s} {'benchmark':64s} {'median':>11s} {'reps':>5s} {'ratio':>9s}  ratio of",
             "-" * 114]
    for sec, what, value, kind, n, ratio, meaning in rows:
        v = f"{value:.1f} /s" if kind == "rate" else (f"{value:.2f} x" if kind == "x" else fmt_t(value))
        lines.append(f"{sec:2s} {what:64s} {v:>11s} {n:>5d} {ratio:>9.3g}  {meaning}")
    lines.append("-" * 114)
    lines.append(f"{machine['cpu_model']}, {machine['cpu_count']} CPUs, {machine['platform']}; Python "
                 f"{machine['python']}, casadi {machine['casadi']}, jsbsim {machine['jsbsim']}")
    la, lb = machine["load_average_before"], machine["load_average_after"]
    lines.append(f"load average (1/5/15 min) before {la[0]:.2f}/{la[1]:.2f}/{la[2]:.2f}, after "
                 f"{lb[0]:.2f}/{lb[1]:.2f}/{lb[2]:.2f}; {'--quick' if q else 'default'} run took {total:.0f} s "
                 f"(C compile {ctx['make_O3_s']:.0f} s)")
    table = "\n".join(lines)
    print(table)

    from spin_ocp.results import write_json

    data = {
        "what": "spin_ocp benchmarks side by side, one run; SYNTHETIC Wamira-like tables",
        "mode": "quick" if q else "default", "total_wall_s": total, "machine": machine, "repeats": R,
        "medians": {
            "rk4_step_s": {"c_loop": c, "fast_c_loop": st["fast_step_s"], "casadi_vm_map1000": vm, "casadi_vm_single_call": st["vm_single_s"],
                           "jsbsim_c172x_run": jc["step"], "jsbsim_spin_linear_run": jl["step"]},
            "sim_70s_s": {"run_manoeuvre": man["run_manoeuvre_s"], "simulate_cvodes": man["simulate_s"],
                          "c_rk4_7000": st["c_70_s"], "fast_c_rk4_7000": st["fast_70_s"],
                          "casadi_vm_mapaccum7000": st["vm_70_s"],
                          "jsbsim_c172x": jc["flight"], "jsbsim_spin_linear": jl["flight"]},
            "spin_trim_s": {"ipopt": ip["median_time_s"], "scipy_least_squares_fd": sp["median_time_s"]},
            "recovery_solve_s": {f"{r['N']}_{'compiled' if r['compile'] else 'vm'}": r["median_solve_time_s"]
                                 for r in rec},
            "recovery_first_compile_s": rec_compile.get("compile_time_s"),
            "rockit_solve_s": peer["solve_time_s"] if peer else None,
            "cli_recover_s": cli,
            "continuation_points_per_s": cont["points_per_s"],
            "continuation_compiled_points_per_s": cont_c["points_per_s"],
            "atlas_16_cells_2_workers_s": atlas["wall_s"], "atlas_compiled_16_cells_2_workers_s": atlas_c["wall_s"],
        },
        "ratios": {
            "vm_over_c_step": vm / c, "jsbsim_c172x_over_c_step": jc["step"] / c,
            "c_over_fast_c_step": c / st["fast_step_s"], "jsbsim_c172x_over_fast_c_step": jc["step"] / st["fast_step_s"],
            "fast_vs_c_70s_max_gap": st["fast_vs_c_70s_max_gap"],
            "jsbsim_spin_linear_over_c_step": jl["step"] / c, "vm_over_c_70s": st["vm_70_s"] / st["c_70_s"],
            "run_manoeuvre_over_jsbsim_c172x_70s": man["run_manoeuvre_s"] / ref70,
            "simulate_over_jsbsim_c172x_70s": man["simulate_s"] / ref70,
            "run_manoeuvre_over_jsbsim_spin_linear_70s": man["run_manoeuvre_s"] / jl["flight"],
            "simulate_over_jsbsim_spin_linear_70s": man["simulate_s"] / jl["flight"],
            "c_rk4_70s_over_jsbsim_c172x_70s": st["c_70_s"] / ref70,
            "scipy_fd_over_ipopt_trim": trim_ratio,
            **{f"recovery_N{n}_vm_over_compiled": vm_rows[n]["median_solve_time_s"] / r["median_solve_time_s"]
               for r in rec if r["compile"] for n in [r["N"]]},
            # the ratio of each pair of runs (VM run k and compiled run k ran one after the other)
            **{f"recovery_N{n}_vm_over_compiled_per_run": [a / b for a, b in zip(vm_rows[n]["solve_times_s"],
                                                                                    r["solve_times_s"])]
               for r in rec if r["compile"] for n in [r["N"]]},
            **({"rockit_over_compiled_recovery": peer["solve_time_s"] / next(
                r["median_solve_time_s"] for r in rec if r["compile"] and r["N"] == N_big)} if peer else {}),
            "continuation_time_per_point_over_ipopt_trim": per_pt / ip["median_time_s"],
        },
        "details": {"codegen": {k: ctx[k] for k in ("c_file_bytes", "generate_s", "make_O3_s")},
                    "jsbsim": js, "manoeuvre": man, "spin_trim": trim_summary, "recovery": rec,
                    "recovery_compile": rec_compile, "rockit": peer, "cli_recover": cli,
                    "continuation": cont, "continuation_compiled": cont_c, "atlas": atlas, "atlas_compiled": atlas_c},
        "table": table,
    }
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, data)
    print(f"wrote {out}")
    scratch.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
