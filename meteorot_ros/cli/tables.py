"""`meteorot tables build`: the direction tables that ship with the package.

    meteorot tables build [--out DIR] [--workers W]

Builds, from the current code, the table of every shape of the library
(shapes/, with shadowing, the default resolution; one table serves every
size) into DIR (default: the source tree's tables/), removes every other
table file there (other code, shapes or versions), and writes
DIR/manifest.json (file, shape, sha256, the code digest and the name
digest in the file names, library versions). `meteorot run` and campaigns find these files
before their cache (physics/drag.py: the file name is the table's whole key),
and test/physics/test_shipped_tables.py rebuilds the cheapest ones and
compares them byte for byte.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path


def register(subparsers):
    p = subparsers.add_parser("tables", help="build the direction tables shipped with the package",
                              description=__doc__.split("\n\n")[2])
    sub = p.add_subparsers(dest="action", metavar="ACTION")
    sub.required = True
    b = sub.add_parser("build", help="build every library shape's table into tables/")
    b.add_argument("--out", metavar="DIR", help="output folder (default: the package's tables/)")
    b.add_argument("--workers", type=int, default=2, help="build processes (default 2)")
    b.set_defaults(func=build_command)


def manifest(folder: Path, entries: list[dict]) -> dict:
    from importlib import metadata
    import numpy
    import trimesh
    from meteorot_ros.physics.drag import TABLE_VERSION
    from meteorot_ros.physics.table_digest import table_build_digest, table_name_digest
    return {
        "generated_by": "meteorot tables build",
        "table_version": TABLE_VERSION,
        "table_build_digest": table_build_digest(),
        "table_name_digest": table_name_digest(),
        "versions": {"numpy": numpy.__version__, "trimesh": trimesh.__version__,
                     "embreex": metadata.version("embreex")},
        "tables": entries,
    }


def build_command(args) -> int:
    from tqdm import tqdm

    from meteorot_ros.cli.options import check_option

    from meteorot_ros.physics.body import load_body
    from meteorot_ros.physics.drag import DEFAULT_TABLE_RESOLUTION, table_file_name
    from meteorot_ros.population.tables import build_library
    from meteorot_ros.resources import tables_directory
    from meteorot_ros.shape_library.sets import shape_sets
    check_option("--workers", args.workers, "workers")
    out = Path(args.out) if args.out else tables_directory()
    library = shape_sets(None)
    shapes = [(s, Path(p)) for s in sorted(library) for p in sorted(library[s])]
    out.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    with tqdm(total=len(shapes), desc="building direction tables", unit="table") as bar:
        build_library(shapes, out, shadowing=True, resolution=DEFAULT_TABLE_RESOLUTION,
                      workers=args.workers, on_table=lambda name: bar.update(1))
    entries, keep = [], set()
    for shape_set, path in shapes:
        body = load_body(path, 1.0, shape_set=shape_set)
        name = table_file_name(body.content_hash, True, DEFAULT_TABLE_RESOLUTION)
        keep.add(name)
        entries.append({"file": name, "shape": f"{shape_set}/{path.name}",
                        "facets": body.facet_count, "shadowing": True,
                        "resolution": DEFAULT_TABLE_RESOLUTION,
                        "sha256": hashlib.sha256((out / name).read_bytes()).hexdigest()})
    removed = [p for p in out.glob("*.npy") if p.name not in keep]
    for p in removed:
        p.unlink()
    (out / "manifest.json").write_text(json.dumps(manifest(out, entries), indent=1) + "\n")
    total = sum((out / e["file"]).stat().st_size for e in entries)
    print(f"meteorot tables: {len(entries)} tables ({total / 2**20:.1f} MiB) in {out} "
          f"after {time.monotonic() - started:.0f} s; {len(removed)} other files removed")
    return 0
