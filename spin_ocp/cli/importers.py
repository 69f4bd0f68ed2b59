"""``spin-ocp import gtm PATH.mat --out DIR [--force]``: convert a third-party data base."""

from __future__ import annotations


def add_parser(subparsers):
    """Register the ``import`` command group on an argparse ``subparsers`` object."""
    p = subparsers.add_parser("import", help="convert a third-party aero data base into an aircraft folder")
    sub = p.add_subparsers(dest="import_command", required=True)
    g = sub.add_parser("gtm", help="NASA GTM T2 polynomial aero data base (.mat, NOSA 1.3)")
    g.add_argument("mat", metavar="PATH.mat", help="T2_polynomial_aerodatabase.mat from nasa/GTM_DesignSim")
    g.add_argument("--out", required=True, metavar="DIR",
                   help="aircraft folder to write (outside the spin_ocp repository)")
    g.add_argument("--force", action="store_true", help="overwrite an earlier import in DIR")
    g.set_defaults(func=cmd_gtm)
    return p


def cmd_gtm(args):
    from ..importers.gtm import import_gtm

    out = import_gtm(args.mat, args.out, force=args.force)
    print(f"{out}: GTM T2 aircraft (NASA data, NOSA 1.3: see {out / 'NOSA_NOTICE.md'})")
    return 0
