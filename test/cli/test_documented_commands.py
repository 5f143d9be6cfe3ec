"""What the front page and docs/ say about the `meteorot` command is true of
its parser, and every link they hold stays inside the repository.

- every `meteorot SUBCOMMAND ... --flag` written in README.md or docs/ (in
  code spans, code blocks and tables) names a subcommand the parser has and
  flags that subcommand (or its sub-subcommand) takes;
- every subcommand is named in README.md;
- every relative link or image of README.md and docs/**/*.md resolves to a
  file of the repository (none points outside it, e.g. to ../shared).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from meteorot_ros.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
# `meteorot <words and flags>` in a code span, or an indented code line
SPAN = re.compile(r"`([^`]*)`")
COMMAND = re.compile(r"(?:^|[\s;(&|$])meteorot ([a-z][a-z_-]*(?: [^`|;&\n]*)?)")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _subparsers(parser: argparse.ArgumentParser) -> dict:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _flags(parser: argparse.ArgumentParser) -> set:
    return {s for a in parser._actions for s in a.option_strings}


def _mentions():
    """(page, line number, subcommand, [sub-subcommand], flags) of each mention."""
    for page in PAGES:
        fenced = False
        for number, line in enumerate(page.read_text().splitlines(), 1):
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            code = [line] if fenced or line.startswith("    ") else SPAN.findall(line)
            for match in (m for text in code for m in COMMAND.finditer(" " + text)):
                words = [w.strip("[]()") for w in match.group(1).split()]
                flags = [w.split("=")[0].rstrip(",;.") for w in words if w.startswith("--")]
                yield page, number, words[0], words[1:2], flags


def test_every_documented_command_and_flag_exists():
    commands = _subparsers(build_parser())
    wrong = []
    mentions = list(_mentions())
    assert len(mentions) > 40 and sum(len(m[4]) for m in mentions) > 40     # it reads them
    for page, number, name, rest, flags in mentions:
        where = f"{page.relative_to(ROOT)}:{number}"
        if name not in commands:
            wrong.append(f"{where}: no subcommand `meteorot {name}`")
            continue
        parser = commands[name]
        nested = _subparsers(parser)
        if nested and rest and rest[0] in nested:
            parser = nested[rest[0]]
        known = _flags(parser) | {"--help"}
        for flag in flags:
            if flag not in known and not flag.startswith("--ros-args"):
                wrong.append(f"{where}: `meteorot {name}` takes no {flag}")
    assert not wrong, "\n".join(wrong)


def test_every_subcommand_is_named_on_the_front_page():
    readme = (ROOT / "README.md").read_text()
    missing = [name for name in _subparsers(build_parser())
               if not re.search(rf"`meteorot {re.escape(name)}\b", readme)]
    assert not missing, f"README.md does not name: {', '.join(missing)}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_stay_inside_the_repository(page):
    broken = []
    for target in LINK.findall(page.read_text()):
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue                            # a web address or an anchor
        path = (page.parent / target.split("#")[0]).resolve()
        if ROOT not in path.parents and path != ROOT:
            broken.append(f"{target}: outside the repository")
        elif not path.exists():
            broken.append(f"{target}: no such file")
    assert not broken, "\n".join(broken)
