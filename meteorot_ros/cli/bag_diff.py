"""`meteorot bag-diff REFERENCE CANDIDATE`: do two runs produce the same meteoroids?

Compares two bags (or a bag and a campaign results folder): every
final-state field per meteoroid (bit for bit, or within --atol/--rtol/
--tolerance; wall_time excluded, it is not reproducible), the trajectories
matched by stamp, the topic counts, and the population statistics with their
bootstrap errors and KS tests on f, v_ej and the tumbling angle. Exit status
0 when the runs agree, 1 when they differ, 2 when an input cannot be
compared (unreadable or truncated bag, different topics).
"""

from __future__ import annotations

import json
import math
import sys

from . import CommandError
from .options import check_option


def register(subparsers):
    p = subparsers.add_parser("bag-diff", help="compare two recorded runs (exit 0 same, 1 differ)",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("reference", metavar="REFERENCE", help="bag folder, .mcap or campaign folder")
    p.add_argument("candidate", metavar="CANDIDATE", help="bag folder, .mcap or campaign folder")
    p.add_argument("--atol", type=float, default=0.0,
                   help="absolute tolerance of every float (default 0: bit for bit)")
    p.add_argument("--rtol", type=float, default=0.0,
                   help="relative tolerance of every float, relative to the reference")
    p.add_argument("--tolerance", action="append", default=[], metavar="NAME=ATOL[,RTOL]",
                   help="tolerance of one final-state field, trajectory quantity (position, "
                        "orientation, linear_velocity, angular_velocity, force, torque) or "
                        "group (pose, twist, wrench); repeatable")
    p.add_argument("--population", action="store_true",
                   help="runs not meant to be identical (another seed, kernel): the verdict is "
                        "the population's (statistics within --z-max errors, KS p >= --alpha)")
    p.add_argument("--z-max", type=float, default=3.0,
                   help="population: largest difference in combined bootstrap errors (3)")
    p.add_argument("--alpha", type=float, default=0.01,
                   help="population: KS significance level (0.01)")
    p.add_argument("--payloads", action="store_true",
                   help="also require every message of every topic (the summary aside) to be "
                        "byte-identical (replayed and re-recorded bags)")
    p.add_argument("--n-bootstrap", type=int, default=None,
                   help="bootstrap resamples (default: what the recorder used, else 1000)")
    p.add_argument("--json", nargs="?", const="-", default=None, metavar="FILE",
                   help="the report as JSON: on stdout instead of the text, or into FILE")
    p.set_defaults(func=bag_diff_command)


def parse_tolerances(atol: float, rtol: float, specs):
    from meteorot_ros.testing import Tolerance, Tolerances
    overrides = []
    for spec in specs:
        name, sep, values = spec.partition("=")
        if not sep or not name:
            raise CommandError(f"--tolerance {spec!r}: expected NAME=ATOL[,RTOL]")
        parts = values.split(",")
        try:
            numbers = [float(x) for x in parts]
        except ValueError:
            raise CommandError(f"--tolerance {spec!r}: not a number") from None
        if len(numbers) not in (1, 2):
            raise CommandError(f"--tolerance {spec!r}: expected NAME=ATOL[,RTOL]")
        overrides.append((name, numbers))
    try:
        return Tolerances(Tolerance(atol, rtol), tuple(
            (name, Tolerance(n[0], n[1] if len(n) == 2 else 0.0)) for name, n in overrides))
    except ValueError as exc:           # a negative tolerance, an unknown field name
        raise CommandError(f"--atol / --rtol / --tolerance: {exc}") from None


def bag_diff_command(args) -> int:
    from meteorot_ros.testing import bag_diff
    tolerances = parse_tolerances(args.atol, args.rtol, args.tolerance)
    if args.n_bootstrap is not None:
        check_option("--n-bootstrap", args.n_bootstrap, "n_bootstrap", "statistics")
        if args.n_bootstrap < 1:
            raise CommandError(f"--n-bootstrap must be >= 1, got {args.n_bootstrap}")
    if not (math.isfinite(args.z_max) and args.z_max > 0.0):
        raise CommandError(f"--z-max must be a positive number, got {args.z_max!r}")
    if not 0.0 < args.alpha < 1.0:
        raise CommandError(f"--alpha must be in (0, 1), got {args.alpha!r}")
    report = bag_diff(args.reference, args.candidate, tolerance=tolerances,
                      population=args.population, payloads=args.payloads, z_max=args.z_max,
                      alpha=args.alpha, n_bootstrap=args.n_bootstrap)
    data = json.dumps(report.as_dict(), indent=1, sort_keys=False)
    if args.json == "-":
        print(data)
    else:
        print(report.format_text())
        if args.json:
            with open(args.json, "w") as handle:
                handle.write(data + "\n")
            print(f"json: {args.json}")
    sys.stdout.flush()
    return 0 if report.agree else 1
