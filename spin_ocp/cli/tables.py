"""``spin-ocp tables build AIRCRAFT [--force]``, ``spin-ocp tables plot AIRCRAFT --out DIR [--force]`` and
``spin-ocp tables calibrate wamira_like [--budget N] [--seed S] [--param NAME=LO:HI ...] --out DIR [--write]``."""

from __future__ import annotations

from pathlib import Path


def add_parser(subparsers):
    """Register the ``tables`` command group on an argparse ``subparsers`` object."""
    p = subparsers.add_parser("tables", help="build or plot an aircraft's aerodynamic tables")
    sub = p.add_subparsers(dest="tables_command", required=True)
    b = sub.add_parser("build", help="regenerate raw/ (synthetic aircraft) and processed/ (report section 3.3)")
    b.add_argument("aircraft", metavar="AIRCRAFT", help="shipped aircraft name or folder with aircraft.toml")
    b.add_argument("--force", action="store_true", help="overwrite existing table files")
    b.set_defaults(func=cmd_build)
    q = sub.add_parser("plot", help="draw the processed data base (PNG)")
    q.add_argument("aircraft", metavar="AIRCRAFT", help="shipped aircraft name or folder with aircraft.toml")
    q.add_argument("--out", required=True, metavar="DIR", help="output folder for the PNGs")
    q.add_argument("--force", action="store_true", help="overwrite PNGs already in --out")
    q.set_defaults(func=cmd_plot)
    c = sub.add_parser("calibrate", help="search the synthetic strip model's parameters against the "
                       "manoeuvre, Table-1 and glide targets (differential evolution or Powell)")
    c.add_argument("aircraft", metavar="AIRCRAFT", help="the synthetic aircraft (wamira_like) or its folder")
    c.add_argument("--budget", type=int, default=300, help="number of evaluations (default 300)")
    c.add_argument("--seed", type=int, default=1, help="random seed of the search (default 1)")
    c.add_argument("--popsize", type=int, default=2, help="population per parameter (default 2)")
    c.add_argument("--method", choices=("de", "powell"), default="de",
                   help="'de': differential evolution, global (default); 'powell': bounded Powell, a local "
                        "refinement from --start")
    c.add_argument("--param", action="append", default=[], metavar="NAME=LO:HI",
                   help="search this parameter in [LO, HI] (repeatable; replaces the default space; "
                        "angles as NAME_deg in degrees; the moments of inertia as Ixx_kgm2, Iyy_kgm2, "
                        "Izz_kgm2 in kg m^2); the search starts from the aircraft's calibration.toml")
    c.add_argument("--start", metavar="FILE", help="calibration.toml whose [parameters] start the search "
                   "(default: the aircraft's own calibration.toml)")
    c.add_argument("--margin", type=float, default=0.0, metavar="FRAC",
                   help="score the bands tightened by this fraction of their widths (default 0), so the "
                        "search ends inside the bands rather than on their edges; bands met are counted "
                        "against the bands themselves")
    c.add_argument("--tunnel-grid", choices=("fine", "report"), default="fine",
                   help="alpha grid of the synthetic tunnel: 'fine' (5 deg to 50 deg, 10 deg above; default) "
                        "or 'report' (the report's 10 deg test matrix)")
    c.add_argument("--out", required=True, metavar="DIR", help="folder for history.csv, calibration.json, "
                   "calibration.toml")
    c.add_argument("--write", action="store_true", help="install the best set as the aircraft's "
                   "calibration.toml and rebuild its tables (only at the end of the search)")
    c.add_argument("--force", action="store_true", help="overwrite results already in --out")
    c.add_argument("--no-progress", action="store_true", help="no progress bar")
    c.set_defaults(func=cmd_calibrate)
    return p


def parse_param_args(items):
    """``["NAME=LO:HI", ...]`` -> ``{NAME: (LO, HI)}`` (validated by the calibration)."""
    from ..synthetic.search import CalibrationError

    out = {}
    for item in items:
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        if not sep or not sep2:
            raise CalibrationError(f"--param {item!r}: give NAME=LO:HI, e.g. cn_dip_amp=-0.5:0")
        try:
            out[name.strip()] = (float(lo), float(hi))
        except ValueError:
            raise CalibrationError(f"--param {item!r}: LO and HI must be numbers") from None
    return out


def cmd_calibrate(args):
    from ..aircraft import resolve_folder
    from ..synthetic.search import CalibrationError, calibrate

    folder = resolve_folder(args.aircraft)
    if folder.name != "wamira_like":
        raise CalibrationError(f"{folder}: only the synthetic wamira_like tables come from a model that "
                               "can be calibrated")
    bounds = parse_param_args(args.param) or None
    from ..synthetic.search import params_from_values, read_calibration
    from ..synthetic.wamira_like import FINE_ALPHA_DEG, REPORT_ALPHA_DEG, parameters_for

    start = params_from_values(read_calibration(args.start)[0]) if args.start else parameters_for(folder)
    rep = calibrate(args.out, bounds=bounds, budget=args.budget, seed=args.seed, popsize=args.popsize,
                    aircraft_folder=folder, write=args.write, show_progress=not args.no_progress,
                    force=args.force, start=start, method=args.method, margin=args.margin,
                    alpha_deg=FINE_ALPHA_DEG if args.tunnel_grid == "fine" else REPORT_ALPHA_DEG)
    worst = sorted(rep["targets"].items(), key=lambda kv: -kv[1]["violation"])
    print(f"best objective {rep['objective']:.4g} after {rep['search']['evaluations']} evaluations"
          + (" (REJECTED: it misses a glide or Table-1 band)" if rep["rejected"] else ""))
    for name, r in worst:
        if r["violation"] > 0:
            print(f"  misses {name}: {r['value']} (band [{r['lo']}, {r['hi']}])")
    print(f"results in {args.out}" + (f"; installed in {folder}" if args.write else ""))
    return 0


def cmd_build(args):
    from ..aerodata.processing import build_tables
    from ..aircraft import resolve_folder

    folder = resolve_folder(args.aircraft)
    written = build_tables(folder, force=args.force)
    for d in sorted({Path(p).parent for p in written}):
        n = sum(1 for p in written if Path(p).parent == d)
        print(f"{d}: {n} file(s)")
    return 0


def plot_label(aircraft):
    """Provenance label of an aircraft's figures: its :attr:`~spin_ocp.aircraft.Aircraft.label`."""
    return aircraft.label


def cmd_plot(args):
    from .. import load_aircraft
    from ..aerodata.processing import attach_raw_evidence
    from ..plots.tables import plot_tables

    ac = load_aircraft(args.aircraft)
    db = ac.database
    raw = ac.folder / "raw"
    if raw.is_dir():  # measured-vs-mapped beta > 0 blocks and aileron pairs come from the raw runs
        db = attach_raw_evidence(db, raw)
    for p in plot_tables(db, args.out, plot_label(ac), force=getattr(args, "force", False)):
        print(p)
    return 0
