"""`meteorot paper DIR [DIR ...]`: the reference study against the paper's Table 1.

    meteorot paper out/table1_cm_dm out/table1_mm [--unshadowed DIR] [--out FILE]

Reads the campaign folders (results.parquet, campaign.json) and the shape
library's manifest, and writes FILE (markdown; default: stdout) and FILE
with .json: the M2002-050 diffuse row beside the paper's, the shape sets'
pooled median f over their configuration's, Delta f per configuration, the
rank correlation of the windmill asymmetry with each shape's spin, the
2 sigma bounds and the tumbling median with what drives it
(population/paper_comparison.py). --unshadowed names a rerun of some of the
first folder's configurations with shadowing off (paired by meteoroid).
"""

from __future__ import annotations

import json
from pathlib import Path

from . import CommandError


def register(subparsers):
    parser = subparsers.add_parser("paper", help="compare the reference study with the paper",
                                   description=__doc__.split("\n\n", 1)[1])
    parser.add_argument("dirs", nargs="+", metavar="DIR", help="campaign folders")
    parser.add_argument("--unshadowed", metavar="DIR", default=None,
                        help="the same meteoroids without self-shadowing (a campaign folder)")
    parser.add_argument("--shapes", metavar="DIR", type=Path, default=None,
                        help="shape library with a manifest (default: the shipped one)")
    parser.add_argument("--out", metavar="FILE", type=Path, default=None,
                        help="markdown file (and FILE.json); default: print")
    parser.set_defaults(func=run)
    return parser


def run(args) -> int:
    from meteorot_ros.population.paper_comparison import compare, markdown
    for folder in [*args.dirs, *([args.unshadowed] if args.unshadowed else [])]:
        if not (Path(folder) / "campaign.json").is_file():
            raise CommandError(f"{folder}: not a campaign folder (no campaign.json)")
    result = compare(args.dirs, unshadowed=args.unshadowed, shapes_dir=args.shapes)
    text = markdown(result)
    if args.out is None:
        print(text, end="")
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(f"wrote {args.out} and {args.out.with_suffix('.json')}")
    return 0
