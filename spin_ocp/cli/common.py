"""Argument blocks shared by the spin subcommands (``spin-modes``, ``continuation``, ``atlas``)."""

from __future__ import annotations


def add_control_args(parser, de=-25.0, dr=-25.0, da=0.0, grid=False, note=""):
    """Add ``--aircraft --de --dr --da --altitude-ft --out --force`` to ``parser``.

    Controls are in degrees at this edge. With ``grid`` ``--de`` and ``--dr`` take one or more
    values (``de``/``dr`` defaults are then lists); ``note`` is appended to the control help
    texts (e.g. " (start value if --param de)").
    """
    many = {"nargs": "+"} if grid else {}
    what = " values" if grid else ""
    parser.add_argument("--aircraft", default="wamira_like", help="shipped aircraft name or folder with aircraft.toml")
    parser.add_argument("--de", type=float, default=de, help=f"elevator{what}, deg{note}", **many)
    parser.add_argument("--dr", type=float, default=dr, help=f"rudder{what}, deg (negative: starboard spin){note}",
                        **many)
    parser.add_argument("--da", type=float, default=da, help=f"aileron, deg{note}")
    parser.add_argument("--altitude-ft", dest="altitude_ft", type=float, default=10000.0, help="altitude, ft")
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs")
    return parser
