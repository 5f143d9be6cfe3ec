"""meteorot_ros.bags.reader: messages of complete and of truncated bags, and
refusing what is not a bag."""

import pytest
from rclpy.serialization import deserialize_message

from bag_samples import TOPICS, assert_same, cdr, chunk_ends
from meteorot_ros.bags.errors import BagError, IncompleteBagError
from meteorot_ros.bags.reader import bag_info, bag_topics, read_bag


def test_own_reader_gives_bytes_times_and_sequences(complete_bag, plan):
    got = list(read_bag(complete_bag))
    assert len(got) == len(plan)
    seq = {}
    for (topic, msg, log, pub), m in zip(plan, got):
        seq[topic] = seq.get(topic, 0) + 1
        assert (m.topic, m.msgtype, m.log_time_ns, m.publish_time_ns, m.sequence) == (
            topic, TOPICS[topic], log, pub, seq[topic])
        assert m.data == cdr(msg)
        assert_same(msg, deserialize_message(m.data, type(msg)), topic)
    only = list(read_bag(complete_bag / "run1_0.mcap", topics=["/clock"]))
    assert [m.topic for m in only] == ["/clock"] * 12


def test_reader_refuses_what_is_not_a_bag(tmp_path):
    with pytest.raises(BagError, match="does not exist"):
        list(read_bag(tmp_path / "missing"))
    (tmp_path / "empty_folder").mkdir()
    with pytest.raises(BagError, match="no .mcap"):
        bag_topics(tmp_path / "empty_folder")
    (tmp_path / "x.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        list(read_bag(tmp_path / "x.mcap"))


def test_truncated_file_yields_the_messages_of_its_complete_chunks(complete_bag, plan,
                                                                  tmp_path):
    source = complete_bag / "run1_0.mcap"
    data = source.read_bytes()
    ends = chunk_ends(source)
    assert len(ends) >= 4
    logs = [log for _, _, log, _ in plan]
    cuts = [0, 5, 30, ends[0][0] - 1, ends[0][0], ends[0][0] + 3, ends[1][0] + 17,
            ends[-1][0] - 3,
            len(data) - 40, len(data) - 1]
    for cut in cuts:
        folder = tmp_path / f"cut{cut}"
        folder.mkdir()
        (folder / "cut_0.mcap").write_bytes(data[:cut])
        complete = [end_time for end, end_time in ends if end <= cut]
        last = complete[-1] if complete else None
        expected = [p for p in plan if last is not None and p[2] <= last]
        with pytest.raises(IncompleteBagError, match="is incomplete"):
            read_bag(folder)
        got = list(read_bag(folder, allow_incomplete=True))
        assert [m.log_time_ns for m in got] == [p[2] for p in expected], cut
        for (topic, msg, *_), m in zip(expected, got):
            assert m.topic == topic and m.data == cdr(msg)
        if cut >= ends[0][0]:
            assert 0 < len(got) <= len(logs)
        info = bag_info(folder, allow_incomplete=True)
        assert info.complete is False and info.message_count == len(expected)
