"""``spin-ocp robust-recovery PROBLEM.toml --out DIR``: one recovery schedule for several perturbed
table sets ([robust] of the problem file), validated on fresh draws against the nominal optimum and
the standard recovery."""

from __future__ import annotations

from .common import add_pool_args, pool

OUTPUTS = ("robust.json", "schedule_nominal.csv", "schedule_robust.csv", "validation.csv", "robust_validation.png")


def add_parser(subparsers):
    p = subparsers.add_parser("robust-recovery", help="spin recovery robust to table uncertainty, with validation")
    p.add_argument("problem", metavar="PROBLEM", help="recovery problem file with a [robust] section, "
                   "e.g. problems/recovery_robust.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--draws", type=int, default=200, help="fresh table draws re-simulated for the validation")
    p.add_argument("--validation-seed", dest="validation_seed", type=int, default=None,
                   help="seed of the validation draws (default: [robust] seed + 1)")
    add_pool_args(p)
    p.set_defaults(func=cmd_robust_recovery)
    return p


def cmd_robust_recovery(args):
    import dataclasses
    from pathlib import Path

    import numpy as np

    from ..dynamics import BETA_BOUND, CONTROL_NAMES
    from ..errors import ProblemFileError
    from ..plots.robust import plot_robust_validation
    from ..recovery.problem import load_recovery_problem
    from ..recovery.robust import ScenarioFactory, draw_scenarios, solve_robust, validate_schedules
    from ..recovery.solve import solve_recovery
    from ..results import output_dir, write_csv, write_json
    from .. import validation as check
    from ..units import DEG

    check.integer("--draws", args.draws, 1)
    check.integer("--workers", args.workers, 0)
    problem = load_recovery_problem(args.problem)
    if problem.robust is None:
        raise ProblemFileError(f"{args.problem}: no [robust] section; add e.g. [robust] scenarios = 4, "
                               "objective = \"worst\" (see problems/recovery_robust.toml)")
    out = output_dir(args.out, OUTPUTS, args.force)
    rob = problem.robust
    nominal = solve_recovery(dataclasses.replace(problem, robust=None), resimulate=False, with_baselines=False,
                             progress=lambda s: print(s, flush=True))
    factory = ScenarioFactory(problem, rob.uncertainty_model, rob.sigma_scale)
    scenarios, skipped = draw_scenarios(factory, rob.scenarios, rob.seed)
    robust = solve_robust(problem, nominal.t, nominal.u, nominal.T, scenarios, skipped,
                          progress=lambda s: print(s, flush=True))
    schedules = {"nominal_optimum": (nominal.t.tolist(), nominal.u.tolist()),
                 "robust_optimum": (robust.t.tolist(), robust.u.tolist()), "standard": "standard"}
    seed = rob.seed + 1 if args.validation_seed is None else args.validation_seed
    executor, closer, where = pool(args)
    print(f"validation: {args.draws} fresh draws on {where}", flush=True)
    try:
        val = validate_schedules(str(Path(args.problem).resolve()), schedules, args.draws, seed, executor,
                                 say=lambda s: print(s, flush=True))
    finally:
        if closer:
            closer()
    stats = val["stats"]
    for name, st in stats.items():
        print(f"{name}: recovered {st['recovered']}/{st['draws']} (departed {st['departed']}), altitude lost median "
              f"{_metres(st['altitude_lost_median_all_m'])}, 95th percentile {_metres(st['altitude_lost_p95_all_m'])}")
    acc = {"robust_p95_below_nominal_p95": stats["robust_optimum"]["altitude_lost_p95_all_m"]
           < stats["nominal_optimum"]["altitude_lost_p95_all_m"],
           "robust_recovers_at_least_as_often_as_standard": stats["robust_optimum"]["recovered"]
           >= stats["standard"]["recovered"]}
    print(f"robust 95th percentile below the nominal optimum's: {acc['robust_p95_below_nominal_p95']}; "
          f"recovers at least as often as the standard recovery: {acc['robust_recovers_at_least_as_often_as_standard']}")
    write_json(out / "robust.json", {
        "problem": problem.name, "aircraft": problem.aircraft.label,
        "robust": dataclasses.asdict(rob), "terminal": problem.describe()["terminal"],
        "nominal_optimum": {"altitude_lost_m": nominal.altitude_lost_m, "T_s": nominal.T,
                            "ipopt_status": nominal.ipopt_status},
        "robust_optimum": robust.summary(), "validation": {k: v for k, v in val.items() if k != "rows"},
        "validation_seed": seed, "where": where, "acceptance": acc,
        "recovered_definition": "before [baselines] t_max_s: gamma >= gamma_min, alpha <= alpha_max and yaw rate "
                                "|r| below the standard stop rate; open-loop schedules hold their last controls",
        "departed_definition": f"|beta| above {BETA_BOUND / DEG:g} deg (the model's sideslip envelope): the "
                               "flight ends there, not recovered"})
    for name, (t, u) in (("nominal", schedules["nominal_optimum"]), ("robust", schedules["robust_optimum"])):
        u = np.asarray(u)
        cols = {"time_s": t}
        for j, n in enumerate(CONTROL_NAMES[:3]):
            cols[f"{n}_deg"] = u[:, j] / DEG
        cols["thrust_N"] = u[:, 3]
        write_csv(out / f"schedule_{name}.csv", cols)
    cols = {"draw": np.arange(args.draws)}
    for name in schedules:
        cols[f"{name}_recovered"] = [np.nan if r is None else float(r[name][0]) for r in val["rows"]]
        cols[f"{name}_altitude_lost_m"] = [np.nan if r is None else r[name][1] for r in val["rows"]]
        cols[f"{name}_departed"] = [np.nan if r is None else float(r[name][3]) for r in val["rows"]]
    write_csv(out / "validation.csv", cols)
    plot_robust_validation({k: v for k, v in schedules.items() if k != "standard"}, val,
                           out / "robust_validation.png", problem.aircraft.label)
    print(f"wrote {out}/: " + ", ".join(OUTPUTS))
    return 0


def _metres(v):
    """An altitude-lost quantile over all draws for the log: unrecovered draws count as infinite."""
    return "none (too many draws not recovered)" if v is None or v == float("inf") else f"{v:.1f} m"
