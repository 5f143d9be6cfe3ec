"""`meteorot stats/replay/bag` on incomplete bags: one line, exit 2; read
with --allow-incomplete and a warning; `bag repair` makes them whole."""

import os
import subprocess
import sys
from pathlib import Path

from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from meteorot_ros.bags.writer import BagWriter

REPO = Path(__file__).resolve().parents[2]


def meteorot(*args):
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-m", "meteorot_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=120, env=env, cwd=REPO)


def _cut_bag(tmp_path, n=600):
    # chunks end by size only, whatever the speed: the cut lands mid-chunk
    with BagWriter(tmp_path / "whole", chunk_size=2048, flush_interval_s=None) as writer:
        writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(n):
            msg = Clock()
            msg.clock.sec = i
            writer.write("/clock", serialize_message(msg), 1_000_000_000 + i)
    data = (tmp_path / "whole" / "whole_0.mcap").read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut_0.mcap").write_bytes(data[:len(data) // 2])
    return cut


def test_readers_refuse_warn_and_repair_makes_whole(tmp_path):
    cut = _cut_bag(tmp_path)
    for command in (("stats", cut), ("replay", cut, "--domain-id", "0")):
        result = meteorot(*command)
        assert result.returncode == 2, result
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1, result.stderr
        assert "is incomplete" in lines[0] and "no metadata.yaml" in lines[0]
        assert "ends mid-chunk" in lines[0] and f"meteorot bag repair {cut}" in lines[0]
        assert "could be read" in lines[0] and "Traceback" not in result.stderr
    allowed = meteorot("stats", cut, "--allow-incomplete")
    assert allowed.returncode == 0, allowed.stderr
    warning = allowed.stderr.strip().splitlines()
    assert len(warning) == 1 and warning[0].startswith("meteorot stats: warning: ")
    info = meteorot("bag", "info", cut)
    assert info.returncode == 1 and "INCOMPLETE" in info.stdout
    repaired = meteorot("bag", "repair", cut)
    assert repaired.returncode == 0, repaired.stderr
    assert "messages recovered" in repaired.stdout and "cut_0.mcap.broken" in repaired.stdout
    assert "the bag is complete" in repaired.stdout
    after = meteorot("stats", cut)
    assert after.returncode == 0 and after.stderr == "", after.stderr
    assert meteorot("bag", "info", cut).returncode == 0
    missing = meteorot("bag", "repair", tmp_path / "nothing")
    assert missing.returncode == 2 and "does not exist" in missing.stderr
