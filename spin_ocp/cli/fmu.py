"""``spin-ocp fmu --aircraft A --out DIR [--fmi 2|3] [--kind me|cs|both]``: the spin model as an FMU."""

from __future__ import annotations


def add_parser(subparsers):
    """Register the ``fmu`` command on an argparse ``subparsers`` object."""
    from ..fmu import DEFAULT_STEP_S

    p = subparsers.add_parser("fmu", help="export the spin model as an FMI 2.0 FMU (model exchange, co-simulation)")
    p.add_argument("--aircraft", default="wamira_like", metavar="AIRCRAFT",
                   help="shipped aircraft name or folder with aircraft.toml (default: wamira_like)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for AIRCRAFT.fmu and fmu.json")
    p.add_argument("--fmi", default="2", choices=("2", "3"), help="FMI version (only 2 is implemented)")
    p.add_argument("--kind", default="both", choices=("me", "cs", "both"),
                   help="model exchange, co-simulation or both (default)")
    p.add_argument("--rk4-step-s", dest="rk4_step_s", type=float, default=DEFAULT_STEP_S,
                   help=f"default co-simulation RK4 substep, s (a parameter of the FMU; default {DEFAULT_STEP_S:g})")
    p.add_argument("--no-directional-derivatives", dest="directional", action="store_false",
                   help="leave out fmi2GetDirectionalDerivative's generated C (smaller, compiles ~4x faster)")
    p.add_argument("--force", action="store_true", help="overwrite files already in DIR")
    p.set_defaults(func=cmd_fmu)
    return p


def cmd_fmu(args):
    import time
    from pathlib import Path

    from .. import load_aircraft
    from ..fmu import build_fmu, model_identifier, read_provenance
    from ..results import output_dir, write_json

    aircraft = load_aircraft(args.aircraft)
    ident = model_identifier(aircraft)
    out = Path(args.out)
    if out.exists():  # refuse before the build if either output is there
        output_dir(out, (ident + ".fmu", "fmu.json"), args.force)
    t0 = time.perf_counter()
    path = build_fmu(aircraft, out, fmi_version=args.fmi, kind=args.kind, step=args.rk4_step_s,
                     directional=args.directional, force=args.force)
    prov = read_provenance(aircraft)
    write_json(out / "fmu.json", {
        "fmu": path, "aircraft": aircraft.name, "fmi_version": "2.0", "kind": args.kind,
        "rk4_step_s": args.rk4_step_s, "directional_derivatives": args.directional,
        "synthetic": aircraft.synthetic, "statement": prov.statement, "licence": prov.licence,
        "notice": prov.notice, "size_bytes": path.stat().st_size, "build_time_s": time.perf_counter() - t0})
    print(f"fmu: {path}")
    print(f"summary: {out / 'fmu.json'}")
    return 0
