"""``spin-ocp fmu --aircraft A --out DIR [--fmi 2|3] [--kind me|cs|both] [--check]``: the spin model as an FMU."""

from __future__ import annotations

CHECK_JSON, CHECK_PNG = "fmu_check.json", "fmu_vs_spinmodel.png"


#: = spin_ocp.fmu.DEFAULT_STEP_S (not imported here, so building the parser does not load CasADi)
DEFAULT_STEP_S = 1e-3


def add_parser(subparsers):
    """Register the ``fmu`` command on an argparse ``subparsers`` object."""
    p = subparsers.add_parser("fmu", help="export the spin model as an FMU (FMI 2.0 or 3.0; model exchange, co-simulation)")
    p.add_argument("--aircraft", default="wamira_like", metavar="AIRCRAFT",
                   help="shipped aircraft name or folder with aircraft.toml (default: wamira_like)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder for AIRCRAFT.fmu and fmu.json")
    p.add_argument("--fmi", default="2", choices=("2", "3"), help="FMI version, 2.0 (default) or 3.0")
    p.add_argument("--kind", default="both", choices=("me", "cs", "both"),
                   help="model exchange, co-simulation or both (default)")
    p.add_argument("--rk4-step-s", dest="rk4_step_s", type=float, default=DEFAULT_STEP_S,
                   help=f"default co-simulation RK4 substep, s (a parameter of the FMU; default {DEFAULT_STEP_S:g})")
    p.add_argument("--no-directional-derivatives", dest="directional", action="store_false",
                   help="leave out the generated C of the exact directional derivatives (4x smaller, builds ~4x faster)")
    p.add_argument("--check", action="store_true",
                   help="fly the FMU with FMPy (steady spin; anti-spin rudder, controls centred 3.5 s later) and "
                        "compare with SpinModel: fmu_check.json, fmu_vs_spinmodel.png")
    p.add_argument("--de", type=float, default=-25.0, help="--check: elevator of the spin, deg (default -25)")
    p.add_argument("--dr", type=float, default=-25.0, help="--check: rudder of the spin, deg (default -25)")
    p.add_argument("--da", type=float, default=0.0, help="--check: aileron of the spin, deg (default 0)")
    p.add_argument("--altitude-ft", dest="altitude_ft", type=float, default=10000.0,
                   help="--check: altitude of the spin, ft (default 10000)")
    p.add_argument("--force", action="store_true", help="overwrite files already in DIR")
    p.set_defaults(func=cmd_fmu)
    return p


def cmd_fmu(args):
    import time
    from pathlib import Path

    from .. import load_aircraft
    from ..fmu import build_fmu, model_identifier, read_provenance
    from ..results import output_dir, write_json

    from .. import validation as check
    from .common import checked_controls

    aircraft = load_aircraft(args.aircraft)
    check.number("--rk4-step-s", args.rk4_step_s, 0.0, 1.0, "s", open_lo=True)
    spin = checked_controls(args, aircraft) if args.check else None  # refuse before the build
    ident = model_identifier(aircraft)
    out = Path(args.out)
    names = (ident + ".fmu", "fmu.json") + ((CHECK_JSON, CHECK_PNG) if args.check else ())
    if out.exists():  # refuse before the build if an output is there
        output_dir(out, names, args.force)
    t0 = time.perf_counter()
    path = build_fmu(aircraft, out, fmi_version=args.fmi, kind=args.kind, step=args.rk4_step_s,
                     directional=args.directional, force=args.force)
    prov = read_provenance(aircraft)
    write_json(out / "fmu.json", {
        "fmu": path, "aircraft": aircraft.name, "fmi_version": f"{args.fmi}.0", "kind": args.kind,
        "rk4_step_s": args.rk4_step_s, "directional_derivatives": args.directional,
        "synthetic": aircraft.synthetic, "statement": prov.statement, "licence": prov.licence,
        "notice": prov.notice, "size_bytes": path.stat().st_size, "build_time_s": time.perf_counter() - t0})
    print(f"fmu: {path}")
    print(f"summary: {out / 'fmu.json'}")
    if args.check:
        _check(args, aircraft, path, out, spin)
    return 0


def _check(args, aircraft, path, out, spin):
    from ..fmu.check import check_fmu, plot_comparison
    from ..results import write_json

    kinds = {"me": ("me",), "cs": ("cs",), "both": ("cs", "me")}[args.kind]
    u, h, _ = spin
    res = check_fmu(path, aircraft, list(u[:3]), h, kinds=kinds)
    summary = {"spin_controls_deg": [args.de, args.dr, args.da], "altitude_ft": args.altitude_ft,
               "t_final_s": 10.0, "output_interval_s": 1 / 60,
               "note": "max |FMU via FMPy - SpinModel via CasADi CVODES| (rtol 1e-10), same held input",
               "cases": {case: {k: c.errors() for k, c in runs.items()} for case, runs in res.items()}}
    write_json(out / CHECK_JSON, summary)
    plot_comparison(list(res["anti_spin_rudder"].values()), out / CHECK_PNG,
                    label=f"{aircraft.label}\nanti-spin rudder at t = 1 s from the spin at {args.altitude_ft:g} ft, "
                          "rudder and elevator centred at 4.5 s",
                    t_mark=1.0, fmi_version=args.fmi)
    for case, runs in summary["cases"].items():
        for k, e in runs.items():
            print(f"{case} {k}: V {e['V_mps']:.2e} m/s, alpha/beta {e['alpha_beta_deg']:.2e} deg, "
                  f"Euler {e['euler_deg']:.2e} deg, rates {e['rates_radps']:.2e} rad/s")
    print(f"check: {out / CHECK_JSON}, {out / CHECK_PNG}")
