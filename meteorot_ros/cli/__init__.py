"""The `meteorot` command.

Each subcommand lives in its own module of this package and exposes
`register(subparsers)`, which adds its parser and sets `func` (taking the
parsed arguments, returning an exit status). Errors at the edge -- bad
values, bad meshes, bad configuration -- are `ValueError`s (or `OSError`s
for files): they are printed as one line naming the value and the command
exits with status 2, never with a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# subcommand modules, in the order `meteorot --help` lists them
SUBCOMMAND_MODULES = (
    "eject",
    "estimate",
    "bench",
    "campaign",
    "compact",
    "report",
    "paper",
    "shapes",
    "tables",
    "run",
    "stats",
    "replay",
    "bag",
    "bag_diff",
)


class CommandError(ValueError):
    """A bad value given on the command line or in a file it names."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="meteorot",
        description="Rotation of cometary meteoroids ejected by gas drag.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMAND_MODULES:
        module = importlib.import_module(f"{__name__}.{name}")
        module.register(subparsers)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except KeyboardInterrupt:
        print("meteorot: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        print(f"meteorot {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
