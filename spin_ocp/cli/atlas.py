"""``spin-ocp atlas``: spin modes over a grid of elevator x rudder settings (process pool or Dask)."""

from __future__ import annotations

from .common import add_control_args


def add_parser(subparsers):
    p = subparsers.add_parser("atlas", help="spin-mode atlas over de x dr at fixed da")
    add_control_args(p, de=[-25.0, 0.0, 23.0], dr=[-25.0, -12.5, 0.0], grid=True)
    p.add_argument("--workers", type=int, default=2, help="local worker processes")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address (tcp://host:port)")
    p.set_defaults(func=cmd_atlas)
    return p


def cmd_atlas(args):
    from ..aircraft import load_aircraft, resolve_folder
    from ..plots.spin import plot_atlas
    from ..results import output_dir, write_json
    from ..spin.atlas import spin_atlas
    from ..units import ft2m
    from .tables import plot_label

    names = ["atlas.json", "atlas.png"]
    out = output_dir(args.out, names, args.force)
    ac = load_aircraft(args.aircraft)
    ref = str(resolve_folder(args.aircraft).resolve())
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local process(es)"
    print(f"{plot_label(ac)}\natlas of {len(args.de) * len(args.dr)} cell(s) on {where}", flush=True)
    atlas = spin_atlas(ref, args.de, args.dr, args.da, ft2m(args.altitude_ft), workers=args.workers,
                       scheduler=args.scheduler, progress=lambda s: print(s, flush=True))
    data = atlas.to_json()
    data.update({"aircraft": ac.name, "data": plot_label(ac), "altitude_ft": args.altitude_ft})
    write_json(out / "atlas.json", data)
    plot_atlas(atlas, out / "atlas.png", plot_label(ac))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
