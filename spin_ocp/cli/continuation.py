"""``spin-ocp continuation``: steady spin branches over one control, with stability and bifurcations."""

from __future__ import annotations

from .common import add_compile_args, add_control_args, add_travel_arg, checked_controls, note_outside_travel, say


def add_parser(subparsers):
    p = subparsers.add_parser("continuation", help="pseudo-arclength continuation of the spin modes in one control")
    add_control_args(p, note=" (start value if --param is this control)")
    p.add_argument("--param", choices=("dr", "de", "da"), default="dr", help="continued control")
    p.add_argument("--from", dest="start", type=float, default=None, help="start value of the control, deg")
    p.add_argument("--to", dest="end", type=float, default=0.0, help="end value of the control, deg")
    add_travel_arg(p)
    add_compile_args(p)
    p.set_defaults(func=cmd_continuation)
    return p


def cmd_continuation(args):
    from .. import validation as check
    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..plots.spin import plot_branches
    from ..results import output_dir, write_json
    from ..spin.continuation import continue_modes
    from ..spin.modes import ModeFinder, find_spin_modes
    from .spin_modes import VERBOSE_IPOPT
    from .tables import plot_label

    ac = load_aircraft(args.aircraft)
    if args.start is not None:
        check.control(ac, args.param, args.start, "--from", "deg", args.allow_outside_travel)
        setattr(args, args.param, args.start)  # --from is the start value of the continued control
    u, h, notes = checked_controls(args, ac)
    mu_end, note = check.control(ac, args.param, args.end, "--to", "deg", args.allow_outside_travel)
    notes += [note] if note else []
    names = ["continuation.json", "continuation.png"]
    out = output_dir(args.out, names, args.force)
    model = SpinModel(ac)
    finder = ModeFinder(model, VERBOSE_IPOPT if args.verbose else None, compile=args.compile)
    modes = find_spin_modes(model, u, h, finder=finder, allow_outside_travel=args.allow_outside_travel)
    print(f"{plot_label(ac)}\ndata: {ac.data_statement}")
    note_outside_travel(notes)
    print(f"{len(modes)} mode(s) at the start {args.param} = {getattr(args, args.param):g} deg; "
          f"continuing each to {args.end:g} deg")
    branches = continue_modes(model, u, h, modes, args.param, mu_end, finder=finder, progress=say(args),
                              allow_outside_travel=args.allow_outside_travel)
    write_json(out / "continuation.json", {"aircraft": ac.name, "data": plot_label(ac), "outside_travel": notes,
                                           "data_statement": ac.data_statement, "altitude_ft": args.altitude_ft,
                                           "branches": [b.to_json() for b in branches]})
    plot_branches(branches, out / "continuation.png", plot_label(ac))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
