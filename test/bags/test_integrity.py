"""meteorot_ros.bags.integrity: incomplete bags are refused with one line,
read on request, and made whole by repair with every complete chunk."""

import shutil

import pytest
import yaml

from bag_samples import cdr, chunk_ends
from meteorot_ros.bags.errors import BagError, IncompleteBagError
from meteorot_ros.bags.integrity import check_bag
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.reader import bag_info, bag_topics, read_bag
from meteorot_ros.bags.repair import repair_bag


def _footer(mcap):
    """The summary section's start offset, from the footer record (the file's
    last 8 + 20 bytes: summary_start, summary_offset_start, crc; then magic)."""
    data = mcap.read_bytes()
    return int.from_bytes(data[-28:-20], "little")


def _cut(complete_bag, tmp_path, name, cut, *, metadata=False):
    data = (complete_bag / "run1_0.mcap").read_bytes()
    folder = tmp_path / name
    folder.mkdir()
    (folder / f"{name}_0.mcap").write_bytes(data[:cut])
    if metadata:            # the recorder's metadata.yaml, renamed file
        text = (complete_bag / "metadata.yaml").read_text().replace("run1_0.mcap",
                                                                    f"{name}_0.mcap")
        (folder / "metadata.yaml").write_text(text)
    return folder


def _expected(plan, ends, cut):
    complete = [end_time for end, end_time in ends if end <= cut]
    last = complete[-1] if complete else None
    return [p for p in plan if last is not None and p[2] <= last]


def _assert_refused(folder, n, *fragments):
    for call in (lambda: read_bag(folder), lambda: bag_info(folder),
                 lambda: bag_topics(folder), lambda: read_bag(folder, topics=["/clock"])):
        with pytest.raises(IncompleteBagError) as caught:
            call()
        line = str(caught.value)
        assert "\n" not in line and isinstance(caught.value, BagError)
        assert f"{n:,} message" in line and f"meteorot bag repair {folder}" in line, line
        for fragment in fragments:
            assert fragment in line, line
    assert not check_bag(folder).complete


def test_cut_points_are_refused_read_on_request_and_repaired(complete_bag, plan, tmp_path):
    mcap = complete_bag / "run1_0.mcap"
    size = mcap.stat().st_size
    ends = chunk_ends(mcap)
    summary_start = _footer(mcap)
    cases = {
        "midchunk": (ends[1][0] + 50, "ends mid-chunk"),
        "afterchunks": (ends[-1][0], "ends after its last complete record"),
        "beforesummary": (summary_start, "ends before its footer"),
        "insummary": ((summary_start + size) // 2, "ends before its footer"),
        "infooter": (size - 12, "ends before its footer"),
        "lastbyte": (size - 1, "ends before its footer"),
    }
    for name, (cut, what) in cases.items():
        for with_meta in (False, True):
            tag = f"{name}{'_meta' if with_meta else ''}"
            folder = _cut(complete_bag, tmp_path, tag, cut, metadata=with_meta)
            expected = _expected(plan, ends, cut)
            if name in ("beforesummary", "insummary", "infooter", "lastbyte"):
                assert len(expected) == len(plan), name      # every chunk is there
            fragments = [what] + ([] if with_meta else ["no metadata.yaml"])
            if with_meta and len(expected) < len(plan):
                fragments.append(f"metadata.yaml counts {len(plan):,} messages, the files "
                                 f"hold {len(expected):,}")
            _assert_refused(folder, len(expected), *fragments)
            got = list(read_bag(folder, allow_incomplete=True))
            assert [(m.topic, m.log_time_ns, m.data) for m in got] == [
                (t, log, cdr(msg)) for t, msg, log, _ in expected], tag
            info = repair_bag(folder)
            assert info.complete and info.message_count == len(expected), tag
            assert check_bag(folder).complete, check_bag(folder).problems
            again = list(read_bag(folder))          # no option needed any more
            assert [(m.topic, m.log_time_ns, m.data) for m in again] == [
                (m.topic, m.log_time_ns, m.data) for m in got], tag
            assert read_metadata(folder)["message_count"] == len(expected)


def test_a_bare_file_cut_short_is_refused_and_repaired_in_place(complete_bag, plan, tmp_path):
    ends = chunk_ends(complete_bag / "run1_0.mcap")
    data = (complete_bag / "run1_0.mcap").read_bytes()
    bare = tmp_path / "alone" / "bag_0.mcap"
    bare.parent.mkdir()
    bare.write_bytes(data[:ends[2][0] + 7])
    expected = _expected(plan, ends, ends[2][0] + 7)
    _assert_refused(bare, len(expected), "bag_0.mcap ends mid-chunk")
    whole = tmp_path / "whole" / "x_0.mcap"          # a complete bare .mcap needs no yaml
    whole.parent.mkdir()
    shutil.copy(complete_bag / "run1_0.mcap", whole)
    assert check_bag(whole).complete and len(list(read_bag(whole))) == len(plan)
    assert repair_bag(bare).message_count == len(expected)
    assert len(list(read_bag(bare))) == len(expected)


def test_a_whole_file_without_metadata_yaml_is_refused(complete_bag, plan, tmp_path):
    folder = tmp_path / "nometa"
    folder.mkdir()
    shutil.copy(complete_bag / "run1_0.mcap", folder / "run1_0.mcap")
    _assert_refused(folder, len(plan), "no metadata.yaml")
    assert [m.data for m in read_bag(folder, allow_incomplete=True)] == [
        cdr(p[1]) for p in plan]
    info = repair_bag(folder)
    assert info.complete and info.lost_bytes == 0 and info.message_count == len(plan)
    assert not list(folder.glob("*.broken"))       # the file itself was whole
    assert bag_info(folder).message_count == len(plan)


def _with_metadata(complete_bag, tmp_path, name, edit):
    folder = tmp_path / name
    shutil.copytree(complete_bag, folder)
    path = folder / "metadata.yaml"
    data = yaml.safe_load(path.read_text())
    edit(data["rosbag2_bagfile_information"])
    path.write_text(yaml.safe_dump(data))
    return folder


def test_metadata_yaml_that_disagrees_with_the_files_is_refused(complete_bag, plan, tmp_path):
    n = len(plan)

    def total(info):
        info["message_count"] = n + 5

    def per_file(info):
        info["files"][0]["message_count"] = 3

    def per_topic(info):
        info["topics_with_message_count"][0]["message_count"] = 999

    def missing_file(info):
        info["relative_file_paths"].append("run1_1.mcap")

    cases = {
        "total": (total, f"metadata.yaml counts {n + 5:,} messages, the files hold {n:,}"),
        "perfile": (per_file, f"counts the messages of run1_0.mcap 3 (the file holds {n:,})"),
        "pertopic": (per_topic, "(the files hold 12)"),
        "missing": (missing_file, "metadata.yaml lists run1_1.mcap, which is missing"),
    }
    for name, (edit, fragment) in cases.items():
        folder = _with_metadata(complete_bag, tmp_path, name, edit)
        _assert_refused(folder, n, fragment)
        assert len(list(read_bag(folder, allow_incomplete=True))) == n
        assert repair_bag(folder).complete
        assert check_bag(folder).complete and bag_info(folder).message_count == n
    folder = tmp_path / "unlisted"
    shutil.copytree(complete_bag, folder)
    shutil.copy(folder / "run1_0.mcap", folder / "extra_0.mcap")
    _assert_refused(folder, 2 * n, "extra_0.mcap is not listed in metadata.yaml")
    broken = tmp_path / "badyaml"
    shutil.copytree(complete_bag, broken)
    (broken / "metadata.yaml").write_text("{not: [yaml")
    _assert_refused(broken, n, "metadata.yaml is unreadable")


def test_what_is_no_bag_is_still_a_plain_bag_error(tmp_path):
    with pytest.raises(BagError, match="does not exist") as caught:
        check_bag(tmp_path / "nothing")
    assert not isinstance(caught.value, IncompleteBagError)
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "x.mcap").write_bytes(b"garbage garbage")
    with pytest.raises(BagError, match="not an MCAP file"):
        read_bag(tmp_path / "f")
