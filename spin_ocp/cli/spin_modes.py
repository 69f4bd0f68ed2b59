"""``spin-ocp spin-modes``: every steady spin mode at a control setting, phase-1 figures, Table 1."""

from __future__ import annotations

from .common import add_control_args


def _label(ac):
    from .tables import plot_label

    return plot_label(ac)


def add_parser(subparsers):
    p = subparsers.add_parser("spin-modes", help="steady spin modes and their stability at fixed controls")
    add_control_args(p)
    p.add_argument("--thrust-N", dest="thrust_N", type=float, default=0.0, help="thrust, N")
    p.add_argument("--both-signs", action="store_true", help="also search spins against the rudder")
    p.set_defaults(func=cmd_spin_modes)
    return p


def cmd_spin_modes(args):
    import numpy as np

    from ..aircraft import load_aircraft
    from ..dynamics import SpinModel
    from ..plots.spin import plot_pitch_balance, plot_roll_balance, plot_yaw_balance
    from ..results import output_dir, write_json
    from ..spin.modes import find_spin_modes, format_modes, table1_comparison, table1_markdown
    from ..spin.phase1 import pitch_balance_curves, roll_balance_curves
    from ..units import deg2rad, ft2m, rad2deg

    names = ["summary.json", "table1.json", "table1.md", "phase1_pitch.png", "phase1_roll.png", "phase1_yaw.png"]
    out = output_dir(args.out, names, args.force)
    ac = load_aircraft(args.aircraft)
    model = SpinModel(ac)
    h = ft2m(args.altitude_ft)
    u = np.array([deg2rad(args.de), deg2rad(args.dr), deg2rad(args.da), args.thrust_N])
    modes, p1s = find_spin_modes(model, u, h, both_signs=args.both_signs, return_phase1=True)
    label = _label(ac)
    print(f"{label}\nde {args.de:g} dr {args.dr:g} da {args.da:g} deg, {args.altitude_ft:g} ft: "
          f"{len(modes)} spin mode(s)")
    print(format_modes(modes))
    p1 = p1s[0]
    print("phase-1 intersections (alpha deg, stable candidate): "
          + ", ".join(f"{rad2deg(p.alpha):.1f} {p.stable_candidate}" for p in p1.points))
    write_json(out / "summary.json", {
        "aircraft": ac.name, "data": label, "controls": {"de_deg": args.de, "dr_deg": args.dr, "da_deg": args.da,
                                                        "thrust_N": args.thrust_N},
        "altitude_ft": args.altitude_ft, "altitude_m": h,
        "modes": [m.to_json() for m in modes],
        "approximate": [pt.to_json() for r in p1s for pt in r.points]})
    plot_pitch_balance(pitch_balance_curves(model, u, h, sign=p1.sign), out / "phase1_pitch.png", label)
    plot_roll_balance(roll_balance_curves(model, p1), out / "phase1_roll.png", label)
    plot_yaw_balance(p1, out / "phase1_yaw.png", label)
    comp = table1_comparison(model, h)
    write_json(out / "table1.json", comp)
    (out / "table1.md").write_text(table1_markdown(comp))
    print(table1_markdown(comp))
    print(f"wrote {out}/: " + ", ".join(names))
    return 0
