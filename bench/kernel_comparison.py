#!/usr/bin/env python3
"""One kernel's reference-study table against another's, on the same draws.

    git show a092a22:docs/studies/table1_cm_dm/summary.json > kernel3.json
    .venv/bin/python bench/kernel_comparison.py kernel3.json studies/kernel4/table1_cm_dm [--prefix 380]

The first argument is the older kernel's `summary.json`; the second the newer
kernel's campaign folder. Meteoroid i of configuration c has the same shape,
attitude and release in both (the campaign seed), so the newer kernel is
summarised over the first `--prefix` indices of each configuration (the
older run's per_config by default) and each median is compared in units of
the combined bootstrap error (1 sigma); the newer kernel's summary over all
its meteoroids is the last column. Prints a markdown table and the range of
the differences.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[1])
    parser.add_argument("old_summary", help="the older kernel's summary.json")
    parser.add_argument("folder", help="the newer kernel's campaign folder")
    parser.add_argument("--prefix", type=int, default=None,
                        help="indices compared (default: the old run's per_config)")
    args = parser.parse_args(argv)
    from meteorot_ros.population.kernel_comparison import compare
    lines, sigmas = compare(json.loads(Path(args.old_summary).read_text()), args.folder,
                            args.prefix)
    print("\n".join(lines))
    for name, values in sigmas.items():
        print(f"\n{name}: {min(values):+.1f} to {max(values):+.1f} sigma, "
              f"mean {sum(values) / len(values):+.2f} over {len(values)} configurations")
    return 0


if __name__ == "__main__":
    sys.exit(main())
