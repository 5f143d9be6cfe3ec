"""The shipped shape library: which generated candidates it keeps, and its files.

The three sets must keep their character (generator.py) and yet spin alike:
the paper finds the median spin frequencies of its three sets of scanned
rocks within 30 % of each other in every configuration. A set of 12 shapes
drawn at random does not do that by itself: the windmill asymmetry W
(windmill.py), which predicts a shape's spin-up, spreads over a factor of
ten within a set, so 12 draws give set medians that differ by a factor of
two by chance alone, and the sets' own geometry shifts them further.

So every shape slot (its target axis ratios and volume) is generated as
`CANDIDATES` candidates, and the library keeps, per set, the candidates whose
W best match the same 12 quantiles of the pooled candidate distribution
(an assignment of quantiles to slots that minimises the total |log W -
log target|, then in each slot the nearest candidate). The sets then have
nearly the same distribution of W by construction, and whether that makes
them spin alike is measured by the study, not assumed
(docs/reference/shape_library.md). The selection uses W without
self-shadowing (pure numpy facet sums, no ray casting, so the choice is reproducible bit for bit on any
machine); the manifest reports W with and without it.

W alone leaves gravel spinning slower than the other sets
(docs/reference/shape_library.md, docs/studies/shape_selection_experiment.md),
so the sets in `RUN_MATCHED` are chosen a second way: from `RUN_MATCHED[set]` candidates per slot, on the
four shadowed standard runs (standard_spin.STANDARD_RUNS) that
`meteorot shapes measure` recorded in shapes/candidate_runs.jsonl, matched
run by run to the W-chosen shapes of the other sets (`select_matching_runs`);
candidates outside their set's declared ranges are never chosen. The runs
are read, not recomputed, so the choice is as reproducible as the records
(each names the sha256 of the file it was measured on, checked here).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from meteorot_ros.physics.body import body_from_mesh

from . import generator
from . import sets as _shapes
from .generator import shape_comment
from .meshes import ply_bytes
from .standard_spin import STANDARD_RUNS, standard_spin
from .windmill import windmill_asymmetries

CANDIDATES = 4                 # candidates generated per shape slot
SELECTION_AZIMUTHS = 72       # the W grid of the selection (the manifest's)
SELECTION_INTERACTION = "diffuse"
RUN_MATCHED = {"gravel": 8}   # sets chosen on the standard runs: candidates per slot


def selection_windmill(shape: generator.GeneratedShape) -> float:
    """W of a generated shape as the selection sees it (diffuse, unshadowed)."""
    body = body_from_mesh(shape.trimesh(), 1.0, name=shape.name, shape_set=shape.shape_set)
    return windmill_asymmetries(body, shadowing=False,
                                azimuths=SELECTION_AZIMUTHS)[SELECTION_INTERACTION]


def shape_standard_spin(shape: generator.GeneratedShape) -> float:
    """The standard spin frequency S [Hz] of a generated shape (standard_spin.py),
    recorded per kept shape: a measured predictor of its spin, not (yet) the
    selection's measure (docs/reference/shape_library.md)."""
    body = body_from_mesh(shape.trimesh(), 1.0, name=shape.name, shape_set=shape.shape_set)
    return standard_spin(body)


def select(windmills: dict[str, np.ndarray], level: float = 1.0) -> dict[str, list[int]]:
    """{set: (slots, candidates) W} -> {set: chosen candidate per slot}.

    The 12 targets are the pooled candidates' log-W quantiles at (j + 0.5) / 12,
    times `level` (the library's calibrated windmill level, generator.WINDMILL_LEVEL);
    per set, slots are assigned to targets by `linear_sum_assignment` on the
    cost min over candidates |log W - log target|, then each slot keeps its
    candidate nearest its target (ties: the lower candidate index).
    """
    logs = {name: np.log(np.asarray(values, dtype=float)) for name, values in windmills.items()}
    pooled = np.sort(np.concatenate([v.ravel() for v in logs.values()]))
    slots = next(iter(logs.values())).shape[0]
    if not (np.isfinite(level) and level > 0.0):
        raise ValueError(f"windmill level must be positive and finite, got {level!r}")
    targets = np.quantile(pooled, (np.arange(slots) + 0.5) / slots) + np.log(level)
    chosen = {}
    for name, values in logs.items():
        distance = np.abs(values[:, None, :] - targets[None, :, None])   # slot, target, cand
        rows, columns = linear_sum_assignment(distance.min(axis=2))
        target_of = dict(zip(rows.tolist(), columns.tolist()))
        chosen[name] = [int(np.argmin(distance[slot, target_of[slot]]))
                        for slot in range(slots)]
    return chosen


def select_matching_runs(reference: np.ndarray, candidates: np.ndarray,
                         weights) -> list[int]:
    """Choose one candidate per slot so that a set's standard runs match a reference's.

    `reference`: (shapes, runs) standard-run spins [Hz] of the shapes to match;
    `candidates`: (slots, candidates, runs) those of one set's candidates, NaN
    where a candidate may not be chosen (not measured, or outside its set's
    ranges). The targets are, per run, the reference's log-spin quantiles at
    (j + 0.5) / slots; the cost of a candidate for target j is the
    `weights`-weighted mean over runs of |log spin - log target|; slots are
    assigned to targets by `linear_sum_assignment` on each slot's cheapest
    candidate, then each slot keeps that candidate (ties: the lower index).
    """
    reference = np.log(np.asarray(reference, dtype=float))
    values = np.log(np.asarray(candidates, dtype=float))
    weights = np.asarray(weights, dtype=float)
    if reference.ndim != 2 or values.ndim != 3 or reference.shape[1] != values.shape[2] \
            or weights.shape != (reference.shape[1],):
        raise ValueError(f"shapes do not fit: reference {reference.shape}, candidates "
                         f"{values.shape}, weights {weights.shape}")
    if not np.all(np.isfinite(reference)):
        raise ValueError("every reference spin must be positive and finite")
    slots = values.shape[0]
    allowed = np.all(np.isfinite(values), axis=2)
    empty = [slot for slot in range(slots) if not allowed[slot].any()]
    if empty:
        raise ValueError(f"slots {empty} have no eligible candidate")
    targets = np.quantile(reference, (np.arange(slots) + 0.5) / slots, axis=0)  # (j, runs)
    distance = np.abs(values[:, None, :, :] - targets[None, :, None, :])      # slot, j, c, r
    cost = np.where(allowed[:, None, :], (distance @ weights) / weights.sum(), np.inf)
    rows, columns = linear_sum_assignment(cost.min(axis=2))
    target_of = dict(zip(rows.tolist(), columns.tolist()))
    return [int(np.argmin(cost[slot, target_of[slot]])) for slot in range(slots)]


def pooled_standard_spins(directory) -> dict[str, float]:
    """{shape name: pooled standard spin S4 [Hz]} of a library manifest's shapes
    that carry one (write_library(candidate_runs=...)); {} for older manifests."""
    raw = json.loads((Path(directory) / _shapes.MANIFEST_NAME).read_text())
    return {r["name"]: float(r["pooled_standard_spin"]) for r in raw["shapes"]
            if "pooled_standard_spin" in r}


def _record_runs(records: dict, key, seed: int, irregularity: float) -> list[float]:
    """The four standard-run spins of a candidate, from checked records."""
    record = records.get(key)
    if record is None:
        set_name, index, candidate = key
        raise ValueError(
            f"no standard runs recorded for {set_name}_{index + 1:02d} candidate {candidate}; "
            f"measure them: meteorot shapes measure --sets {set_name} --candidates "
            f"{candidate} --out shapes/candidate_runs.jsonl")
    found = (record["seed"], record["irregularity"], record["generator_version"])
    if found != (seed, irregularity, generator.GENERATOR_VERSION):
        raise ValueError(f"standard runs of {key} were measured for (seed, irregularity, "
                         f"generator) {found}, not {(seed, irregularity, generator.GENERATOR_VERSION)}")
    return [float(record["runs"][run.name]) for run in STANDARD_RUNS]


def select_on_runs(choice: dict, records: dict, seed: int = generator.DEFAULT_SEED,
                   irregularity: float = generator.LIBRARY_IRREGULARITY,
                   matched: dict = RUN_MATCHED) -> dict[str, list[int]]:
    """`choice` with the sets in `matched` ({set: candidates per slot}) rechosen
    on their standard runs (`records`: candidate_runs.read_candidate_runs) to
    match the runs of the other sets' chosen shapes."""
    from .candidate_runs import candidate_range_violations
    weights = [run.weight for run in STANDARD_RUNS]
    reference = [_record_runs(records, (name, index, int(choice[name][index])), seed, irregularity)
                 for name in generator.SET_NAMES if name not in matched
                 for index in range(generator.SHAPES_PER_SET)]
    chosen = {name: [int(c) for c in choice[name]] for name in generator.SET_NAMES}
    for name, count in matched.items():
        values = np.full((generator.SHAPES_PER_SET, count, len(STANDARD_RUNS)), np.nan)
        for index in range(generator.SHAPES_PER_SET):
            for candidate in range(count):
                if not candidate_range_violations(name, index, candidate, seed, irregularity):
                    values[index, candidate] = _record_runs(records, (name, index, candidate),
                                                            seed, irregularity)
        chosen[name] = select_matching_runs(np.array(reference), values, weights)
    return chosen


def plan(seed: int = generator.DEFAULT_SEED,
         irregularity: float = generator.LIBRARY_IRREGULARITY,
         level: float = generator.WINDMILL_LEVEL, progress=None):
    """Generate every candidate; returns ({set: chosen candidate per slot},
    {set: (slots, candidates) selection W})."""
    windmills = {}
    for name in generator.SET_NAMES:
        values = np.empty((generator.SHAPES_PER_SET, CANDIDATES))
        for index in range(generator.SHAPES_PER_SET):
            for candidate in range(CANDIDATES):
                shape = generator.generate_shape(name, index, seed, irregularity, candidate)
                values[index, candidate] = selection_windmill(shape)
                if progress is not None:
                    progress(name, index, candidate)
        windmills[name] = values
    return select(windmills, level), windmills


def write_library(out_dir, seed: int = generator.DEFAULT_SEED, *,
                  directions: int = _shapes.ASYMMETRY_DIRECTIONS,
                  irregularity: float = generator.LIBRARY_IRREGULARITY,
                  level: float = generator.WINDMILL_LEVEL,
                  choice: dict | None = None, candidate_runs=None,
                  progress=None) -> Path:
    """Generate the 36 shapes into out_dir/<set>/<name>.ply and write the
    manifest (out_dir/manifest.json). `choice` ({set: candidate per slot})
    skips the selection (it is recorded in the manifest). `candidate_runs`
    (a `meteorot shapes measure` results file) rechooses the `RUN_MATCHED`
    sets on their standard runs and puts every shape's runs in the manifest;
    without it every set is chosen on W. Returns the manifest path."""
    from .candidate_runs import read_candidate_runs
    out_dir = Path(out_dir)
    irregularity = generator.check_irregularity(irregularity)
    selection = None
    if choice is None:
        choice, selection = plan(seed, irregularity, level)
    records = read_candidate_runs(candidate_runs) if candidate_runs is not None else None
    matched = {}
    if records is not None:
        choice = select_on_runs(choice, records, seed, irregularity)
        matched = RUN_MATCHED
    shape_records = []
    for shape_set in generator.SET_NAMES:
        folder = out_dir / shape_set
        folder.mkdir(parents=True, exist_ok=True)
        for index in range(generator.SHAPES_PER_SET):
            candidate = int(choice[shape_set][index])
            shape = generator.generate_shape(shape_set, index, seed, irregularity, candidate)
            path = folder / f"{shape.name}.ply"
            data = ply_bytes(shape.vertices, shape.faces,
                             shape_comment(shape, seed, irregularity, candidate))
            path.write_bytes(data)
            record = _shapes.describe_shape(path, shape_set=shape_set,
                                            directions=directions, root=out_dir)
            record["candidate"] = candidate
            if selection is not None and candidate < selection[shape_set].shape[1]:
                record["selection_windmill"] = float(f"{selection[shape_set][index, candidate]:.6g}")
            record["standard_spin"] = float(f"{shape_standard_spin(shape):.6g}")
            if records is not None:
                measured = records[(shape_set, index, candidate)]
                if measured["sha256"] != hashlib.sha256(data).hexdigest():
                    raise ValueError(f"{shape.name} candidate {candidate}: its recorded "
                                     "standard runs were measured on other bytes")
                record["standard_runs"] = dict(measured["runs"])
                record["pooled_standard_spin"] = measured["pooled_standard_spin"]
            shape_records.append(record)
            if progress is not None:
                progress(record)
    manifest = _shapes.build_manifest(shape_records, seed=seed, directions=directions,
                                      descriptions=generator.SET_DESCRIPTIONS)
    manifest["generator_version"] = generator.GENERATOR_VERSION
    manifest["irregularity"] = {"value": irregularity, "windmill_level": float(level),
                                "calibration": generator.IRREGULARITY_CALIBRATION}
    manifest["selection"] = {"candidates": CANDIDATES, "interaction": SELECTION_INTERACTION,
                             "shadowing": False, "azimuths": SELECTION_AZIMUTHS}
    if matched:
        manifest["selection"]["run_matched"] = {
            name: {"candidates": count, "measure": "the four shadowed standard runs "
                   "(standard_spin.STANDARD_RUNS), matched to the other sets' chosen shapes",
                   "records": Path(candidate_runs).name}
            for name, count in matched.items()}
    path = out_dir / _shapes.MANIFEST_NAME
    path.write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    return path
