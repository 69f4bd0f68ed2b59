"""``spin-ocp continuation``: steady spin branches over one control, with stability and bifurcations."""

from __future__ import annotations


def add_parser(subparsers):
    p = subparsers.add_parser("continuation", help="pseudo-arclength continuation of the spin modes in one control")
    p.add_argument("--aircraft", default="wamira_like", help="shipped aircraft name or folder with aircraft.toml")
    p.add_argument("--de", type=float, default=-25.0, help="elevator, deg (start value if --param de)")
    p.add_argument("--dr", type=float, default=-25.0, help="rudder, deg (start value if --param dr)")
    p.add_argument("--da", type=float, default=0.0, help="aileron, deg (start value if --param da)")
    p.add_argument("--param", choices=("dr", "de", "da"), default="dr", help="continued control")
    p.add_argument("--from", dest="start", type=float, default=None, help="start value of the control, deg")
    p.add_argument("--to", dest="end", type=float, default=0.0, help="end value of the control, deg")
    p.add_argument("--altitude-ft", dest="altitude_ft", type=float, default=10000.0, help="altitude, ft")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")
    p.set_defaults(func=cmd_continuation)
    return p


def cmd_continuation(args):
    import numpy as np

    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..plots.spin import plot_branches
    from ..results import output_dir, write_json
    from ..spin.continuation import continue_spin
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
    branches = []
    for m in modes:
        # skip modes already lying on a computed branch
        if any(np.min(np.linalg.norm((b.z - m.z) / [50, 1, 1, 1, 1, 1], axis=1)) < 1e-4 for b in branches):
            print(f"  mode alpha {np.degrees(m.alpha):.1f} deg lies on an earlier branch")
            continue

        def progress(i, mu, alpha):
            if i % 10 == 0:
                print(f"    point {i}: {args.param} {np.degrees(mu):+.2f} deg, alpha {np.degrees(alpha):.1f} deg",
                      flush=True)

        print(f"  branch from alpha {np.degrees(m.alpha):.1f} deg ({'stable' if m.stable else 'unstable'})")
        br = continue_spin(model, u, h, m.z, args.param, deg2rad(args.end), finder=finder, progress=progress)
        branches.append(br)
        print(f"    {len(br.mu)} points, {args.param} {np.degrees(br.mu[0]):+.2f} -> {np.degrees(br.mu[-1]):+.2f} deg; "
              f"turning points {[round(t[f'{args.param}_deg'], 2) for t in br.turning_points]}; "
              f"bifurcations {[(b['type'], round(b[f'{args.param}_deg'], 2)) for b in br.bifurcations]}")
    write_json(out / "continuation.json", {"aircraft": ac.name, "data": plot_label(ac), "altitude_ft": args.altitude_ft,
                                           "branches": [b.to_json() for b in branches]})
    plot_branches(branches, out / "continuation.png", plot_label(ac))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
