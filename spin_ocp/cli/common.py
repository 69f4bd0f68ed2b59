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


def add_travel_arg(parser):
    """Add ``--allow-outside-travel`` (controls beyond the aircraft's travel; outputs say so)."""
    parser.add_argument("--allow-outside-travel", dest="allow_outside_travel", action="store_true",
                        help="accept control deflections beyond the aircraft's travel (the tables are "
                             "extrapolated; the outputs list such controls under outside_travel)")
    return parser


def checked_controls(args, aircraft, thrust_N=0.0):
    """``(u, altitude_m, notes)`` from ``--de --dr --da --altitude-ft`` (and a thrust), each checked
    by :mod:`spin_ocp.validation` under its option name; ``notes`` lists controls outside travel."""
    from .. import validation as check

    u, notes = check.controls(aircraft, [args.de, args.dr, args.da, thrust_N],
                              names=("--de", "--dr", "--da", "--thrust-N"), unit="deg",
                              allow_outside_travel=getattr(args, "allow_outside_travel", False))
    return u, check.altitude("--altitude-ft", args.altitude_ft, "ft"), notes


def say(args):
    """The progress-line printer of a command: ``print`` (flushed), or None with ``--quiet``."""
    if getattr(args, "quiet", False):
        return None
    return lambda *msg: print(*msg, flush=True)


def note_outside_travel(notes):
    """Print one line per control accepted outside its travel (``--allow-outside-travel``)."""
    for n in notes:
        print(f"NOTE: {n} (accepted with --allow-outside-travel; the tables are extrapolated there)")


def add_compile_args(parser, default_says="the virtual machine (compiling a trim does not pay for one run)"):
    """Add ``--compile`` / ``--no-compile``: the NLPs and their Functions from compiled, cached C
    (:mod:`spin_ocp.compiled`) or on CasADi's virtual machine; neither: ``args.compile`` is None,
    the library's default (``$SPIN_OCP_COMPILE``, else "auto": ``default_says``)."""
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--compile", dest="compile", action="store_const", const=True, default=None,
                   help="run the solvers from compiled C, cached on disk (the first run compiles; "
                        f"default: {default_says})")
    g.add_argument("--no-compile", dest="compile", action="store_const", const=False,
                   help="run the solvers on CasADi's virtual machine")
    return parser


def add_pool_args(parser):
    """Add ``--workers N`` (local processes, 0: this process) and ``--scheduler ADDRESS`` (Dask)."""
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (0: this process)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address (tcp://host:port)")
    return parser


def pool(args):
    """``(executor, closer, where)`` for ``--workers``/``--scheduler`` (checked); executor is None
    for ``--workers 0`` without a scheduler (run in this process); ``where`` describes it."""
    from .. import validation as check
    from ..spin.atlas import make_executor

    workers = check.integer("--workers", args.workers, 0)
    where = f"Dask scheduler {args.scheduler}" if args.scheduler else f"{workers} local process(es)"
    if workers == 0 and not args.scheduler:
        return None, None, where
    return (*make_executor(args.scheduler, workers), where)
