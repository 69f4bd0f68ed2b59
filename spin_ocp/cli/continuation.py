"""``spin-ocp continuation``: steady spin branches over one control, with stability and bifurcations."""

from __future__ import annotations

from .common import add_control_args


def add_parser(subparsers):
    p = subparsers.add_parser("continuation", help="pseudo-arclength continuation of the spin modes in one control")
    add_control_args(p, note=" (start value if --param is this control)")
    p.add_argument("--param", choices=("dr", "de", "da"), default="dr", help="continued control")
    p.add_argument("--from", dest="start", type=float, default=None, help="start value of the control, deg")
    p.add_argument("--to", dest="end", type=float, default=0.0, help="end value of the control, deg")
    p.set_defaults(func=cmd_continuation)
    return p


def cmd_continuation(args):
    import numpy as np

    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..plots.spin import plot_branches
    from ..results import output_dir, write_json
    from ..spin.continuation import continue_modes
    from ..spin.modes import ModeFinder, find_spin_modes
    from ..units import deg2rad, ft2m
    from .tables import plot_label

    names = ["continuation.json", "continuation.png"]
    out = output_dir(args.out, names, args.force)
    ac = load_aircraft(args.aircraft)
    model = SpinModel(ac)
    h = ft2m(args.altitude_ft)
    ctrl = {"de": args.de, "dr": args.dr, "da": args.da}
    if args.start is not None:
        ctrl[args.param] = args.start
    u = np.array([deg2rad(ctrl["de"]), deg2rad(ctrl["dr"]), deg2rad(ctrl["da"]), 0.0])
    finder = ModeFinder(model)
    modes = find_spin_modes(model, u, h, finder=finder)
    print(f"{plot_label(ac)}\n{len(modes)} mode(s) at the start {args.param} = {ctrl[args.param]:g} deg; "
          f"continuing each to {args.end:g} deg")
    branches = continue_modes(model, u, h, modes, args.param, deg2rad(args.end), finder=finder,
                              progress=lambda msg: print(msg, flush=True))
    write_json(out / "continuation.json", {"aircraft": ac.name, "data": plot_label(ac), "altitude_ft": args.altitude_ft,
                                           "branches": [b.to_json() for b in branches]})
    plot_branches(branches, out / "continuation.png", plot_label(ac))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
