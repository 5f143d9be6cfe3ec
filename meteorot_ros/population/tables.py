"""The direction tables a population needs, made ready before it flies.

`needed_shapes` finds which shapes meteoroids [first, first + count) draw
(their generators' first draw, `meteoroid.draw_shape_index`); `prepare`
finds each one's table -- shipped with the package (tables/), or in the
cache -- and builds the missing ones on `workers` spawned processes, into
the cache, reporting every shape to `on_table(shape_name, source)` with
source "shipped", "cached" or "built". `build_library` writes the tables
that ship with the package (`meteorot tables build`).
"""

from __future__ import annotations

from pathlib import Path

from .meteoroid import draw_shape_index


def needed_shapes(seed: int, configuration: int, first: int, count: int,
                  n_shapes: int) -> list[int]:
    """Sorted indices of the shapes that meteoroids first..first+count-1 draw."""
    return sorted({draw_shape_index(seed, configuration, i, n_shapes)
                   for i in range(first, first + count)})


def _source(path: Path, search) -> str:
    return "shipped" if any(path.parent == Path(f) for f in search) else "cached"


def build_table(shape_set: str, path: str, size: float, density: float, shadowing: bool,
                cache_dir, resolution: int, out_dir=None) -> str:
    """Build (or find) one table; in a worker process. Returns its source."""
    from meteorot_ros.physics.body import load_body
    from meteorot_ros.physics.drag import DirectionTable, save_table, table_file_name
    body = load_body(path, size, density, shape_set=shape_set)
    if out_dir is not None:                 # the shipped tables: always a fresh build
        table = DirectionTable.build(body, shadowing, resolution)
        save_table(table.values, Path(out_dir) / table_file_name(
            body.content_hash, shadowing, resolution))
        return "built"
    DirectionTable.for_body(body, shadowing, cache_dir, resolution)
    return "built"


def prepare(shapes, indices, *, size: float, density: float, shadowing: bool,
            resolution: int, cache_dir=None, search=(), workers: int = 1,
            on_table=None) -> dict:
    """Make the tables of shapes[i] for i in indices ready; {source: count}."""
    from meteorot_ros.physics.body import load_body
    from meteorot_ros.physics.drag import DirectionTable
    counts = {"shipped": 0, "cached": 0, "built": 0}
    missing = []
    for i in indices:
        shape_set, path = shapes[i]
        body = load_body(path, size, density, shape_set=shape_set)
        found = DirectionTable.find(body, shadowing, cache_dir, resolution, search)
        if found is None:
            missing.append(i)
            continue
        source = _source(found[0], search)
        counts[source] += 1
        if on_table:
            on_table(Path(path).stem, source)
    tasks = [(i, (shapes[i][0], str(shapes[i][1]), size, density, shadowing, cache_dir,
                  resolution)) for i in missing]
    for i, source in _run(build_table, tasks, workers):
        counts[source] += 1
        if on_table:
            on_table(Path(shapes[i][1]).stem, source)
    return counts


def build_library(shapes, out_dir, *, shadowing: bool, resolution: int,
                  density: float = 1600.0, workers: int = 1, on_table=None) -> list[Path]:
    """Fresh builds of every shape's table into out_dir (the shipped tables; one
    table serves every size)."""
    tasks = [(i, (shape_set, str(path), 1.0, density, shadowing, None, resolution,
                  str(out_dir)))
             for i, (shape_set, path) in enumerate(shapes)]
    for i, _ in _run(build_table, tasks, workers):
        if on_table:
            on_table(Path(shapes[i][1]).stem)
    return sorted(Path(out_dir).glob("*.npy"))


def _run(function, tasks, workers: int):
    if workers <= 1 or len(tasks) <= 1:
        for key, args in tasks:
            yield key, function(*args)
        return
    from .executors import bounded_pool
    yield from bounded_pool(function, tasks, min(workers, len(tasks)), in_flight=workers,
                            ordered=False)
