"""``spin-ocp recover PROBLEM.toml --out DIR [--force] [--N N] [--compile | --no-compile] [--quiet] [--verbose]``: optimal spin recovery."""

from __future__ import annotations

from .common import add_compile_args, say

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
    add_compile_args(p, "compiled when a C compiler is found, else the virtual machine with a message")
    p.set_defaults(func=cmd_recover)
    return p


def cmd_recover(args):
    import sys

    from .. import validation as check
    from ..dynamics import CONTROL_NAMES, CONTROL_UNITS
    from ..plots.recovery import plot_recovery
    from ..recovery.problem import load_recovery_problem
    from ..recovery.solve import solve_recovery
    from ..results import output_dir, write_csv, write_json
    from ..simulate import Trajectory
    from ..units import DEG

    problem = load_recovery_problem(args.problem)
    if problem.robust is not None:
        from ..errors import ProblemFileError

        raise ProblemFileError(f"{args.problem} declares [robust] (several table scenarios): run "
                               "'spin-ocp robust-recovery' on it, or remove [robust] for the nominal recovery")
    if args.N is not None:
        problem = problem.with_options(N=check.integer("--N", args.N, 4))
    if args.ipopt_output or args.verbose:
        problem = problem.with_options(print_level=5)
    if args.compile is not None:  # the command line wins over the problem file's [transcription] compile
        problem = problem.with_options(compile=args.compile)
    out = output_dir(args.out, OUTPUTS, args.force)
    res = solve_recovery(problem, progress=say(args))
    write_json(out / "summary.json", res.summary())
    controls = {"time_s": res.t}  # the optimal controls at the nodes, linear in between
    for j, (n, unit) in enumerate(zip(CONTROL_NAMES, CONTROL_UNITS)):
        if unit == "rad":
            controls[f"{n}_deg"] = res.u[:, j] / DEG
        else:
            controls[f"{n}_{unit}"] = res.u[:, j]
    write_csv(out / "controls.csv", controls)
    ac = problem.aircraft
    nodes = Trajectory(res.t, res.x, res.u, res.y, ac.label, ac.provenance)
    write_csv(out / "trajectory.csv", nodes.to_columns())  # same columns as `spin-ocp simulate`
    for p in plot_recovery(res, out, ac.label):
        print(p)
    s = res.summary()
    print(summary_line(s))
    if not res.trusted:
        print("WARNING: the adaptive re-simulation of the optimal controls does not match the optimiser's "
              "trajectory within the tolerance (" + ("; ".join(s["resimulation_exceeded"]) or "not re-simulated")
              + "); do not trust these numbers: raise --N or [transcription] substeps, or use "
              "integrator = \"cvodes\"", file=sys.stderr)
    print(out / "summary.json")
    return 0


def summary_line(s) -> str:
    """One line of a recovery summary; a baseline that failed (absent from ``s``) prints as n/a."""
    def lost(name):
        v = s.get(f"baseline_{name}_altitude_lost_m")
        return "n/a" if v is None else f"{v:.1f} m"
    return (f"altitude lost: optimal {s['altitude_lost_m']:.1f} m, standard {lost('standard')}, "
            f"report sequence {lost('report')}; level after {s['time_to_level_s']:.2f} s; "
            f"Ipopt {s['ipopt_status']} ({s['iterations']} iterations, {s['solve_time_s']:.1f} s)")
