"""``spin-ocp tables build AIRCRAFT [--force]`` and ``spin-ocp tables plot AIRCRAFT --out DIR [--force]``."""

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
    return p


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
