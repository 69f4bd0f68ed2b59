"""``spin-ocp simulate PROBLEM.toml --out DIR [--force]``: a manoeuvre time history.

Writes DIR/time_history.csv, DIR/summary.json and the figures of spin_ocp.plots.trajectory.
"""

from __future__ import annotations

NAMES = ("time_history.csv", "summary.json")


def add_parser(subparsers):
    """Register the ``simulate`` command."""
    p = subparsers.add_parser("simulate", help="simulate a manoeuvre problem file (time history)")
    p.add_argument("problem", metavar="PROBLEM", help="manoeuvre problem file (TOML), e.g. "
                   "problems/hill_martin_manoeuvre.toml")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.set_defaults(func=cmd_simulate)
    return p


def progress_printer(every_s=10.0):
    """A progress callback printing a line every ~``every_s`` simulated seconds."""
    from ..units import DEG, FT, KT

    last = [-1e9]

    def report(t, x):
        if t - last[0] >= every_s - 1e-9:
            last[0] = t
            print(f"  t = {t:5.1f} s  V = {x[0] / KT:6.1f} kt  alpha = {x[1] / DEG:6.1f} deg  "
                  f"altitude = {x[12] / FT:7.0f} ft", flush=True)
    return report


def cmd_simulate(args):
    from ..aircraft import load_aircraft
    from ..manoeuvre import check_event_limits, load_manoeuvre, run_manoeuvre
    from ..results import output_dir, write_csv, write_json

    problem = load_manoeuvre(args.problem)
    check_event_limits(problem, load_aircraft(problem.aircraft))  # refused before anything is written
    out = output_dir(args.out, NAMES, args.force)
    print(f"simulating {args.problem} ({problem.t_final:g} s)")
    traj, summary = run_manoeuvre(problem, progress=None if args.quiet else progress_printer())
    write_csv(out / "time_history.csv", traj.to_columns())
    write_json(out / "summary.json", summary)
    print(out / "time_history.csv")
    print(out / "summary.json")
    if not args.no_plots:
        try:
            from ..plots.trajectory import plot_manoeuvre
        except ImportError as exc:
            print(f"note: figures skipped ({exc}); spin_ocp.plots.trajectory is not available yet")
        else:
            for p in plot_manoeuvre(traj, out, summary.get("aircraft"), summary.get("events_s")):
                print(p)
    keys = ("stall_time_s", "spin_alpha_deg", "spin_omega_star", "period_s", "turns", "recovery_time_s",
            "altitude_lost_ft", "peak_speed_kt", "heading_change_deg", "min_gamma_deg")
    print(f"  {'quantity':22s} {'this run':>10s} {'report':>10s}")
    for k in keys:
        v, r = summary.get(k), summary["report"].get(k, "")
        vs = f"{v:10.4g}" if isinstance(v, (int, float)) else f"{v!s:>10}"
        rs = f"{r:10.4g}" if isinstance(r, (int, float)) else f"{r!s:>10}"
        print(f"  {k:22s} {vs} {rs}")
    return 0
