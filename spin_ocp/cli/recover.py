"""``spin-ocp recover PROBLEM.toml --out DIR [--force] [--N N] [--quiet]``: optimal spin recovery."""

from __future__ import annotations

OUTPUTS = ("summary.json", "controls.csv", "trajectory.csv", "recovery_controls_states.png",
           "recovery_flightpath_3d.png")


def add_parser(subparsers):
    """Register the ``recover`` command."""
    p = subparsers.add_parser("recover", help="optimal spin recovery by direct multiple shooting")
    p.add_argument("problem", metavar="PROBLEM", help="recovery problem file, e.g. problems/recovery_min_altitude.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")
    p.add_argument("--N", type=int, default=None, help="number of shooting intervals (overrides the file)")
    p.add_argument("--ipopt-output", action="store_true", help="print Ipopt's iteration lines")
    p.set_defaults(func=cmd_recover)
    return p


def cmd_recover(args):
    from ..dynamics import CONTROL_NAMES, STATE_NAMES, STATE_UNITS
    from ..plots.recovery import plot_recovery
    from ..recovery.problem import load_recovery_problem
    from ..recovery.solve import solve_recovery
    from ..results import output_dir, write_csv, write_json
    from ..units import DEG

    problem = load_recovery_problem(args.problem)
    out = output_dir(args.out, OUTPUTS, args.force)
    if args.N is not None:
        problem = problem.with_options(N=args.N)
    if args.ipopt_output:
        problem = problem.with_options(print_level=5)
    res = solve_recovery(problem)
    write_json(out / "summary.json", res.summary())
    write_csv(out / "controls.csv", {"time_s": res.t, "de_deg": res.u[:, 0] / DEG, "dr_deg": res.u[:, 1] / DEG,
                                     "da_deg": res.u[:, 2] / DEG, "thrust_N": res.u[:, 3]})
    cols = {"time_s": res.t}
    for j, (n, unit) in enumerate(zip(STATE_NAMES, STATE_UNITS)):
        cols[f"{n}_{unit}" if unit else n] = res.x[:, j]
    for j, n in enumerate(CONTROL_NAMES):
        cols[f"{n}_{'N' if n == 'thrust' else 'rad'}"] = res.u[:, j]
    write_csv(out / "trajectory.csv", cols)
    ac = problem.aircraft
    label = f"{ac.title}: SYNTHETIC data (not Wamira)" if ac.synthetic else ac.label
    for p in plot_recovery(res, out, label):
        print(p)
    s = res.summary()
    print(f"altitude lost: optimal {s['altitude_lost_m']:.1f} m, standard {s['baseline_standard_altitude_lost_m']:.1f} m, "
          f"report sequence {s['baseline_report_altitude_lost_m']:.1f} m; level after {s['time_to_level_s']:.2f} s; "
          f"Ipopt {s['ipopt_status']} ({s['iterations']} iterations, {s['solve_time_s']:.1f} s)")
    print(out / "summary.json")
    return 0
