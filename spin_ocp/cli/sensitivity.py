"""``spin-ocp sensitivity``: exact derivatives of every spin mode to every table node value."""

from __future__ import annotations

from .common import add_control_args


def add_parser(subparsers):
    p = subparsers.add_parser("sensitivity", help="sensitivities of the spin modes to every table node value")
    add_control_args(p)
    p.add_argument("--top", type=int, default=20, help="how many most influential nodes to list per quantity")
    p.add_argument("--heatmaps", nargs="*", default=None, metavar="QUANTITY",
                   help="quantities to draw heat maps of (default all: alpha omega_star V beta Rs eig_re; "
                        "none: give the option without values)")
    p.set_defaults(func=cmd_sensitivity)
    return p


def _write_csv(path, rows):
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]) if rows else ["mode"])
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})


def cmd_sensitivity(args):
    import numpy as np

    from ..aircraft import load_aircraft
    from ..errors import SpinOcpError
    from ..plots.sensitivity import plot_mode_sensitivity
    from ..results import output_dir, write_json
    from ..uncertainty.sensitivity import (QUANTITY_NAMES, mode_summary, npz_arrays, quantity_scale,
                                           spin_sensitivities, top_nodes, top_nodes_csv_rows)
    from .tables import plot_label

    from .. import validation as check
    from .common import checked_controls

    check.integer("--top", args.top, 1)
    heat = list(QUANTITY_NAMES) if args.heatmaps is None else args.heatmaps
    bad = [q for q in heat if q not in QUANTITY_NAMES]
    if bad:
        raise SpinOcpError(f"--heatmaps: unknown quantity {bad}; choose from {list(QUANTITY_NAMES)}")
    ac = load_aircraft(args.aircraft)
    u, h, _ = checked_controls(args, ac)
    names = ["sensitivity.json", "top_nodes.json", "top_nodes.csv", "sensitivities.npz"]
    out = output_dir(args.out, names, args.force)
    label = plot_label(ac)
    results, engine = spin_sensitivities(ac, u, h)
    tables = engine.tables
    print(f"parametric model built once in {engine.build_time_s:.2f} s")
    print(f"{label}\nde {args.de:g} dr {args.dr:g} da {args.da:g} deg, {args.altitude_ft:g} ft: "
          f"{len(results)} spin mode(s), {sum(int(np.prod(l.node_shape)) for l in tables.layouts.values())} "
          "table node values")
    top = {}
    figures = []
    for i, s in enumerate(results):
        sm = mode_summary(s)
        print(f"mode {i}: alpha {sm['alpha_deg']:.2f} deg, Omega* {sm['omega_star']:.3f}, "
              f"Re(lambda) {sm['eig_re_1ps']:+.4f} 1/s; sensitivities in {s.timings_s['total_s']:.3f} s")
        top[f"mode{i}"] = {q: top_nodes(s, tables, q, args.top) for q in QUANTITY_NAMES}
        t = top[f"mode{i}"]["alpha"][0]
        print(f"  most influential for alpha: {t['table']} {t['coefficient']} node "
              f"{ {k: round(v, 3) for k, v in t.items() if k.endswith('_deg') or k == 'omega_star'} }: "
              f"{t['derivative_deg_per_unit']:+.3g} deg per unit")
        for q in heat:
            factor, unit = quantity_scale(q)
            figures.append(plot_mode_sensitivity(s, tables, q, out / f"heatmap_mode{i}_{q}.png", label,
                                                 factor, unit).name)
    meta = {"aircraft": ac.name, "data": label,
            "controls": {"de_deg": args.de, "dr_deg": args.dr, "da_deg": args.da},
            "altitude_ft": args.altitude_ft, "altitude_m": h,
            "derivative_convention": "d quantity / d node value, per unit of the node's coefficient; "
                                     "angles in deg, V in m/s, Rs in m, eig_re (real part of the least-damped "
                                     "eigenvalue) in 1/s; the aileron increment at da = 0 is zero by definition "
                                     "and left out of the rankings",
            "n_node_values": {n: int(np.prod(l.node_shape)) for n, l in tables.layouts.items()},
            "n_coefficients": tables.size, "build_time_s": engine.build_time_s}
    write_json(out / "sensitivity.json", {**meta, "modes": [mode_summary(s) for s in results]})
    write_json(out / "top_nodes.json", {**meta, "top": top})
    _write_csv(out / "top_nodes.csv", top_nodes_csv_rows(results, tables, args.top))
    np.savez_compressed(out / "sensitivities.npz", **npz_arrays(results, tables))
    print(f"wrote {out}/: " + ", ".join(names + figures))
    return 0
