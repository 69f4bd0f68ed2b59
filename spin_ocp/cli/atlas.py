"""``spin-ocp atlas``: spin modes over a grid of elevator x rudder settings (process pool or Dask)."""

from __future__ import annotations

from .common import add_compile_args, add_control_args, add_travel_arg, note_outside_travel, say


def add_parser(subparsers):
    p = subparsers.add_parser("atlas", help="spin-mode atlas over de x dr at fixed da")
    add_control_args(p, de=[-25.0, 0.0, 23.0], dr=[-25.0, -12.5, 0.0], grid=True)
    p.add_argument("--workers", type=int, default=2, help="local worker processes")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address (tcp://host:port)")
    add_travel_arg(p)
    add_compile_args(p, "the virtual machine; with --compile every worker loads the library this process compiles")
    p.set_defaults(func=cmd_atlas)
    return p


def cmd_atlas(args):
    from .. import validation as check
    from ..aircraft import load_aircraft, resolve_folder
    from ..plots.spin import plot_atlas
    from ..results import output_dir, write_json
    from ..spin.atlas import check_atlas_inputs, spin_atlas
    from .tables import plot_label

    names = ["atlas.json", "atlas.png"]
    ac = load_aircraft(args.aircraft)
    ref = str(resolve_folder(args.aircraft).resolve())
    h = check.altitude("--altitude-ft", args.altitude_ft, "ft")
    _, _, notes = check_atlas_inputs(ref, args.de, args.dr, args.da, h, args.workers, args.allow_outside_travel,
                                     names=("--de", "--dr", "--da", "--altitude-ft", "--workers"))
    out = output_dir(args.out, names, args.force)
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{args.workers} local process(es)"
    print(f"{plot_label(ac)}\ndata: {ac.data_statement}\natlas of {len(args.de) * len(args.dr)} cell(s) on {where}",
          flush=True)
    note_outside_travel(notes)
    atlas = spin_atlas(ref, args.de, args.dr, args.da, h, workers=args.workers, scheduler=args.scheduler,
                       progress=say(args), allow_outside_travel=args.allow_outside_travel,
                       compile=args.compile)
    data = atlas.to_json()
    data.update({"aircraft": ac.name, "data": plot_label(ac), "data_statement": ac.data_statement,
                 "outside_travel": notes, "altitude_ft": args.altitude_ft})
    write_json(out / "atlas.json", data)
    plot_atlas(atlas, out / "atlas.png", plot_label(ac))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
