"""``spin-ocp`` command line: thin subcommands that parse, call the library, and write results."""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import SpinOcpError
from ..results import OutputExistsError

#: subcommand modules under spin_ocp.cli, each with add_parser(subparsers)
COMMANDS = ("tables", "trim", "simulate", "spin_modes", "continuation", "atlas", "recover",
            "codegen", "importers", "cache")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(prog="spin-ocp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Entry point of the ``spin-ocp`` script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        args.func(args)
    except (SpinOcpError, OutputExistsError) as exc:
        print(f"spin-ocp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
