"""Peer: the same optimal spin recovery written in rockit (MultipleShooting + Ipopt).

    python bench/bench_rockit.py [--N 100]

The same problem file, dynamics Function (the NLP model of ``spin_ocp.recovery.transcription``:
``SpinModel.f`` with the alpha-dot loop cut to 2 iterations), N intervals of RK4 with 2 substeps,
controls as states driven by piecewise-constant rates, free final time, the same bounds (state
box, control travel and rate limits, -3 <= nz <= 6 g, alpha, beta, V), hard terminal conditions,
the same objective (altitude lost in 100 m + time weight x T + control-rate regulariser) and the
same initial guess (the standard recovery resampled on the grid). rockit builds its own NLP and
scaling; Ipopt gets the same tolerances and an exact Hessian on the virtual machine.

Returns / prints the Ipopt time, iterations, status and altitude lost; used by run_all.py.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def solve_rockit(problem, model=None):
    """Solve ``problem`` with rockit; dict of solve time, iterations, status, altitude lost, T."""
    import casadi as ca
    from rockit import FreeTime, MultipleShooting, Ocp

    from spin_ocp.dynamics import IX, SpinModel
    from spin_ocp.recovery import baselines as bl
    from spin_ocp.recovery.solve import guess_from_baseline
    from spin_ocp.recovery.transcription import (ALT_SCALE, C_SCALE, X_SCALE, build_nlp, nlp_model)
    from spin_ocp.units import G0

    full = model or SpinModel(problem.aircraft)
    spin = bl.initial_spin_state(full, problem.initial)
    std = bl.standard_recovery(full, problem, spin)
    inner = nlp_model(problem)
    ours = build_nlp(problem.with_options(compile=False), spin.x, spin.u, inner)  # for N and its guess
    X, C, R, T0 = guess_from_baseline(ours, std, problem)
    N, M = ours.N, problem.options.substeps
    lim, rl = problem.control_limits(), problem.control_rate_limits()
    n_min, n_max, v_max = problem.envelope()
    pl, tc = problem.path, problem.terminal

    ocp = Ocp(T=FreeTime(T0))
    x = ocp.state(13, scale=X_SCALE.reshape(-1, 1))
    c = ocp.state(4, scale=C_SCALE.reshape(-1, 1))
    r = ocp.control(4)
    z = ocp.variable(scale=1000.0)
    ocp.set_der(x, inner.f(x, c))
    ocp.set_der(c, r)
    h0 = float(spin.x[IX["altitude"]])
    ocp.subject_to(ocp.at_t0(x) == spin.x)
    ocp.subject_to(ocp.at_t0(c) == spin.u)
    # path: state box, controls, rates, load factor, altitude epigraph
    ocp.subject_to(10.0 <= (x[0] <= v_max))
    ocp.subject_to(pl.alpha_min <= (x[1] <= pl.alpha_max))
    ocp.subject_to(-pl.beta_max <= (x[2] <= pl.beta_max))
    ocp.subject_to(-10.0 <= (x[3:6] <= 10.0))
    for j, n in enumerate(("de", "dr", "da")):
        ocp.subject_to(lim[n][0] <= (c[j] <= lim[n][1]))
        ocp.subject_to(-rl[n] <= (r[j] <= rl[n]))
    ocp.subject_to(r[3] == 0.0)  # thrust fixed
    nz = -inner.forces_moments(x, c)[0][2] / (problem.aircraft.mass.mass_kg * G0)
    ocp.subject_to(n_min <= (nz <= n_max), include_first=False)
    ocp.subject_to(x[IX["altitude"]] >= z)
    # terminal: recovered
    xN, cN = ocp.at_tf(x), ocp.at_tf(c)
    ocp.subject_to(xN[1] <= tc.alpha_max)
    ocp.subject_to(-tc.rate_tol <= (xN[3:6] <= tc.rate_tol))
    ocp.subject_to(inner.f(xN, cN)[IX["altitude"]] - xN[0] * np.sin(tc.gamma_min) >= 0)
    ocp.subject_to(problem.T_min_s <= (ocp.T <= problem.T_max_s))
    rate_ref = np.array([rl["de"], rl["dr"], rl["da"], 1.0])
    ocp.add_objective((h0 - z) / ALT_SCALE + problem.time_weight * ocp.T)
    ocp.add_objective(problem.control_rate_weight * ocp.integral(ca.sumsqr(r / rate_ref)))
    ocp.method(MultipleShooting(N=N, M=M, intg="rk"))
    opt = problem.options
    ocp.solver("ipopt", {"ipopt.max_iter": opt.max_iter, "ipopt.tol": opt.tol, "ipopt.print_level": 0,
                         "ipopt.sb": "yes", "print_time": False, "ipopt.mu_strategy": "adaptive",
                         "ipopt.constr_viol_tol": 1e-7, "ipopt.acceptable_tol": 1e-4,
                         "ipopt.acceptable_iter": 10, "ipopt.nlp_scaling_method": "gradient-based",
                         "error_on_fail": False})
    ocp.set_initial(x, X.T)  # the same guess, sampled on the grid
    ocp.set_initial(c, C.T)
    ocp.set_initial(r, np.vstack([R, R[-1:]]).T)
    ocp.set_initial(z, float(X[:, IX["altitude"]].min()))
    ocp.set_initial(ocp.T, T0)
    t0 = time.perf_counter()
    sol = ocp.solve()
    dt = time.perf_counter() - t0
    st = sol.stats
    _, xs = sol.sample(x, grid="control")
    return {"solve_time_s": dt, "iterations": int(st.get("iter_count", 0)), "status": str(st["return_status"]),
            "altitude_lost_m": float(h0 - np.min(xs[:, IX["altitude"]])), "T_s": float(sol.value(ocp.T)),
            "N": N, "substeps": M}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--N", type=int, default=100)
    args = ap.parse_args(argv)
    from spin_ocp.recovery import load_recovery_problem

    pr = load_recovery_problem(ROOT / "problems" / "recovery_min_altitude.toml").with_options(N=args.N)
    print(solve_rockit(pr))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
