"""``spin-ocp trim rectilinear --aircraft NAME --speed-kt 90 --altitude-ft 10000 --thrust 0 --out DIR``."""

from __future__ import annotations

from .common import add_compile_args


def add_parser(subparsers):
    """Register the ``trim`` command group."""
    p = subparsers.add_parser("trim", help="steady trims (rectilinear flight)")
    sub = p.add_subparsers(dest="trim_command", required=True)
    r = sub.add_parser("rectilinear", help="wings-level steady rectilinear trim (report section 4.2)")
    r.add_argument("--aircraft", default="wamira_like", help="shipped aircraft name or folder")
    r.add_argument("--speed-kt", type=float, required=True, help="TRUE airspeed, kt")
    r.add_argument("--altitude-ft", type=float, required=True, help="altitude, ft")
    r.add_argument("--thrust", type=float, default=0.0, metavar="N", help="thrust, N (default 0)")
    r.add_argument("--out", required=True, metavar="DIR", help="output folder (summary.json)")
    r.add_argument("--force", action="store_true", help="overwrite an existing summary.json")
    add_compile_args(r)
    r.set_defaults(func=cmd_rectilinear)
    return p


def cmd_rectilinear(args):
    from .. import validation as check
    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..errors import TrimError
    from ..results import output_dir, write_json
    from ..trim import rectilinear_trim

    ac = load_aircraft(args.aircraft)
    V = check.airspeed("--speed-kt", args.speed_kt, "kt")
    h = check.altitude("--altitude-ft", args.altitude_ft, "ft")
    thrust = check.thrust(ac, "--thrust", args.thrust)
    out = output_dir(args.out, ["summary.json"], args.force)
    try:
        tr = rectilinear_trim(SpinModel(ac), V, h, thrust, print_level=5 if args.verbose else 0,
                              compile=args.compile)
    except TrimError as exc:
        if exc.closest is not None:
            write_json(out / "summary.json", {"trimmed": False, "error": str(exc),
                                              "closest": exc.closest.to_json()})
        raise
    data = {"trimmed": True, **tr.to_json()}
    write_json(out / "summary.json", data)
    print(f"rectilinear trim of {ac.label}")
    for key in ("speed_kt", "altitude_ft", "thrust_N", "alpha_deg", "beta_deg", "theta_deg", "gamma_deg",
                "de_deg", "dr_deg", "da_deg", "residual_norm", "iterations", "solve_time_s"):
        v = data[key]
        print(f"  {key:14s} {v:12.5g}" if isinstance(v, float) else f"  {key:14s} {v!s:>12}")
    print(f"  {'solver_status':14s} {data['solver_status']:>12}")
    print(out / "summary.json")
    return 0
