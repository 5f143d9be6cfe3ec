"""`meteorot` for the ROS tests: the real CLI, or only its ROS subcommands
while other subcommand modules of the working tree are still missing."""

import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from meteorot_ros import cli  # noqa: E402

try:
    cli.build_parser()
except ImportError:                       # another developer's module not there yet
    import argparse

    def build_parser():
        parser = argparse.ArgumentParser(prog="meteorot")
        sub = parser.add_subparsers(dest="command", metavar="COMMAND")
        sub.required = True
        for name in ("run", "stats", "replay"):
            importlib.import_module(f"meteorot_ros.cli.{name}").register(sub)
        return parser

    cli.build_parser = build_parser

if __name__ == "__main__":
    sys.exit(cli.main(sys.argv[1:]))
