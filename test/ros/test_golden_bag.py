"""The bag-based regression test: fresh runs against test/data/golden_bag.

The golden bag is one `meteorot run` of the test population (the
`pipeline_run` fixture's parameters, recorded by `make golden-bag`). A fresh
run of the same parameters must be `meteorot bag-diff`-identical to it
(final states bit for bit, wall time aside; every trajectory sample at the
same stamp with the same bits; the same message counts). A changed seed and
a changed parameter are caught (exit 1, naming what differs), and a replay
of the golden bag, recorded again by a statistics node, holds the very same
messages (stamps and payloads, byte for byte).
"""

from __future__ import annotations

import json
import sys

from ros_helpers import DATA, HERE, meteorot_run, run_isolated
from meteorot_ros import cli

GOLDEN_BAG = DATA / "golden_bag"


def bag_diff(capsys, *args):
    status = cli.main(["bag-diff", *map(str, args)])
    out = capsys.readouterr()
    return status, out.out, out.err


def test_a_fresh_run_is_identical_to_the_golden_bag(pipeline_run, capsys):
    """After a deliberate change of the physics or the streams, rerecord
    the golden bag with `make golden-bag` (and say so in the commit)."""
    out, _ = pipeline_run
    status, text, err = bag_diff(capsys, GOLDEN_BAG, out / "bag", "--json")
    report = json.loads(text)
    assert status == 0, err + "\n" + cli_text(capsys, GOLDEN_BAG, out / "bag")
    assert report["agree"] and report["meteoroids"]["matched"] == 4
    assert report["trajectories"]["agree"] and all(
        t["samples"]["matched"] == t["samples"]["reference"] > 10
        for t in report["trajectories"]["per_meteoroid"])
    assert report["topics"]["agree"]


def cli_text(capsys, *args):
    bag_diff_status = cli.main(["bag-diff", *map(str, args)])
    return f"(status {bag_diff_status})\n" + capsys.readouterr().out


def test_a_changed_seed_is_caught(tmp_path, ros_env, rock_mesh, capsys):
    meteorot_run(tmp_path / "run", ros_env, rock_mesh, seed=8)
    status, text, err = bag_diff(capsys, GOLDEN_BAG, tmp_path / "run" / "bag")
    assert status == 1, err
    assert "final states: DIFFER: 0 of 4 matched meteoroids identical" in text
    assert "(seed, " in text                       # the first differing field of each
    assert "trajectories: DIFFER" in text and "first diverges at stamp" in text
    assert "verdict: DIFFER" in text
    # the population mode reports the statistics and the KS tests instead
    status, text, _ = bag_diff(capsys, GOLDEN_BAG, tmp_path / "run" / "bag", "--population",
                               "--json")
    report = json.loads(text)
    assert status in (0, 1) and report["mode"] == "population"
    assert {k["quantity"] for k in report["population"]["ks"]} == {"f", "v_ej", "tumbling_angle"}
    assert status == (0 if report["population"]["agree"] else 1)


def test_a_changed_parameter_is_caught(tmp_path, ros_env, rock_mesh, capsys):
    meteorot_run(tmp_path / "run", ros_env, rock_mesh, "--set=simulator.size=0.011")
    status, text, err = bag_diff(capsys, GOLDEN_BAG, tmp_path / "run" / "bag", "--json")
    assert status == 1, err
    report = json.loads(text)
    assert not report["agree"] and len(report["meteoroids"]["differing"]) == 4
    for meteoroid in report["meteoroids"]["differing"]:
        fields = {d["field"]: d for d in meteoroid["differences"]}
        assert fields["size"]["reference"] == 0.01 and fields["size"]["candidate"] == 0.011
        assert "seed" not in fields and "shape_hash" not in fields
    assert not report["trajectories"]["agree"]


def test_replay_recorded_again_is_identical(tmp_path, ros_env, capsys):
    """`meteorot replay` of the golden bag into a fresh statistics node:
    the re-recorded bag has the same messages, byte for byte, on every topic
    but the recorder's own summary."""
    result = run_isolated([sys.executable, HERE / "scenario_replay.py", GOLDEN_BAG,
                           tmp_path / "replayed", "4.0"], ros_env, timeout=150)
    assert json.loads(result.stdout.strip().splitlines()[-1])["replay_status"] == 0
    status, text, err = bag_diff(capsys, GOLDEN_BAG, tmp_path / "replayed", "--payloads")
    assert status == 0, err + text
    # /tf and /tf_static are not replayed without tf2_msgs: the second recorder
    # writes them again from the replayed Odometry, byte for byte the same
    assert "topics: agree: 8 of 8 with equal counts and byte-identical payloads" in text
