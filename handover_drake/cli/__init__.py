"""The `handover` command line.

Every module of this package whose name does not start with "_" defines one
subcommand with
``register(subparsers)``, which adds a parser whose ``func(args) -> int`` runs
it. Bad input raises :class:`handover_drake.UserInputError`: the message is
printed as one line and the exit code is 2.
"""

import argparse
import importlib
import pkgutil
import sys

from handover_drake.errors import UserInputError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="handover", description="Bi-manual handover pipeline on a simulated iCub."
    )
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        module.register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserInputError as error:
        print(f"handover {args.command}: error: {error}", file=sys.stderr)
        return 2
