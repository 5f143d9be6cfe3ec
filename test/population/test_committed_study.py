"""The committed reference study (studies/kernel4) agrees with its own records.

The study is data, made once by the code its README names: these tests
never fly it again nor require that the current code could resume it (a
better integrator makes a new study; studies/kernel4/README.md says what a
change of the code owes this one). They check the folders against
themselves -- each campaign.json's fingerprint against its digest and its
configuration, the results against the configuration list, every folder
complete -- the README's record of which code made each folder against the
folders, and docs/ against the folders: each configuration's statistics and
fit in docs/ are those that the report code of this checkout computes from
the committed results (the report is recomputed, not the flights), so the
docs cannot drift from the study (a hand edit, a report of a snapshot, a
folder extended and not reported) without a red test.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

import pytest

from meteorot_ros.population import asymmetry_law, report
from meteorot_ros.population.config import fingerprint_digest
from meteorot_ros.population.config_file import config_from_dict
from meteorot_ros.population.results_store import ResultsStore

REPO = Path(__file__).resolve().parents[2]
STUDY = REPO / "studies" / "kernel4"
DOCS = REPO / "docs" / "studies"
FOLDERS = ("table1_cm_dm", "table1_cm_dm_unshadowed", "table1_mm")


@functools.cache
def _study(name):
    """(config, manifest, results) of a committed study folder, read once per run."""
    return report.load_campaign(STUDY / name)


def _as_json(obj):
    """The value as summary.json stores it (NaN as null, floats as JSON floats)."""
    return json.loads(json.dumps(report._clean(obj)))


@pytest.mark.parametrize("name", FOLDERS)
def test_each_folder_agrees_with_its_own_record(name):
    store = ResultsStore(STUDY / name)
    manifest = store.read_manifest()
    fingerprint = manifest["fingerprint"]
    assert manifest["fingerprint_sha256"] == fingerprint_digest(fingerprint)
    config = config_from_dict(manifest["config"])
    recorded = config.as_dict()
    for key in ("seed", "comet", "meteoroid", "gas_models", "interactions", "sizes",
                "shadowing", "release_measure"):
        assert fingerprint[key] == recorded[key], key
    overrides = dict(config.integrator)
    assert {k: fingerprint["integrator"][k] for k in overrides} == overrides
    assert manifest["configurations"] == [
        {"index": c.index, "gas_model": c.gas.name, "interaction": c.interaction,
         "size": c.size} for c in config.configurations()]
    assert len(fingerprint["shape_library"]) == 36
    # every stored meteoroid belongs to a complete prefix of its configuration,
    # and its row says the configuration the list gives
    done = store.completed()
    assert sorted(done) == list(range(len(config.configurations())))
    assert all(indices == set(range(len(indices))) for indices in done.values())
    frame = store.read()
    by_index = {c.index: (c.gas.name, c.interaction, c.size) for c in config.configurations()}
    rows = frame[["configuration", "gas_model", "interaction", "size"]].drop_duplicates()
    assert {r.configuration: (r.gas_model, r.interaction, r.size)
            for r in rows.itertuples()} == by_index and len(rows) == len(by_index)


def test_the_readme_records_which_code_made_each_folder():
    text = (STUDY / "README.md").read_text()
    section = text.split("## Which code made it", 1)[1].split("\n## ", 1)[0]
    rows = {m.group(1): m.groups()[1:] for m in re.finditer(
        r"^\| `(\w+)` \| ([0-9a-f]{16}) \| dynamics (\d+), direction_table (\d+) \| "
        r"([0-9a-f]{7}(?:, [0-9a-f]{7})*) \|$", section, re.M)}
    assert sorted(rows) == sorted(FOLDERS)
    for name, (digest, dynamics, table, _commits) in rows.items():
        manifest = ResultsStore(STUDY / name).read_manifest()
        assert digest == manifest["fingerprint_sha256"]
        assert manifest["fingerprint"]["kernel"] == {"dynamics": int(dynamics),
                                                     "direction_table": int(table)}


@pytest.mark.parametrize("name", ["table1_cm_dm", "table1_mm"])
def test_docs_tables_are_the_report_of_the_committed_study(name):
    stored = json.loads((DOCS / name / report.SUMMARY_FILE).read_text())
    config, manifest, frame = _study(name)
    summaries = report.campaign_summaries(frame, config)
    assert stored["per_config"] == manifest["per_config"]
    assert stored["meteoroids"] == len(frame)
    assert stored["ejected"] == int((frame["outcome"] == "ejected").sum())
    assert stored["configurations"] == _as_json([s.as_dict() for s in summaries])
    fits = asymmetry_law.fit_asymmetry_law(summaries)
    assert stored["fits"] == _as_json({k: f.as_dict() for k, f in fits.items()})


def test_the_study_is_complete():
    """2,000 per configuration in all 18: every folder holds each
    configuration's full index range (the 1 cm / 10 cm rows release 2,050,
    since some never lift off or fall back, and every configuration ejects at
    least 2,000)."""
    for name, per_config, configurations in (("table1_cm_dm", 2050, 12), ("table1_mm", 2000, 6)):
        config, manifest, frame = _study(name)
        assert manifest["per_config"] == per_config
        counts = frame.groupby("configuration").size()
        assert len(counts) == configurations == len(config.configurations())
        assert (counts == per_config).all(), counts.to_dict()
        ejected = frame[frame["outcome"] == "ejected"].groupby("configuration").size()
        assert (ejected >= 2000).all(), ejected.to_dict()
