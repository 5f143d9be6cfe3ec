"""The tables in docs/ are the reports of the committed study of record.

README "The reference study" quotes docs/table1_cm_dm and docs/table1_mm,
and says they are the reports of the campaign folders in studies/kernel4
(issue 12). These tests summarise each committed folder again, with the
code and the bootstrap seed of this checkout, and require every
configuration's statistics and fit in docs/ to be those numbers. So the docs
cannot drift from the study (a hand edit, a report of a snapshot, a folder
resumed and not reported) without a red test.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import pytest

from meteorot_ros.population import asymmetry_law, report

REPO = Path(__file__).resolve().parents[2]
STUDY = REPO / "studies" / "kernel4"
DOCS = REPO / "docs"


@functools.cache
def _study(name):
    """(config, manifest, results) of a committed study folder, read once per run."""
    return report.load_campaign(STUDY / name)


def _as_json(obj):
    """The value as summary.json stores it (NaN as null, floats as JSON floats)."""
    return json.loads(json.dumps(report._clean(obj)))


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


def test_the_study_of_record_is_complete():
    """Issue 12 asks for 2,000 per configuration in all 18: every committed
    folder holds each configuration's full index range (the 1 cm / 10 cm rows
    release 2,050, since some never lift off or fall back, and every
    configuration ejects at least 2,000)."""
    for name, per_config, configurations in (("table1_cm_dm", 2050, 12), ("table1_mm", 2000, 6)):
        config, manifest, frame = _study(name)
        assert manifest["per_config"] == per_config
        counts = frame.groupby("configuration").size()
        assert len(counts) == configurations == len(config.configurations())
        assert (counts == per_config).all(), counts.to_dict()
        ejected = frame[frame["outcome"] == "ejected"].groupby("configuration").size()
        assert (ejected >= 2000).all(), ejected.to_dict()
