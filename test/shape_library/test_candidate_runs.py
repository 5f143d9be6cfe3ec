"""The shadowed standard runs of generated candidates (standard_spin.STANDARD_RUNS,
candidate_runs.py) and the selection that matches a set's runs to a reference's
(library.select_matching_runs)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from meteorot_ros import resources
from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.physics.drag import DirectionTable
from meteorot_ros.shape_library import candidate_runs, library
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh, sphere_mesh
from meteorot_ros.shape_library.standard_spin import (STANDARD_RUNS, StandardRun,
                                                      pooled_standard_spin, standard_spins)

SHORT_RUN = (StandardRun("diffuse_10cm", 0.1, "diffuse", 2, 1.0),)


def kept_gravel(index: int = 0) -> tuple[str, int, int]:
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    record = next(r for r in manifest["shapes"] if r["name"] == f"gravel_{index + 1:02d}")
    return "gravel", index, int(record["candidate"])


def test_the_runs_weigh_as_the_study_configurations_do():
    # 6 of 18 configurations are 10 cm; the 12 at 1 cm and 1 mm stand on the 1 cm runs
    weights = {run.name: run.weight for run in STANDARD_RUNS}
    assert sum(weights.values()) == pytest.approx(1.0)
    assert weights["diffuse_10cm"] + weights["specular_10cm"] == pytest.approx(6 / 18)
    assert weights["diffuse_1cm"] + weights["specular_1cm"] == pytest.approx(12 / 18)
    assert {run.interaction for run in STANDARD_RUNS} == {"diffuse", "specular"}


def test_the_pooled_spin_is_the_weighted_geometric_mean():
    spins = {"diffuse_10cm": 0.1, "specular_10cm": 0.4, "diffuse_1cm": 2.0, "specular_1cm": 8.0}
    expected = math.exp((math.log(0.1) + math.log(0.4)) / 6 + (math.log(2.0) + math.log(8.0)) / 3)
    assert pooled_standard_spin(spins) == pytest.approx(expected, rel=1e-14)
    assert pooled_standard_spin(dict.fromkeys(spins, 0.3)) == pytest.approx(0.3, rel=1e-14)
    with pytest.raises(ValueError, match="missing"):
        pooled_standard_spin({"diffuse_10cm": 0.1})
    with pytest.raises(ValueError, match="positive"):
        pooled_standard_spin({**spins, "specular_1cm": 0.0})


def test_a_shadowed_run_spins_a_rock_and_not_a_sphere():
    runs = (StandardRun("diffuse_10cm", 0.1, "diffuse", 4, 1.0),)
    rock = body_from_mesh(perturbed_icosphere_mesh(seed=3), 1.0)
    sphere = body_from_mesh(sphere_mesh(4), 1.0)
    rock_spin = standard_spins(rock, DirectionTable.build(rock, shadowing=True), runs)
    sphere_spin = standard_spins(sphere, DirectionTable.build(sphere, shadowing=True), runs)
    assert 0.01 < rock_spin["diffuse_10cm"] < 10.0
    assert sphere_spin["diffuse_10cm"] < 1e-2 * rock_spin["diffuse_10cm"]
    with pytest.raises(ValueError, match="shadowed direction table"):
        standard_spins(rock, DirectionTable.build(rock, shadowing=False), runs)
    with pytest.raises(ValueError, match="shadowed direction table"):
        standard_spins(rock, DirectionTable.build(sphere, shadowing=True), runs)


def test_measurements_append_resume_and_refuse_to_mix(tmp_path):
    path = tmp_path / "runs.jsonl"
    key = kept_gravel()
    search = (resources.tables_directory(),)
    records = candidate_runs.measure_candidates([key], path, runs=SHORT_RUN,
                                                table_search=search)
    record = records[key]
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    # measured on the bytes the library ships
    assert record["sha256"] == next(r["sha256"] for r in manifest["shapes"]
                                    if r["name"] == "gravel_01")
    assert set(record["runs"]) == {"diffuse_10cm"} and record["runs"]["diffuse_10cm"] > 0
    lines = path.read_text()
    # a rerun measures nothing new
    assert candidate_runs.measure_candidates([key], path, runs=SHORT_RUN,
                                             table_search=search) == records
    assert path.read_text() == lines
    # a line cut by a kill is ignored on read and dropped before the next append
    path.write_text(lines + '{"set": "gravel", "ind')
    assert candidate_runs.read_candidate_runs(path) == records
    candidate_runs.measure_candidates([key], path, runs=SHORT_RUN, table_search=search)
    assert path.read_text() == lines
    with pytest.raises(ValueError, match="seed"):
        candidate_runs.measure_candidates([key], path, seed=7, runs=SHORT_RUN)
    with pytest.raises(ValueError, match="runs"):
        candidate_runs.measure_candidates([key], path)
    path.write_text('not json\n' + lines)
    with pytest.raises(ValueError, match="line 1"):
        candidate_runs.read_candidate_runs(path)
    with pytest.raises(ValueError, match="unknown shape set"):
        candidate_runs.measure_candidates([("basalt", 0, 0)], tmp_path / "other.jsonl")


def test_a_pool_finishing_in_any_order_gives_the_same_records(tmp_path):
    keys = [kept_gravel(0), kept_gravel(1)]
    search = (resources.tables_directory(),)
    in_order = candidate_runs.measure_candidates(keys, tmp_path / "a.jsonl", runs=SHORT_RUN,
                                                 table_search=search)

    def backwards(function, tasks):                 # a pool whose last task ends first
        return ((key, function(*args)) for key, args in reversed(tasks))
    reversed_pool = candidate_runs.measure_candidates(keys, tmp_path / "b.jsonl",
                                                      runs=SHORT_RUN, table_search=search,
                                                      pool=backwards)
    strip = lambda records: {k: {f: v for f, v in r.items() if f != "cpu_seconds"}
                             for k, r in records.items()}
    assert list(reversed_pool) == keys == list(in_order)
    assert strip(reversed_pool) == strip(in_order)


def test_selection_matches_each_run_to_the_reference_quantiles():
    rng = np.random.default_rng(4)
    reference = np.exp(rng.normal(0.0, 1.0, size=(24, 3)))
    slots, weights = 12, np.array([1.0, 2.0, 3.0])
    targets = np.exp(np.quantile(np.log(reference), (np.arange(slots) + 0.5) / slots, axis=0))
    candidates = np.exp(rng.normal(0.0, 1.0, size=(slots, 5, 3)))
    # one candidate per slot sits exactly on a target, in a shuffled order
    order = rng.permutation(slots)
    exact = rng.integers(0, 5, size=slots)
    candidates[np.arange(slots), exact] = targets[order]
    assert library.select_matching_runs(reference, candidates, weights) == exact.tolist()
    # an ineligible candidate is never chosen
    candidates[0, exact[0]] = np.nan
    assert library.select_matching_runs(reference, candidates, weights)[0] != exact[0]
    candidates[0] = np.nan
    with pytest.raises(ValueError, match=r"slots \[0\]"):
        library.select_matching_runs(reference, candidates, weights)
    with pytest.raises(ValueError, match="do not fit"):
        library.select_matching_runs(reference, candidates, weights[:2])


def test_the_measure_command_names_bad_arguments(tmp_path, capsys):
    from meteorot_ros.cli import main
    out = str(tmp_path / "runs.jsonl")
    assert main(["shapes", "measure", "--out", out, "--candidates", "3-1"]) == 2
    assert "'3-1'" in capsys.readouterr().err
    assert main(["shapes", "measure", "--out", out, "--candidates", "x"]) == 2
    assert "'x' is not a number" in capsys.readouterr().err
    assert main(["shapes", "measure", "--out", out, "--sets", "gravel,basalt"]) == 2
    assert "basalt" in capsys.readouterr().err
    assert not (tmp_path / "runs.jsonl").exists()
    # generate refuses a missing records file before it writes anything
    library_out = tmp_path / "library"
    assert main(["shapes", "generate", "--out", str(library_out),
                 "--runs", str(tmp_path / "none.jsonl")]) == 2
    assert "none.jsonl: no such file" in capsys.readouterr().err
    assert not library_out.exists()


def test_range_checks_of_candidates_agree_with_the_manifest():
    # a kept shape is inside its ranges, as the manifest says; a candidate's
    # statistics are those describe_shape writes
    from meteorot_ros.shape_library import sets as shapes
    manifest = shapes.read_manifest()
    assert candidate_runs.candidate_range_violations(*kept_gravel()) == []
    record = manifest.records("gravel")[0]
    data, mesh = candidate_runs.candidate_mesh(*kept_gravel())
    stats = shapes.shape_statistics(mesh)
    assert float(f"{stats.crease_index:.4g}") == record.crease_index
    assert float(f"{stats.volume:.6g}") == record.volume_cm3
    # and one outside a (narrowed) range is named with its value
    ranges = {**shapes.SET_RANGES["gravel"], "crease_index": [0.3, record.crease_index / 2]}
    import unittest.mock
    with unittest.mock.patch.dict(shapes.SET_RANGES, {"gravel": ranges}):
        assert candidate_runs.candidate_range_violations(*kept_gravel()) == [
            f"gravel_01 candidate {kept_gravel()[2]}: crease_index = {record.crease_index} "
            f"outside [0.3, {record.crease_index / 2}]"]
