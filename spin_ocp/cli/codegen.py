"""``spin-ocp codegen --aircraft NAME --out DIR [--build] [--force]``: self-contained C code of the model."""

from __future__ import annotations


def add_parser(subparsers):
    """Register the ``codegen`` command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser("codegen", help="write self-contained C code of the spin model (no CasADi runtime)")
    p.add_argument("--aircraft", default="wamira_like", metavar="AIRCRAFT",
                   help="shipped aircraft name or folder with aircraft.toml (default: wamira_like)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for the C files")
    p.add_argument("--build", action="store_true",
                   help="also run make (gcc -O3): library, fast-step library, example, benches")
    p.add_argument("--force", action="store_true", help="overwrite files already in DIR")
    p.set_defaults(func=cmd_codegen)
    return p


def cmd_codegen(args):
    from .. import load_aircraft
    from ..codegen import FAST_LIBRARY, build, generate_c

    aircraft = load_aircraft(args.aircraft)
    paths = generate_c(aircraft, args.out, force=args.force)
    for role, path in paths.items():
        print(f"{role}: {path}")
    if args.build:
        lib = build(args.out)
        print(f"library: {lib}")
        print(f"fast step library (spin_rk4_fast): {lib.parent / FAST_LIBRARY}")
    return 0
