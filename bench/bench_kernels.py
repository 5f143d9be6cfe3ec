#!/usr/bin/env python3
"""Old against new integrator on campaign draws: cost per ejection and paired accuracy.

The work is `meteorot_ros.cli.kernel_bench` (also `meteorot bench --kernels`);
this script gives every option. Per size it prints the mean core-s per
ejection of the reference (DOP853 rtol 1e-7), the default (DOP853 rtol 1e-6)
and each splitting variant, their ratio to the frozen yardstick measured in
the same workers, and the paired accuracy of each method against the
reference (mean log10 f ratio +- standard error, v_ej, tumbling angle, KS p).

    .venv/bin/python bench/bench_kernels.py --per-size 0.001:5 0.01:50 0.1:100
    .venv/bin/python bench/bench_kernels.py --variant splitting_radius=1.3,steps_per_rotation=8
    .venv/bin/python bench/bench_kernels.py --per-size 0.1:200 --variant "" \
        --variant method=averaging --reference docs/studies/kernel_accuracy/bench_10cm.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def main(argv=None) -> int:
    from meteorot_ros.cli import kernel_bench
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--per-size", nargs="+", default=["0.001:2", "0.01:10", "0.1:20"],
                        help="SIZE:COUNT per interaction (default %(default)s)")
    parser.add_argument("--interactions", nargs="+", default=["diffuse", "specular"])
    parser.add_argument("--variant", action="append", default=None,
                        help="splitting settings, e.g. splitting_radius=2,steps_per_rotation=16"
                             " (repeatable; default: the splitting defaults)")
    parser.add_argument("--ref-rtol", type=float, default=1e-7)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=2014)
    parser.add_argument("--shapes", default=str(REPO / "shapes"))
    parser.add_argument("--json", default=None)
    parser.add_argument("--reference", default=None,
                        help="a --json file of an earlier run on the same draws (the same "
                             "--per-size, --interactions, --seed): pair with its reference "
                             "flights instead of flying the reference and DOP853 1e-6")
    parser.add_argument("--no-dop853", dest="dop853", action="store_false",
                        help="fly the reference and the variants only, not DOP853 at rtol 1e-6 "
                             "(the default before kernel 4)")
    args = parser.parse_args(argv)
    counts = {float(s): int(n) for s, n in (x.split(":") for x in args.per_size)}
    variants = [kernel_bench.parse_variant(v) for v in (args.variant or [""])]
    reference = None
    if args.reference:
        stored = json.loads(Path(args.reference).read_text())
        if stored.get("seed", 2014) != args.seed:        # runs before it was recorded: 2014
            parser.error(f"--reference {args.reference} drew with seed {stored.get('seed', 2014)}, "
                         f"not {args.seed}")
        reference = stored["rows"]
    result = kernel_bench.run(counts, args.interactions, variants, args.ref_rtol, args.workers,
                              args.seed, args.shapes, reference, args.dop853)
    print(kernel_bench.format_result(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
