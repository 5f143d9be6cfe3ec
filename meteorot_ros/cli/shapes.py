"""`meteorot shapes generate|render|check`: the shape library.

    meteorot shapes generate [--out DIR] [--seed N] [--directions N] [--irregularity X]
                             [--runs FILE | --windmill-only]
    meteorot shapes render   [--shapes DIR] [--out FILE]
    meteorot shapes check    [--shapes DIR] [--recompute] [--asymmetry]
    meteorot shapes measure  --out FILE [--sets A,B] [--candidates 0-11 | --kept]
                             [--workers N]

`--shapes DIR` (here and on every command that uses shapes, through
`add_shapes_argument`) names a folder whose subfolders are sets of STL, OBJ
or PLY meshes, such as real scans; the default is the shipped library.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .. import resources
from . import CommandError
from .options import check_option


def add_shapes_argument(parser: argparse.ArgumentParser) -> None:
    """The common `--shapes DIR` option (for every command that uses shapes)."""
    parser.add_argument(
        "--shapes", metavar="DIR", type=Path, default=None,
        help="folder whose subfolders are sets of STL/OBJ/PLY meshes "
             "(default: the shipped library, shapes/)")


def shapes_argument(args) -> Path:
    """The shape folder an `add_shapes_argument` parser was given."""
    value = getattr(args, "shapes", None)
    return Path(value) if value is not None else resources.shapes_directory()


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "shapes", help="generate, render and check the shape library",
        description="The meteoroid shape library: 12 fragments, 12 gravel, 12 clay.")
    commands = parser.add_subparsers(dest="shapes_command", metavar="ACTION")
    commands.required = True

    generate = commands.add_parser(
        "generate", help="regenerate the synthetic library (deterministic)")
    generate.add_argument("--out", metavar="DIR", type=Path, default=None,
                          help="output folder (default: the package's shapes/)")
    generate.add_argument("--seed", type=int, default=None,
                          help="generator seed (default: the shipped library's)")
    generate.add_argument("--directions", type=int, default=None,
                          help="flow directions for the asymmetry means (default 300)")
    generate.add_argument("--irregularity", type=float, default=None,
                          help="scale of every departure from the rounded core "
                               "(default: the calibrated library value)")
    runs = generate.add_mutually_exclusive_group()
    runs.add_argument("--runs", metavar="FILE", type=Path, default=None,
                      help="standard runs of the candidates (meteorot shapes measure) that "
                           "gravel is chosen on (default: the shipped "
                           "shapes/candidate_runs.jsonl)")
    runs.add_argument("--windmill-only", action="store_true",
                      help="choose every set on the windmill asymmetry W alone")
    generate.set_defaults(func=_generate)

    render = commands.add_parser("render", help="draw a PNG contact sheet, one row per set")
    add_shapes_argument(render)
    render.add_argument("--out", metavar="FILE", type=Path, default=None,
                        help="PNG file (default: <shapes>/contact_sheet.png)")
    render.set_defaults(func=_render)

    check = commands.add_parser(
        "check", help="validate every mesh; compare the manifest with the files")
    add_shapes_argument(check)
    check.add_argument("--recompute", action="store_true",
                       help="recompute every manifest statistic from the files (slow)")
    check.add_argument("--asymmetry", action="store_true",
                       help="also print the asymmetries of shapes without a manifest")
    check.set_defaults(func=_check)

    measure = commands.add_parser(
        "measure", help="the shadowed standard runs of generated candidates (resumable)",
        description="Measure the four shadowed standard runs (standard_spin.STANDARD_RUNS) "
                    "of generated candidates, one JSON line per candidate appended to FILE "
                    "as each finishes; a rerun skips what FILE already holds.")
    measure.add_argument("--out", metavar="FILE", type=Path, required=True,
                         help="results file (JSON lines), e.g. shapes/candidate_runs.jsonl")
    measure.add_argument("--sets", default="clay,fragments,gravel",
                         help="comma-separated shape sets (default: all three)")
    which = measure.add_mutually_exclusive_group()
    which.add_argument("--candidates", default="0-3", metavar="RANGE",
                       help="candidate numbers per slot, e.g. 0-11 or 4,5 (default 0-3)")
    which.add_argument("--kept", action="store_true",
                       help="only the candidates the shipped library keeps (its manifest)")
    measure.add_argument("--workers", type=int, default=1, help="worker processes")
    measure.set_defaults(func=_measure)


def _generate(args) -> int:
    from meteorot_ros.shape_library import generator as shape_generator
    from meteorot_ros.shape_library import library
    from meteorot_ros.shape_library import sets as shapes

    out = args.out if args.out is not None else resources.shapes_directory()
    seed = shape_generator.DEFAULT_SEED if args.seed is None else args.seed
    directions = shapes.ASYMMETRY_DIRECTIONS if args.directions is None else args.directions
    if directions < 10:
        raise CommandError(f"--directions must be at least 10, got {directions}")
    if seed < 0:
        raise CommandError(f"--seed must be a non-negative integer, got {seed}")

    def progress(record):
        print(f"{record['file']:28s} {record['facets']:6d} facets  "
              f"b/a {record['b_over_a']:.3f}  c/a {record['c_over_a']:.3f}  "
              f"convexity {record['convexity']:.4f}  windmill (diffuse, shadowed) "
              f"{record['windmill']['diffuse_shadowed']:.4f}", flush=True)

    irregularity = (shape_generator.LIBRARY_IRREGULARITY if args.irregularity is None
                    else args.irregularity)
    if not 0.0 < irregularity <= shape_generator.IRREGULARITY_MAX:        # NaN too
        raise CommandError(f"--irregularity must be in (0, {shape_generator.IRREGULARITY_MAX:g}], "
                           f"got {irregularity!r}")
    runs = None
    if not args.windmill_only:
        runs = (args.runs if args.runs is not None
                else resources.shapes_directory() / "candidate_runs.jsonl")
        if not Path(runs).is_file():
            raise CommandError(f"--runs {runs}: no such file (meteorot shapes measure writes it; "
                               "or pass --windmill-only)")
    print(f"choosing {library.CANDIDATES} candidates per shape by windmill asymmetry"
          + ("" if runs is None else
             f", then {', '.join(library.RUN_MATCHED)} on the standard runs in {runs}")
          + " (then a standard spin-up run of each kept shape) ...", flush=True)
    manifest = library.write_library(out, seed, directions=directions,
                                     irregularity=irregularity, candidate_runs=runs,
                                     progress=progress)
    print(f"wrote {manifest}")
    return 0


def _render(args) -> int:
    from meteorot_ros.shape_library import contact_sheet
    from meteorot_ros.shape_library import sets as shapes

    directory = shapes_argument(args)
    sets = shapes.load_bodies(directory, 1.0)
    out = args.out if args.out is not None else directory / shapes.CONTACT_SHEET_NAME
    labels, title = None, ""
    if (directory / shapes.MANIFEST_NAME).is_file():
        from meteorot_ros.shape_library.library import pooled_standard_spins
        records = shapes.read_manifest(directory).shapes
        pooled = pooled_standard_spins(directory)
        if len(pooled) == len(records):
            labels = {r.name: f"S4 {pooled[r.name]:.3f} Hz  W {r.windmill['diffuse_shadowed']:.3f}"
                      for r in records}
            title = ("under each name: pooled standard spin S4 (four shadowed runs, "
                     "shape_library/standard_spin.py) and windmill asymmetry W (diffuse, "
                     "shadowed)")
        elif any(r.standard_spin is not None for r in records):
            labels = {r.name: f"S {r.standard_spin:.3f} Hz  W {r.windmill['diffuse_shadowed']:.3f}"
                      for r in records}
            title = ("under each name: standard spin S (10 cm, M2002-050 diffuse; "
                     "shape_library/standard_spin.py) and windmill asymmetry W (diffuse, shadowed)")
        else:
            labels = {r.name: f"W {r.windmill['diffuse_shadowed']:.4f}" for r in records}
            title = ("windmill asymmetry W (diffuse, shadowed; shape_library/windmill.py) "
                     "under each name")
    contact_sheet.render_contact_sheet(sets, out, labels=labels, title=title)
    print(f"wrote {out}")
    return 0


def _check(args) -> int:
    from meteorot_ros.shape_library import sets as shapes

    directory = shapes_argument(args)
    sets = shapes.validate_shape_sets(directory)  # MeshError -> exit 2
    problems = []
    manifest = None
    if (directory / shapes.MANIFEST_NAME).is_file():
        manifest = shapes.read_manifest(directory)
        problems += shapes.manifest_mismatches(manifest, recompute=args.recompute)
        problems += shapes.range_violations(manifest)
    for name, paths in sets.items():
        print(f"{name}: {len(paths)} shapes")
        for path in paths:
            mesh = shapes.check_mesh_file(path, self_intersection=False)
            stats = shapes.shape_statistics(mesh)
            line = (f"  {path.name:24s} {stats.facets:6d} facets  b/a {stats.b_over_a:.3f}  "
                    f"c/a {stats.c_over_a:.3f}  convexity {stats.convexity:.4f}  "
                    f"crease {stats.crease_index:.2f}  planar {stats.planar_fraction:.2f}")
            if args.asymmetry and manifest is None:
                from meteorot_ros.physics.body import body_from_mesh
                body = body_from_mesh(mesh, 1.0, name=path.stem)
                values = shapes.asymmetries(body)
                line += "  asymmetry " + " ".join(f"{v:.4f}" for v in values.values())
            print(line)
    for problem in problems:
        print(f"problem: {problem}")
    if problems:
        print(f"{len(problems)} problems")
        return 1
    print("all shapes valid" + (", manifest matches" if manifest else ""))
    return 0


def _number_list(text: str) -> list[int]:
    """'0-3' or '4,6,8-9' -> [0, 1, 2, 3] / [4, 6, 8, 9]."""
    numbers = []
    for part in text.split(","):
        low, _, high = part.strip().partition("-")
        try:
            first, last = int(low), int(high or low)
        except ValueError:
            raise CommandError(f"--candidates: {part!r} is not a number or a range like 0-11"
                               ) from None
        if first < 0 or last < first:
            raise CommandError(f"--candidates: {part!r} is not a non-negative ascending range")
        numbers.extend(range(first, last + 1))
    return numbers


def _measure(args) -> int:
    import functools
    import json
    import time

    from meteorot_ros.shape_library import candidate_runs
    from meteorot_ros.shape_library import generator as shape_generator
    from meteorot_ros.shape_library import sets as shapes

    names = [name.strip() for name in args.sets.split(",") if name.strip()]
    unknown = [name for name in names if name not in shape_generator.SET_NAMES]
    if unknown or not names:
        raise CommandError(f"--sets: unknown set(s) {unknown or args.sets!r} (expected "
                           f"{', '.join(shape_generator.SET_NAMES)})")
    if args.kept:
        data = json.loads((resources.shapes_directory() / shapes.MANIFEST_NAME).read_text())
        keys = [(record["set"], int(record["name"][-2:]) - 1, int(record["candidate"]))
                for name in names for record in data["shapes"] if record["set"] == name]
    else:
        numbers = _number_list(args.candidates)
        # candidate-major order: a stopped run has measured every slot equally often
        keys = [(name, index, candidate) for candidate in numbers for name in names
                for index in range(shape_generator.SHAPES_PER_SET)]
    started = time.perf_counter()

    def progress(count, total, record):
        print(f"[{count}/{total}] {record['name']} candidate {record['candidate']}: pooled "
              f"standard spin {record['pooled_standard_spin']:.4g} Hz "
              f"({record['cpu_seconds']:.0f} cpu-s; {time.perf_counter() - started:.0f} s)",
              flush=True)

    check_option("--workers", args.workers, "workers")
    pool = None
    if args.workers > 1:
        from meteorot_ros.population.executors import bounded_pool
        pool = functools.partial(bounded_pool, workers=args.workers,
                                 in_flight=2 * args.workers, ordered=False)
    records = candidate_runs.measure_candidates(
        keys, args.out, pool=pool, table_search=resources.table_search_folders(),
        progress=progress)
    print(f"{args.out}: {len(records)} candidates measured")
    return 0
