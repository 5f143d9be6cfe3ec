#!/usr/bin/env python3
"""Issue 12's paired test from stored kernel-bench runs, as one markdown table
(`meteorot_ros.cli.kernel_report`: which files it takes and what it prints).

    .venv/bin/python bench/kernel_accuracy_report.py acc_0.1.json variants_0.1.json ... > table.md
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None) -> int:
    from meteorot_ros.cli import kernel_report
    paths = argv if argv is not None else sys.argv[1:]
    if not paths:
        print(__doc__, file=sys.stderr)
        return 2
    print(kernel_report.table(*kernel_report.merge(paths)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
