"""``spin-ocp`` command line: thin subcommands that parse, call the library, and write results."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

#: BLAS threads of the command line (numpy's and the one under Ipopt's MUMPS) unless the environment
#: sets them: spin_ocp's dense matrices are small, and idle BLAS threads took CPU from the solvers'
#: threaded maps (the N = 100 recovery solved 4 % faster on one). Set before numpy or CasADi loads.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault(*BLAS_THREADS)

from ..errors import SpinOcpError  # noqa: E402
from ..results import OutputExistsError  # noqa: E402

#: subcommand modules under spin_ocp.cli, each with add_parser(subparsers)
COMMANDS = ("tables", "trim", "simulate", "spin_modes", "continuation", "atlas", "recover",
            "codegen", "importers", "fmu", "sensitivity", "uncertainty", "robust_recovery", "cache")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(prog="spin-ocp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    _add_output_options(parser)
    return parser


def _add_output_options(parser):
    """Give every runnable subcommand ``--quiet`` and ``--verbose`` (unless it has its own)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for p in action.choices.values():
                _add_output_options(p)
    if parser.get_default("func") is not None:
        have = {s for a in parser._actions for s in a.option_strings}
        if "--quiet" not in have:
            parser.add_argument("--quiet", action="store_true", help="no progress bars or progress lines")
        if "--verbose" not in have:
            parser.add_argument("--verbose", action="store_true",
                                help="show the solvers' logs (Ipopt iterations) and CasADi's own messages")


def main(argv=None) -> int:
    """Entry point of the ``spin-ocp`` script; returns the exit code.

    CasADi's own messages are hidden unless ``--verbose``; progress bars are drawn on a terminal
    unless ``--quiet`` (:mod:`spin_ocp.progress`). A refused input or a failed solve prints one line
    and returns 2.
    """
    from ..progress import progress_enabled
    from ..solver_output import casadi_messages_hidden

    args = build_parser().parse_args(argv)
    verbose, quiet = getattr(args, "verbose", False), getattr(args, "quiet", False)
    try:
        with casadi_messages_hidden(not verbose), progress_enabled(False if quiet else None):
            args.func(args)
    except (SpinOcpError, OutputExistsError) as exc:
        msg = " ".join(str(exc).split())  # one line
        print(f"spin-ocp {args.command}: error: {msg}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
