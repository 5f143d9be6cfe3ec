"""meteorot_ros.bags.repair: a truncated bag made readable by every tool."""

import pytest
from rosbags.highlevel import AnyReader, AnyReaderError

from bag_samples import TOPICS, assert_same, chunk_ends
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.reader import read_bag
from meteorot_ros.bags.repair import repair_bag


def test_repair_makes_a_truncated_bag_readable_by_every_tool(complete_bag, plan, tmp_path):
    data = (complete_bag / "run1_0.mcap").read_bytes()
    ends = chunk_ends(complete_bag / "run1_0.mcap")
    cut, last = ends[2][0] + 100, ends[2][1]
    folder = tmp_path / "dead"
    folder.mkdir()
    (folder / "dead_0.mcap").write_bytes(data[:cut])
    expected = [p for p in plan if p[2] <= last]
    # no footer: rosbags refuses the file for its missing end magic, nothing else
    with pytest.raises(AnyReaderError, match="end magic is invalid"):
        with AnyReader([folder / "dead_0.mcap"]):
            pass
    info = repair_bag(folder)
    assert info.complete and info.message_count == len(expected) and info.lost_bytes > 0
    assert (folder / "dead_0.mcap.broken").read_bytes() == data[:cut]
    meta = read_metadata(folder)
    assert meta["message_count"] == len(expected)
    assert meta["relative_file_paths"] == ["dead_0.mcap"]
    assert {t["topic_metadata"]["name"]: t["topic_metadata"]["type"]
            for t in meta["topics_with_message_count"]} == TOPICS
    with AnyReader([folder]) as reader:
        got = [(c.topic, ts, reader.deserialize(raw, c.msgtype))
               for c, ts, raw in reader.messages()]
    assert [(t, ts) for t, ts, _ in got] == [(p[0], p[2]) for p in expected]
    for (topic, msg, *_), (_, _, decoded) in zip(expected, got):
        assert_same(msg, decoded, topic)
    ours = list(read_bag(folder))
    assert [(m.log_time_ns, m.publish_time_ns, m.sequence) for m in ours] == [
        (p[2], p[3], s) for p, s in zip(expected, sequences(expected))]
    # a second repair of a complete bag changes nothing but metadata.yaml
    again = repair_bag(folder)
    assert again.message_count == len(expected) and again.lost_bytes == 0


def sequences(entries):
    seen = {}
    out = []
    for topic, *_ in entries:
        seen[topic] = seen.get(topic, 0) + 1
        out.append(seen[topic])
    return out
