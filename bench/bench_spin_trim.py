"""Benchmark: steady-spin trim, Ipopt with CasADi's exact Jacobian (a single trim's limited-memory
Hessian; also the mode finder's exact Hessian, compiled) vs scipy least_squares with finite differences, on the same 6x6 spin residual (``spin_residual_function``, evaluated in numpy
through the CasADi Function), from the same random starts, in one run.

    python bench/bench_spin_trim.py [--starts 50] [--out bench/results/spin_trim.json]

SYNTHETIC Wamira-like tables. Success = scaled residual <= 1e-9 (Ipopt is followed by the same
Newton polish the library uses; least_squares gets no polish but tight tolerances) and a point
inside the physical box with the requested sign of Omega. Writes medians, success rates, the
ratio and the machine.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from pathlib import Path

from machine import machine_info

import numpy as np
from scipy.optimize import least_squares

from spin_ocp import load_aircraft
from spin_ocp.dynamics import SpinModel
from spin_ocp.results import write_json
from spin_ocp.spin.trim import RESIDUAL_TOL, SpinTrimmer
from spin_ocp.units import ft2m


def starts(n, b, seed=7):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        al = math.radians(rng.uniform(40, 60))
        V = rng.uniform(35, 60)
        om = rng.uniform(0.2, 0.45)
        out.append(np.array([V, al, math.radians(rng.uniform(-10, 0)), 2 * V * om / b,
                             al - math.pi / 2 + math.radians(rng.uniform(-5, 5)), math.radians(rng.uniform(-10, 5))]))
    return out


def measure(n_starts=50, seed=7, compiled=True):
    """Ipopt (exact Jacobian, the single trim's limited-memory Hessian; virtual machine, and
    compiled C when ``compiled``, also with the mode finder's exact Hessian) vs scipy
    least_squares FD from the same ``n_starts`` random starts.

    Returns ``(summary, ratio, rows)``: per solver median time, median time of the successful
    solves, success rate and n; ratio = median scipy time / median Ipopt time; rows per start.
    """
    ac = load_aircraft("wamira_like")
    model = SpinModel(ac)
    tr = SpinTrimmer(model, compile=False)
    trc = SpinTrimmer(model, compile=True) if compiled else None  # compiles once into $SPIN_OCP_CACHE
    tre = SpinTrimmer(model, compile=True, hessian="exact") if compiled else None
    u = np.array([math.radians(-25), math.radians(-25), 0.0, 0.0])
    h = ft2m(10000.0)
    lo, hi = tr.bounds(1.0)
    res_fun = tr.residual

    def fun(z):
        return np.asarray(res_fun(z, u, h), float).ravel()

    S = starts(n_starts, ac.geometry.b_m, seed)
    tr.solve(u, h, S[0])  # warm-up (JIT-free, but first-call allocations)
    fun(S[0])
    rows = {"ipopt": [], "scipy_least_squares_fd": []}
    if trc is not None:
        rows["ipopt_compiled"], rows["ipopt_exact_hessian_compiled"] = [], []
        trc.solve(u, h, S[0])
        tre.solve(u, h, S[0])
    for z0 in S:
        for name, t in (("ipopt", tr), ("ipopt_compiled", trc), ("ipopt_exact_hessian_compiled", tre)):
            if t is None:
                continue
            z, r, it, dt, status, inside = t.solve(u, h, z0)
            rows[name].append({"time_s": dt, "ok": bool(r <= RESIDUAL_TOL and inside), "residual": r,
                               "iterations": it, "alpha_deg": math.degrees(z[1])})
        t0 = time.perf_counter()
        sol = least_squares(fun, np.clip(z0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), jac="2-point",
                            xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
        dt = time.perf_counter() - t0
        r = float(np.linalg.norm(sol.fun))
        rows["scipy_least_squares_fd"].append({"time_s": dt, "ok": bool(r <= RESIDUAL_TOL), "residual": r,
                                               "nfev": int(sol.nfev), "alpha_deg": math.degrees(sol.x[1])})
    summary = {}
    for k, v in rows.items():
        t = np.array([x["time_s"] for x in v])
        ok = np.array([x["ok"] for x in v])
        summary[k] = {"median_time_s": float(np.median(t)), "median_time_successful_s":
                      float(np.median(t[ok])) if ok.any() else None, "success_rate": float(ok.mean()), "n": len(v)}
    ratio = summary["scipy_least_squares_fd"]["median_time_s"] / summary["ipopt"]["median_time_s"]
    return summary, ratio, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=50)
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "spin_trim.json"))
    args = ap.parse_args(argv)
    summary, ratio, rows = measure(args.starts)
    data = {"what": "steady spin trim de = dr = -25 deg, da = 0, 10000 ft; 6x6 scaled residual; same starts",
            "data": "SYNTHETIC Wamira-like tables (strip-theory model), not Wamira wind-tunnel data",
            "starts_box": "alpha 40-60 deg, V 35-60 m/s, Omega* 0.2-0.45, beta -10-0 deg, theta alpha-90+-5 deg, "
                          "phi -10-5 deg",
            "machine": machine_info(),
            "summary": summary, "median_time_ratio_scipy_over_ipopt": ratio, "runs": rows}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_json(args.out, data)
    for k, s in summary.items():
        print(f"{k:24s} median {s['median_time_s'] * 1e3:8.2f} ms   success {s['success_rate']:.0%}")
    print(f"ratio (scipy FD / Ipopt), median time: {ratio:.1f}x   [{platform.platform()}, "
          f"{os.cpu_count()} CPUs]  -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
