"""``spin-ocp spin-modes``: every steady spin mode at a control setting, phase-1 figures, and (for an
aircraft that declares it, at the report's Table-1 controls) the comparison with the report's Table 1."""

from __future__ import annotations

from .common import add_compile_args, add_control_args, add_travel_arg, checked_controls, note_outside_travel

VERBOSE_IPOPT = {"ipopt.print_level": 5}  #: solver options behind --verbose


def add_parser(subparsers):
    p = subparsers.add_parser("spin-modes", help="steady spin modes and their stability at fixed controls")
    add_control_args(p)
    p.add_argument("--thrust-N", dest="thrust_N", type=float, default=0.0, help="thrust, N")
    p.add_argument("--both-signs", action="store_true", help="also search spins against the rudder")
    add_travel_arg(p)
    add_compile_args(p)
    p.set_defaults(func=cmd_spin_modes)
    return p


def cmd_spin_modes(args):
    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..plots.spin import plot_pitch_balance, plot_roll_balance, plot_yaw_balance
    from ..results import output_dir, write_json
    from ..spin.modes import (ModeFinder, find_spin_modes, format_modes, is_table1_setting, table1_comparison,
                              table1_markdown)
    from ..spin.phase1 import pitch_balance_curves, roll_balance_curves
    from ..units import rad2deg
    from .tables import plot_label

    ac = load_aircraft(args.aircraft)
    u, h, notes = checked_controls(args, ac, args.thrust_N)
    table1 = is_table1_setting(ac, u)
    names = ["summary.json", "phase1_pitch.png", "phase1_roll.png", "phase1_yaw.png"]
    names += ["table1.json", "table1.md"] if table1 else []
    out = output_dir(args.out, names, args.force)
    model = SpinModel(ac)
    finder = ModeFinder(model, VERBOSE_IPOPT if args.verbose else None, compile=args.compile)
    modes, p1s = find_spin_modes(model, u, h, both_signs=args.both_signs, return_phase1=True, finder=finder,
                                 allow_outside_travel=args.allow_outside_travel)
    label = plot_label(ac)
    print(f"{label}\ndata: {ac.data_statement}")
    note_outside_travel(notes)
    print(f"de {args.de:g} dr {args.dr:g} da {args.da:g} deg, thrust {args.thrust_N:g} N, {args.altitude_ft:g} ft: "
          f"{len(modes)} spin mode(s)")
    print(format_modes(modes))
    p1 = p1s[0]
    print("phase-1 intersections (alpha deg, stable candidate): "
          + ", ".join(f"{rad2deg(p.alpha):.1f} {p.stable_candidate}" for p in p1.points))
    write_json(out / "summary.json", {
        "aircraft": ac.name, "data": label, "data_statement": ac.data_statement,
        "controls": {"de_deg": args.de, "dr_deg": args.dr, "da_deg": args.da, "thrust_N": args.thrust_N},
        "outside_travel": notes, "altitude_ft": args.altitude_ft, "altitude_m": h,
        "modes": [m.to_json() for m in modes],
        "approximate": [pt.to_json() for r in p1s for pt in r.points]})
    plot_pitch_balance(pitch_balance_curves(model, u, h, sign=p1.sign), out / "phase1_pitch.png", label)
    plot_roll_balance(roll_balance_curves(model, p1), out / "phase1_roll.png", label)
    plot_yaw_balance(p1, out / "phase1_yaw.png", label)
    if table1:  # the same search, compared with the report's Table 1
        comp = table1_comparison(model, h, modes=modes, phase1s=p1s)
        write_json(out / "table1.json", comp)
        (out / "table1.md").write_text(table1_markdown(comp))
        print(table1_markdown(comp))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
