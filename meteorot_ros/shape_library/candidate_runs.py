"""The shadowed standard runs of generated candidates, measured once and kept.

Choosing a library on the pooled standard spin (standard_spin.py,
`STANDARD_RUNS`) needs the four runs of every candidate it may choose from:
one to three core-minutes per candidate (measured 33-178 cpu-s: one
shadowed direction table, 240 flights). This module measures candidates
and appends one JSON line per candidate to a results file as each
finishes (flushed and synced), so a
stopped measurement resumes where it stopped and its results can ship with
the library (`shapes/candidate_runs.jsonl`) for the selection to reproduce
from. Each record is computed from the candidate's PLY bytes, exactly what
the library would write, so a recorded run belongs to the file that ships.

A record's runs depend only on (set, index, candidate, seed, irregularity,
generator version) and the package's physics, never on the number of
workers or the order in which they finish; `read_candidate_runs` returns
records sorted by key. A kept shape's table ships (tables/), so its record
reproduces bit for bit on any CPU (physics/fixed_order.py); another
candidate's table is ray cast here by embree in single precision, which on
another instruction set might decide a grazing ray differently.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
from pathlib import Path

import trimesh

from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.physics.drag import DirectionTable

from . import generator
from .meshes import ply_bytes
from .standard_spin import STANDARD_RUNS, pooled_standard_spin, standard_spins


def candidate_key(shape_set: str, index: int, candidate: int) -> tuple[str, int, int]:
    """A checked (set, slot index, candidate) key."""
    if shape_set not in generator.SET_NAMES:
        raise ValueError(f"unknown shape set {shape_set!r} (expected one of "
                         f"{generator.SET_NAMES})")
    if not 0 <= int(index) < generator.SHAPES_PER_SET:
        raise ValueError(f"shape index must be in 0..{generator.SHAPES_PER_SET - 1}, "
                         f"got {index!r}")
    if int(candidate) < 0:
        raise ValueError(f"candidate must be a non-negative integer, got {candidate!r}")
    return shape_set, int(index), int(candidate)


def candidate_file_bytes(shape_set: str, index: int, candidate: int,
                         seed: int = generator.DEFAULT_SEED,
                         irregularity: float = generator.LIBRARY_IRREGULARITY) -> bytes:
    """The PLY bytes the library writes for this candidate (generator.shape_comment)."""
    shape = generator.generate_shape(shape_set, index, seed, irregularity, candidate)
    return ply_bytes(shape.vertices, shape.faces,
                     generator.shape_comment(shape, seed, irregularity, candidate))


def candidate_mesh(shape_set: str, index: int, candidate: int,
                   seed: int = generator.DEFAULT_SEED,
                   irregularity: float = generator.LIBRARY_IRREGULARITY):
    """(PLY bytes, the mesh read back from them) of a candidate."""
    data = candidate_file_bytes(shape_set, index, candidate, seed, irregularity)
    return data, trimesh.load(io.BytesIO(data), file_type="ply", process=False)


def candidate_range_violations(shape_set: str, index: int, candidate: int,
                               seed: int = generator.DEFAULT_SEED,
                               irregularity: float = generator.LIBRARY_IRREGULARITY
                               ) -> list[str]:
    """Every statistic of a candidate outside its set's declared ranges
    (sets.SET_RANGES, COMMON_RANGES), as the manifest would round it: a
    library may only keep candidates with none."""
    from . import sets as _shapes
    shape_set, index, candidate = candidate_key(shape_set, index, candidate)
    stats = _shapes.shape_statistics(candidate_mesh(shape_set, index, candidate, seed,
                                                    irregularity)[1])
    values = {"facets": stats.facets, "volume_cm3": float(f"{stats.volume:.6g}"),
              **{key: float(f"{getattr(stats, key):.4g}") for key in
                 ("b_over_a", "c_over_a", "convexity", "crease_index", "planar_fraction")}}
    ranges = {**_shapes.COMMON_RANGES, **_shapes.SET_RANGES[shape_set]}
    return [f"{shape_set}_{index + 1:02d} candidate {candidate}: {key} = {values[key]} "
            f"outside [{low}, {high}]" for key, (low, high) in ranges.items()
            if not low <= values[key] <= high]


def measure_candidate(shape_set: str, index: int, candidate: int,
                      seed: int = generator.DEFAULT_SEED,
                      irregularity: float = generator.LIBRARY_IRREGULARITY,
                      runs=STANDARD_RUNS, table_search=()) -> dict:
    """One candidate's record: its file digest and the medians of its standard runs.

    `table_search`: read-only folders holding shadowed tables (the shipped
    `tables/`); a candidate whose table is not there gets one built in memory.
    """
    shape_set, index, candidate = candidate_key(shape_set, index, candidate)
    started = time.process_time()
    data, mesh = candidate_mesh(shape_set, index, candidate, seed, irregularity)
    name = f"{shape_set}_{index + 1:02d}"
    body = body_from_mesh(mesh, 1.0, name=name, shape_set=shape_set,
                          source=f"{name} candidate {candidate}")
    found = DirectionTable.find(body, True, search=table_search) if table_search else None
    if found is not None:
        table = DirectionTable(body.content_hash, True, found[1].shape[1] - 3, found[1])
    else:
        table = DirectionTable.build(body, shadowing=True)
    spins = standard_spins(body, table, runs)
    return {
        "set": shape_set, "index": index, "candidate": candidate, "name": name,
        "seed": int(seed), "irregularity": float(irregularity),
        "generator_version": generator.GENERATOR_VERSION,
        "sha256": hashlib.sha256(data).hexdigest(), "facets": int(len(mesh.faces)),
        "runs": {run: float(f"{value:.6g}") for run, value in spins.items()},
        "pooled_standard_spin": float(f"{pooled_standard_spin(spins, runs):.6g}"),
        "cpu_seconds": round(time.process_time() - started, 1),
    }


def read_candidate_runs(path) -> dict[tuple[str, int, int], dict]:
    """{(set, index, candidate): record} from a results file, sorted by key.

    A truncated last line (a measurement killed while writing) is ignored;
    any other unreadable line is an error naming its line number."""
    path = Path(path)
    records = {}
    if not path.exists():
        return records
    lines = path.read_text().splitlines()
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError as error:
            if number == len(lines):
                break
            raise ValueError(f"{path}, line {number}: not a JSON record ({error})") from None
        key = candidate_key(record["set"], record["index"], record["candidate"])
        records[key] = record
    return dict(sorted(records.items()))


def _drop_partial_line(path: Path) -> None:
    """Cut a line left unfinished by a killed measurement, so appends stay whole."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with path.open("r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)


def _measure_task(key, seed, irregularity, table_search, runs):
    return measure_candidate(*key, seed=seed, irregularity=irregularity,
                             table_search=table_search, runs=runs)


def measure_candidates(keys, path, *, pool=None,
                       seed: int = generator.DEFAULT_SEED,
                       irregularity: float = generator.LIBRARY_IRREGULARITY,
                       table_search=(), runs=STANDARD_RUNS, progress=None) -> dict:
    """Measure every key not yet in the results file `path`, appending as each
    finishes; returns all records of the file (read_candidate_runs).

    `pool(function, tasks)`, if given, runs the (key, args) tasks elsewhere and
    yields (key, function(*args)) as they finish, in any order (the CLI passes
    population.executors.bounded_pool); by default they run here, in order.

    Records already there must have been measured with the same seed,
    irregularity, generator version and runs, else this refuses to mix them."""
    path = Path(path)
    keys = [candidate_key(*key) for key in keys]
    done = read_candidate_runs(path)
    expected = {"seed": int(seed), "irregularity": float(irregularity),
                "generator_version": generator.GENERATOR_VERSION,
                "runs": sorted(run.name for run in runs)}
    for key, record in done.items():
        found = {**{field: record.get(field) for field in expected},
                 "runs": sorted(record.get("runs", {}))}
        mismatch = {field: value for field, value in found.items() if value != expected[field]}
        if mismatch:
            raise ValueError(f"{path}: record {key} was measured with {mismatch}, not "
                             f"{ {field: expected[field] for field in mismatch} }; "
                             "use another file")
    todo = [key for key in dict.fromkeys(keys) if key not in done]
    table_search = tuple(str(folder) for folder in table_search)
    path.parent.mkdir(parents=True, exist_ok=True)
    _drop_partial_line(path)
    tasks = [(key, (key, seed, irregularity, table_search, runs)) for key in todo]
    if pool is None:
        results = ((key, _measure_task(*args)) for key, args in tasks)
    else:
        results = pool(_measure_task, tasks)
    with path.open("a") as out:
        for count, (key, record) in enumerate(results, start=1):
            out.write(json.dumps(record, sort_keys=True) + "\n")
            out.flush()
            os.fsync(out.fileno())
            if progress is not None:
                progress(count, len(todo), record)
    return read_candidate_runs(path)
