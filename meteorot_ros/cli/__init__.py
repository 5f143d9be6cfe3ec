"""The `meteorot` command.

Each subcommand lives in its own module of this package and exposes
`register(subparsers)`, which adds its parser and sets `func` (taking the
parsed arguments, returning an exit status).

Bad input -- a value on the command line, a file it names, a folder that is
not what the command needs -- raises one of the project's error classes, one
per area (USER_ERRORS: `CommandError` for the command line,
`physics.errors.PhysicsInputError`, `physics.body.MeshError`,
`population.errors.CampaignError`, `bags.errors.BagError`, ...), or an
OSError on a path that the command line names (a folder that cannot be
written, say). Such an error is printed as one line naming the value, and
the command exits with status 2. Any other exception is a fault of the
program: it keeps its traceback and the command exits with status 1.
Values that a node parameter also sets take that parameter's kind and range
from the nodes' specification (`options.check_option`).
"""

from __future__ import annotations

import argparse
import importlib
import os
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

# (module, class) of the error classes for bad input, one per area; a class
# counts once its module is imported (an exception of it cannot exist before)
USER_ERRORS = (
    ("meteorot_ros.cli", "CommandError"),
    ("meteorot_ros.physics.errors", "PhysicsInputError"),
    ("meteorot_ros.physics.body", "MeshError"),
    ("meteorot_ros.population.errors", "CampaignError"),
    ("meteorot_ros.population.errors", "CampaignWriteError"),
    ("meteorot_ros.bags.errors", "BagError"),
    ("meteorot_ros.bags.errors", "BagWriteError"),
    ("meteorot_ros.bags.message_definitions", "MessageDefinitionError"),
    ("meteorot_ros.testing.sources", "BagDiffInputError"),
    ("meteorot_ros.resources", "ShareDirectoryNotFound"),
    ("meteorot_ros.ros.parameters", "ParameterError"),
    ("meteorot_ros.ros.dds", "RosEnvironmentError"),
)


class CommandError(ValueError):
    """A bad value given on the command line or in a file it names."""


def user_error_types() -> tuple:
    """The classes of USER_ERRORS whose modules are imported."""
    found = []
    for module, name in USER_ERRORS:
        loaded = sys.modules.get(module)
        if loaded is not None:
            found.append(getattr(loaded, name))
    return tuple(found)


def _named_paths(argv) -> list[str]:
    """The command-line words that name a path (every word, made absolute)."""
    words = []
    for word in argv:
        value = word.split("=", 1)[1] if word.startswith("--") and "=" in word else word
        if value and not value.startswith("-"):
            words.append(os.path.abspath(value))
    return words


def on_a_named_path(exc: BaseException, argv) -> bool:
    """Whether `exc` is an OSError on a path the command line names (or inside one)."""
    filenames = [getattr(exc, "filename", None), getattr(exc, "filename2", None)]
    if not isinstance(exc, OSError) or not any(filenames):
        return False
    named = _named_paths(argv)
    for filename in filter(None, filenames):
        path = os.path.abspath(os.fsdecode(filename))
        if any(path == n or path.startswith(n.rstrip(os.sep) + os.sep) for n in named):
            return True
    return False


def is_user_error(exc: BaseException, argv=(), command: str | None = None) -> bool:
    """Whether `exc` is bad input (one line, exit 2) rather than a fault (traceback)."""
    del command                         # every area raises its own error class
    return isinstance(exc, user_error_types()) or on_a_named_path(exc, argv)


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line (a message of several lines, such as a
    list of bad shape files, joined with '; ')."""
    line = ""
    for part in (p.strip() for p in str(exc).splitlines()):
        if part:
            line += (" " if not line or line.endswith(":") else "; ") + part
    return line.strip() or type(exc).__name__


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
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except KeyboardInterrupt:
        print("meteorot: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if not is_user_error(exc, argv, args.command):
            raise                               # a fault: traceback, exit status 1
        print(f"meteorot {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return 2
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
