"""`meteorot bag-diff` and `meteorot_ros.testing` on the golden bag (no DDS).

The golden bag (test/data/golden_bag, `make golden-bag`) against itself, and
against copies altered in one place each: a final-state field by one ulp, a
trajectory sample, a missing meteoroid, a scaled population, a truncated
file, a bag without a topic, a campaign folder holding the same final states.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from meteorot_ros import cli
from meteorot_ros.testing import (Tolerance, Tolerances, assert_bags_match, bag_diff,
                                  compare_runs, tolerances)
from meteorot_ros.testing.sources import BagDiffInputError, load_run

GOLDEN = Path(__file__).resolve().parents[1] / "data" / "golden_bag"


def meteorot(capsys, *args):
    status = cli.main(["bag-diff", *map(str, args)])
    out = capsys.readouterr()
    return status, out.out, out.err


@pytest.fixture(scope="module")
def golden():
    return load_run(GOLDEN)


def copy_run(run):
    trajectories = {k: (t.copy(), x.copy()) for k, (t, x) in run.trajectories.items()}
    return dataclasses.replace(run, final_states=dict(run.final_states),
                               trajectories=trajectories, path="candidate")


def test_the_golden_bag_is_small_and_complete(golden):
    size = sum(p.stat().st_size for p in GOLDEN.iterdir())
    assert size < 200_000
    assert sorted(golden.final_states) == [0, 1, 2, 3]
    assert 100 <= sum(n for _, n in golden.topics.values()) <= 1000
    assert all(len(t) > 10 for t, _ in golden.trajectories.values())


def test_a_bag_agrees_with_itself(capsys):
    status, out, err = meteorot(capsys, GOLDEN, GOLDEN)
    assert status == 0, err
    assert "verdict: AGREE" in out
    assert "wall_time excluded" in out
    status, out, _ = meteorot(capsys, GOLDEN, GOLDEN, "--json")
    data = json.loads(out)
    assert status == 0 and data["agree"] and data["excluded_fields"] == {
        "wall_time": "CPU wall clock spent integrating: not reproducible"}
    assert data["trajectories"]["agree"] and data["population"]["agree"]
    assert {k["quantity"] for k in data["population"]["ks"]} == {"f", "v_ej", "tumbling_angle"}
    assert all(s["z"] == 0 for s in data["population"]["statistics"])
    status, out, _ = meteorot(capsys, GOLDEN, GOLDEN, "--payloads")
    assert status == 0 and "byte-identical payloads" in out
    assert_bags_match(GOLDEN, GOLDEN, payloads=True)


def test_one_ulp_in_one_field_differs_unless_tolerated(golden):
    cand = copy_run(golden)
    s = cand.final_states[2]
    cand.final_states[2] = dataclasses.replace(
        s, spin_frequency=float(np.nextafter(s.spin_frequency, np.inf)),
        wall_time=s.wall_time + 10.0)
    report = compare_runs(golden, cand)
    assert not report.agree and not report.meteoroids_agree
    bad = [m for m in report.meteoroids if not m.agree]
    assert [m.meteoroid_id for m in bad] == [2]
    assert [d.name for d in bad[0].differences] == ["spin_frequency"]   # wall_time ignored
    assert "meteoroid 2: 1 field(s) differ (spin_frequency)" in report.format_text()
    assert compare_runs(golden, cand, tolerances=tolerances(rtol=1e-12)).agree
    assert compare_runs(golden, cand, tolerances=tolerances(spin_frequency=(0, 1e-12))).agree
    assert not compare_runs(golden, cand, tolerances=tolerances(ejection_velocity=1.0)).agree


def test_a_trajectory_sample_names_the_first_diverging_stamp(golden):
    cand = copy_run(golden)
    stamps, samples = cand.trajectories[1]
    samples[7, 10] += 1e-9            # angular velocity x of the 8th sample
    samples[9, 14] += 1.0             # and a force later on
    report = compare_runs(golden, cand)
    assert report.meteoroids_agree and not report.trajectories_agree and not report.agree
    t1 = next(t for t in report.trajectories if t.meteoroid_id == 1)
    assert t1.first_divergence_ns == int(stamps[7])
    assert t1.first_divergence_what.startswith("angular_velocity[0]")
    assert t1.quantities["force"].max_abs == pytest.approx(1.0)
    assert t1.quantities["force"].rms == pytest.approx(1.0 / math.sqrt(len(stamps)))
    assert f"meteoroid 1: first diverges at stamp {stamps[7] * 1e-9:.9f} s" in report.format_text()
    assert not compare_runs(golden, cand, tolerances=tolerances(twist=1e-6)).agree
    assert compare_runs(golden, cand, tolerances=tolerances(twist=1e-6, wrench=2.0)).agree
    # a sample on one side only
    cand = copy_run(golden)
    stamps, samples = cand.trajectories[3]
    cand.trajectories[3] = (stamps[:-1], samples[:-1])
    t3 = next(t for t in compare_runs(golden, cand).trajectories if t.meteoroid_id == 3)
    assert t3.first_divergence_ns == int(stamps[-1])
    assert "only in the reference" in t3.first_divergence_what


def test_a_missing_meteoroid_differs(golden):
    cand = copy_run(golden)
    del cand.final_states[3]
    report = compare_runs(golden, cand)
    assert not report.agree and report.only_reference == (3,)
    assert "only in the reference: 1 meteoroid(s) [3]" in report.format_text()


def test_population_mode_judges_the_statistics(golden):
    cand = copy_run(golden)
    for mid, s in list(cand.final_states.items()):
        cand.final_states[mid] = dataclasses.replace(s, spin_frequency=s.spin_frequency * 1.0001)
    # not identical, but the same population
    assert not compare_runs(golden, cand).agree
    report = compare_runs(golden, cand, population=True)
    assert report.agree and report.mode == "population"
    for mid, s in list(cand.final_states.items()):
        cand.final_states[mid] = dataclasses.replace(s, spin_frequency=s.spin_frequency * 5.0)
    report = compare_runs(golden, cand, population=True)
    assert not report.agree
    worst = max(report.statistics, key=lambda s: s.z)
    assert worst.name.startswith("f_") and worst.z > 3
    ks = {k.quantity: k for k in report.ks}
    assert ks["f"].statistic == 1.0 and ks["v_ej"].p_value == 1.0


def test_a_campaign_folder_compares_with_a_bag(golden, tmp_path):
    import pandas as pd
    folder = tmp_path / "campaign"
    (folder / "results.parquet").mkdir(parents=True)
    (folder / "campaign.json").write_text("{}")
    rows = [dict(s.as_row(), configuration=0, index=s.meteoroid_id)
            for s in sorted(golden.final_states.values(), key=lambda s: s.meteoroid_id)]
    pd.DataFrame(rows).to_parquet(folder / "results.parquet"
                                  / "part-c000-i0000000-0000004.parquet", index=False)
    report = bag_diff(GOLDEN, folder)
    assert report.agree and report.trajectories is None and report.topics is None
    assert "no trajectories compared" in report.format_text()


def test_a_truncated_bag_is_refused_with_status_2(capsys, tmp_path):
    """Refused by bag-diff's own check of BagInfo.complete today; once the
    reader raises IncompleteBagError (a BagError) it is refused through that."""
    bag = tmp_path / "cut"
    shutil.copytree(GOLDEN, bag)
    mcap = next(bag.glob("*.mcap"))
    data = mcap.read_bytes()
    mcap.write_bytes(data[: len(data) // 2])
    status, out, err = meteorot(capsys, GOLDEN, bag)
    assert status == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and str(bag) in err
    assert "incomplete" in err.lower() or "truncated" in err.lower(), err
    with pytest.raises(BagDiffInputError):
        bag_diff(bag, GOLDEN)


def test_bad_input_is_refused_with_status_2(capsys, tmp_path):
    from meteorot_ros.bags.reader import read_bag
    from meteorot_ros.bags.writer import BagWriter
    # different topics: the golden bag without its markers
    other = tmp_path / "nomarker"
    info = load_run(GOLDEN).topics
    with BagWriter(other) as writer:
        for topic, (msgtype, _) in info.items():
            if topic != "/meteorot/marker":
                writer.add_topic(topic, msgtype)
        for r in read_bag(GOLDEN):
            if r.topic != "/meteorot/marker":
                writer.write(r.topic, r.data, r.log_time_ns, r.publish_time_ns)
    status, _, err = meteorot(capsys, GOLDEN, other)
    assert status == 2 and "different topics" in err and "/meteorot/marker" in err
    assert len(err.strip().splitlines()) == 1
    # no such path, not a bag
    status, _, err = meteorot(capsys, GOLDEN, tmp_path / "nope")
    assert status == 2 and "nope" in err and "no such file" in err
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all" * 10)
    status, _, err = meteorot(capsys, junk, GOLDEN)
    assert status == 2 and "junk.mcap" in err and len(err.strip().splitlines()) == 1
    # bad tolerances
    status, _, err = meteorot(capsys, GOLDEN, GOLDEN, "--tolerance", "spin=1e-3")
    assert status == 2 and "spin" in err
    status, _, err = meteorot(capsys, GOLDEN, GOLDEN, "--rtol", "-1")
    assert status == 2 and "rtol" in err
    status, _, err = meteorot(capsys, GOLDEN, GOLDEN, "--tolerance", "pose")
    assert status == 2 and "NAME=ATOL" in err


def test_tolerance_semantics():
    exact = Tolerance()
    assert exact.within(1.0, 1.0) and not exact.within(0.0, -0.0)
    assert exact.within(math.nan, math.nan) and not exact.within(1.0, math.nan)
    t = Tolerance(atol=1e-3, rtol=1e-2)
    assert t.within(100.0, 101.0) and not t.within(100.0, 101.1)
    assert Tolerances(overrides=(("pose", t),)).of("orientation") is t
    with pytest.raises(ValueError, match="not a final-state field"):
        Tolerances(overrides=(("spinfrequency", t),))
