"""The candidates' standard runs that ship with the library
(shapes/candidate_runs.jsonl, `meteorot shapes measure`): complete for the kept
shapes, consistent with the manifest, and recomputable."""

from __future__ import annotations

import json

import pytest

from meteorot_ros import resources
from meteorot_ros.shape_library import candidate_runs, library
from meteorot_ros.shape_library.standard_spin import STANDARD_RUNS, pooled_standard_spin

SHIPPED_RUNS = resources.shapes_directory() / "candidate_runs.jsonl"


def kept_gravel(index: int = 0) -> tuple[str, int, int]:
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    record = next(r for r in manifest["shapes"] if r["name"] == f"gravel_{index + 1:02d}")
    return "gravel", index, int(record["candidate"])


def test_the_shipped_candidate_runs_belong_to_the_generator_and_the_library():
    records = candidate_runs.read_candidate_runs(SHIPPED_RUNS)
    names = {run.name for run in STANDARD_RUNS}
    assert len(records) >= 36
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    kept = {(r["set"], int(r["name"][-2:]) - 1, int(r["candidate"])): r["sha256"]
            for r in manifest["shapes"]}
    assert set(kept) <= set(records)            # every kept shape is measured
    for key, record in records.items():
        assert set(record["runs"]) == names
        assert record["pooled_standard_spin"] == pytest.approx(
            pooled_standard_spin(record["runs"]), rel=1e-5)
        if key in kept:
            assert record["sha256"] == kept[key], key


def test_one_shipped_run_recomputes():
    # the 10 cm diffuse run of gravel_01 as shipped (96 flights, about 10 s)
    key = kept_gravel()
    record = candidate_runs.read_candidate_runs(SHIPPED_RUNS)[key]
    again = candidate_runs.measure_candidate(*key, runs=(STANDARD_RUNS[0],),
                                             table_search=(resources.tables_directory(),))
    assert again["sha256"] == record["sha256"]
    assert again["runs"]["diffuse_10cm"] == record["runs"]["diffuse_10cm"]


@pytest.mark.slow
def test_a_shipped_record_recomputes_in_full():
    key = kept_gravel()
    record = candidate_runs.read_candidate_runs(SHIPPED_RUNS)[key]
    again = candidate_runs.measure_candidate(*key, table_search=(resources.tables_directory(),))
    assert again["runs"] == record["runs"]


def shipped_choice() -> dict[str, list[int]]:
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    choice = {name: [0] * 12 for name in ("fragments", "gravel", "clay")}
    for record in manifest["shapes"]:
        choice[record["set"]][int(record["name"][-2:]) - 1] = int(record["candidate"])
    return choice


def test_gravel_is_the_choice_the_shipped_runs_give():
    # the run-matched selection (library.select_on_runs) reproduces the
    # manifest's gravel from the shipped records; clay and fragments stay as W chose
    records = candidate_runs.read_candidate_runs(SHIPPED_RUNS)
    choice = shipped_choice()
    start = {**choice, "gravel": [0] * 12}
    assert library.select_on_runs(start, records) == choice
    manifest = json.loads((resources.shapes_directory() / "manifest.json").read_text())
    assert set(manifest["selection"]["run_matched"]) == set(library.RUN_MATCHED)
    for record in manifest["shapes"]:
        key = (record["set"], int(record["name"][-2:]) - 1, int(record["candidate"]))
        assert record["standard_runs"] == records[key]["runs"]
        assert record["pooled_standard_spin"] == records[key]["pooled_standard_spin"]
    assert max(choice["gravel"]) >= library.CANDIDATES     # it does use the extra candidates


def test_the_run_selection_names_what_is_missing_or_foreign():
    records = candidate_runs.read_candidate_runs(SHIPPED_RUNS)
    choice = shipped_choice()
    missing = dict(records)
    key = ("clay", 4, choice["clay"][4])
    del missing[key]
    with pytest.raises(ValueError, match=r"clay_05 candidate \d.*meteorot shapes measure"):
        library.select_on_runs(choice, missing)
    foreign = dict(records)
    foreign[key] = {**records[key], "seed": records[key]["seed"] + 1}
    with pytest.raises(ValueError, match="measured for"):
        library.select_on_runs(choice, foreign)
