"""Benchmark of the optimal spin recovery: median Ipopt solve time for N = 40 and N = 100.

    python bench/bench_recovery.py [--runs 3] [--N 40 100] [--limited-memory]

Each run builds the NLP and solves the shipped problem file (Table-1 spin, 10 000 ft) from the
standard-recovery guess (baselines and re-simulation excluded from the timing). Writes
``bench/results/recovery.json`` with the machine named. Never run as a timed test.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from machine import machine_info

ROOT = Path(__file__).resolve().parent.parent


def measure(Ns=(40, 100), runs=3, limited_memory=False, verbose=True, modes=(False,), resimulate_last=False):
    """Median Ipopt solve time of the shipped recovery problem for each N and compile mode (rows).

    ``modes``: compile settings (False = CasADi's virtual machine, True = compiled C from the
    cache of $SPIN_OCP_CACHE). The modes alternate within each repeat (VM, compiled, VM,
    compiled, ...), so a change of the machine's speed during the runs reaches every mode alike;
    each row also keeps its runs' solve times in order, so the ratio of the k-th runs can be read.
    A compiled row's first run pays the compile when the cache is cold (recorded in the cache
    entry and in ``solver``; the solve time never includes it). ``resimulate_last`` re-simulates
    the last run of each row (adaptive CVODES on the full model) and records whether it is trusted.
    """
    from spin_ocp.dynamics import SpinModel
    from spin_ocp.recovery import load_recovery_problem
    from spin_ocp.recovery.solve import solve_recovery

    base = load_recovery_problem(ROOT / "problems" / "recovery_min_altitude.toml")
    model = SpinModel(base.aircraft)
    Ns = list(Ns)  # read twice below
    configs = [(n, "exact", m) for n in Ns for m in modes] + \
        ([(Ns[0], "limited-memory", False)] if limited_memory else [])
    rec = {c: {"times": [], "walls": [], "iters": [], "lost": [], "kinds": [], "objs": [], "trusted": None,
               "mismatch": {}} for c in configs}
    for k in range(runs):
        for N, hess, mode in configs:
            if hess != "exact" and k > 0:  # the limited-memory row runs once
                continue
            r = rec[(N, hess, mode)]
            pr = base.with_options(N=N, hessian=hess, max_iter=3000, compile=mode)
            resim = resimulate_last and k == (runs - 1 if hess == "exact" else 0)
            t0 = time.perf_counter()
            res = solve_recovery(pr, model=model, progress=None, resimulate=resim, with_baselines=False)
            wall = time.perf_counter() - t0
            r["kinds"].append(res.solver_kind)
            r["objs"].append(res.stages[-1].objective)
            if resim:
                r["trusted"], r["mismatch"] = res.trusted, res.mismatch
            r["times"].append(res.solve_time_s)
            r["walls"].append(wall)
            r["iters"].append(res.iterations)
            r["lost"].append(res.altitude_lost_m)
            if verbose:
                print(f"N={N} {hess} {res.solver_kind}: {res.iterations} iterations, Ipopt {res.solve_time_s:.2f} s "
                      f"(wall incl. spin trim, guess, NLP build {wall:.2f} s), altitude lost "
                      f"{res.altitude_lost_m:.1f} m", flush=True)
    rows = []
    for (N, hess, mode), r in rec.items():
        rows.append({"N": N, "hessian": hess, "compile": mode, "solver": r["kinds"], "objective": r["objs"],
                     "trusted": r["trusted"], "resimulation_mismatch": r["mismatch"],
                     "runs": len(r["times"]), "median_solve_time_s": statistics.median(r["times"]),
                     "solve_times_s": r["times"], "median_wall_time_s": statistics.median(r["walls"]),
                     "wall_times_s": r["walls"], "iterations": r["iters"],
                     "median_time_per_iteration_s": statistics.median(t / max(i, 1) for t, i in
                                                                      zip(r["times"], r["iters"])),
                     "altitude_lost_m": r["lost"]})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--N", type=int, nargs="+", default=[40, 100])
    ap.add_argument("--limited-memory", action="store_true", help="also one limited-memory run at the first N")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results" / "recovery.json"))
    args = ap.parse_args(argv)

    from spin_ocp.results import write_json

    rows = measure(args.N, args.runs, args.limited_memory)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_json(out, {"benchmark": "optimal spin recovery, direct multiple shooting (RK4, 2 substeps)",
                     "problem": "problems/recovery_min_altitude.toml (Table-1 spin, SYNTHETIC tables)",
                     "machine": machine_info(), "results": rows,
                     "note": "Ipopt wall time of the homotopy stages; the machine is shared, see load average"})
    print(out)


if __name__ == "__main__":
    main()
