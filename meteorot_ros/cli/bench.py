"""`meteorot bench`: ejections per core-second and force/torque evaluation cost."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from . import CommandError


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "bench", help="benchmark the physics core",
        description="Ejections per core-second for D = 1 mm, 1 cm, 10 cm at r = 0.33 and "
                    "1 AU (M2002-050, diffuse, shadowing on), and the cost of one "
                    "force/torque evaluation, direct facet sum vs direction table.")
    parser.add_argument("--count", type=int, default=5,
                        help="random attitudes per (D, r) (default %(default)s)")
    parser.add_argument("--library-shapes", type=int, default=1, metavar="N",
                        help="also time the first N shapes of each library set and measure "
                             "their table error (default %(default)s; 0: skip)")
    parser.add_argument("--kernels", action="store_true",
                        help="instead: DOP853, the default integrator (the splitting) and "
                             "the opt-in rotation-averaged far field (method averaging) "
                             "on campaign draws of the library shapes (cost per "
                             "ejection per size as ratios to the baseline, paired accuracy "
                             "against DOP853 at rtol 1e-7); --count draws per interaction at "
                             "1 cm, 2x at 10 cm, --count / 5 at 1 mm. More options: "
                             "bench/bench_kernels.py")
    parser.add_argument("--out", default="bench.json", help="JSON file (default %(default)s)")
    parser.set_defaults(func=run)


def run(args) -> int:
    from ..benchmark import format_benchmark, run_benchmark
    if args.count < 1:
        raise CommandError(f"--count must be >= 1, got {args.count!r}")
    if args.kernels:
        from . import kernel_bench
        result = kernel_bench.run({0.001: max(1, args.count // 5), 0.01: args.count,
                                   0.1: 2 * args.count},
                                  variants=(None, {"method": "averaging"}))
        print(kernel_bench.format_result(result))
        Path(args.out).write_text(json.dumps(result, indent=1))
        print(f"\nwritten: {args.out}")
        return 0
    if not 0 <= args.library_shapes <= 12:
        raise CommandError(f"--library-shapes must be in 0..12, got {args.library_shapes!r}")

    def progress(size, r_au, seed, cost):
        print(f"  D={size:g} m r={r_au:g} AU attitude {seed}: {cost:.3f} core-s",
              file=sys.stderr, flush=True)

    result = run_benchmark(count=args.count, progress=progress,
                           library_shapes=args.library_shapes)
    print(format_benchmark(result))
    Path(args.out).write_text(json.dumps(result, indent=2))
    print(f"\nwritten: {args.out}")
    return 0
