"""``spin-ocp uncertainty``: first-order and Monte Carlo spread of the spin modes under table uncertainty."""

from __future__ import annotations

from .common import add_control_args, add_pool_args, checked_controls, pool


def add_parser(subparsers):
    p = subparsers.add_parser("uncertainty", help="spread of the spin modes under uncertain tables (first order, Monte Carlo)")
    add_control_args(p)
    p.add_argument("--model", default="problems/uncertainty_default.toml", help="uncertainty model file (TOML)")
    p.add_argument("--draws", type=int, default=500, help="Monte Carlo draws (perturbed table sets)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--sigma-scale", dest="sigma_scale", type=float, default=1.0, help="multiply every sigma")
    add_pool_args(p)
    p.set_defaults(func=cmd_uncertainty)
    return p


def cmd_uncertainty(args):

    import numpy as np

    from ..aircraft import find_problem_file, load_aircraft, resolve_folder
    from ..errors import SpinOcpError
    from ..plots.uncertainty import plot_propagation
    from ..results import output_dir, write_csv, write_json
    from ..uncertainty.model import FieldSampler, load_uncertainty_model
    from ..uncertainty.propagation import first_order_sigma, mc_statistics, monte_carlo
    from ..uncertainty.sensitivity import QUANTITIES, QUANTITY_NAMES, spin_sensitivities
    from .. import validation as check
    from .tables import plot_label

    check.integer("--draws", args.draws, 1)
    check.integer("--workers", args.workers, 0)
    check.number("--sigma-scale", args.sigma_scale, 0.0, 100.0, open_lo=True)
    ac = load_aircraft(args.aircraft)
    u, h, _ = checked_controls(args, ac)
    model_file = find_problem_file(args.model, "--model")
    names = ["uncertainty.json", "draws.csv", "propagation.png"]
    out = output_dir(args.out, names, args.force)
    ref = str(resolve_folder(args.aircraft).resolve())
    label = plot_label(ac)
    results, engine = spin_sensitivities(ac, u, h)
    if not results:
        raise SpinOcpError("no spin mode at these controls; nothing to propagate (try spin-ocp spin-modes)")
    um = load_uncertainty_model(model_file, engine.tables).scaled(args.sigma_scale)
    sampler = FieldSampler(um, engine.tables)
    sigma1 = [first_order_sigma(sampler, s) for s in results]
    executor, closer, where = pool(args)
    print(f"{label}\n{len(results)} mode(s); Monte Carlo of {args.draws} draws on {where}", flush=True)
    try:
        mc = monte_carlo(ref, str(model_file.resolve()), results, args.draws, args.seed, executor, args.sigma_scale)
    finally:
        if closer:
            closer()
    stats = mc_statistics(mc["samples"])
    unit = dict(QUANTITIES)
    modes = []
    for s, s1, st in zip(results, sigma1, stats):
        modes.append({"nominal": {f"{q}_{unit[q]}" if unit[q] else q: s.values[q] for q in QUANTITY_NAMES},
                      "sigma_first_order": {f"{q}_{unit[q]}" if unit[q] else q: s1[q] for q in QUANTITY_NAMES},
                      "sigma_monte_carlo": {f"{q}_{unit[q]}" if unit[q] else q: st["sigma"][q] for q in QUANTITY_NAMES},
                      "mean_monte_carlo": {f"{q}_{unit[q]}" if unit[q] else q: st["mean"][q] for q in QUANTITY_NAMES},
                      "persist_fraction": st["persist_fraction"], "stable_fraction": st["stable_fraction"],
                      "stable_fraction_of_persisting": st["stable_fraction_of_persisting"]})
        print(f"mode at alpha {np.degrees(s.values['alpha']):.1f} deg: persists {100 * st['persist_fraction']:.1f} %, "
              f"stable {100 * st['stable_fraction']:.1f} %; sigma alpha first order {np.degrees(s1['alpha']):.2f} deg, "
              f"Monte Carlo {np.degrees(st['sigma']['alpha']):.2f} deg")
    write_json(out / "uncertainty.json", {
        "aircraft": ac.name, "data": label, "model_file": str(model_file), "sigma_scale": args.sigma_scale,
        "controls": {"de_deg": args.de, "dr_deg": args.dr, "da_deg": args.da}, "altitude_ft": args.altitude_ft,
        "draws": args.draws, "seed": args.seed, "wall_time_s": mc["wall_time_s"], "where": where,
        "aileron_pair_spread_used": um.pair_spread_used, "units": "SI (rad, m/s, m, 1/s)", "modes": modes})
    cols = {"draw": np.arange(args.draws)}
    for j in range(len(results)):
        for k, q in enumerate(QUANTITY_NAMES):
            cols[f"mode{j}_{q}_{unit[q]}" if unit[q] else f"mode{j}_{q}"] = mc["samples"][:, j, k]
        cols[f"mode{j}_persisted"] = mc["samples"][:, j, -2]
        cols[f"mode{j}_stable"] = mc["samples"][:, j, -1]
    write_csv(out / "draws.csv", cols)
    plot_propagation(mc["samples"], [s.values for s in results], sigma1, stats, out / "propagation.png", label)
    print(f"wrote {out}/: " + ", ".join(names) + f" ({mc['wall_time_s']:.1f} s Monte Carlo)")
    return 0
