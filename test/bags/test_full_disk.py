"""A full disk while recording: BagWriter stops with one line, keeps every
chunk that reached the disk, and `bag repair` makes the bag readable.

The disk is simulated: the writer's file object takes N bytes in all (a
short write, like a real disk, then ENOSPC), and metadata.yaml shares the
same budget.  A real 300 kB tmpfs is used too where mounting works.
"""

import errno
import io
import os
import subprocess
import sys
import types

import pytest
import yaml

from bag_samples import QOS, TOPICS, cdr, chunk_ends
from meteorot_ros.bags import mcap_file, writer as writer_mod
from meteorot_ros.bags.errors import BagWriteError, IncompleteBagError
from meteorot_ros.bags.integrity import check_bag
from meteorot_ros.bags.reader import read_bag
from meteorot_ros.bags.repair import repair_bag
from meteorot_ros.bags.writer import BagWriter


class Disk:
    def __init__(self, free):
        self.free = free

    def take(self, n):
        if self.free <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n = min(n, self.free)
        self.free -= n
        return n


def fill_after(monkeypatch, free):
    """Every bag file write draws on one budget of `free` bytes."""
    disk = Disk(free)

    class LimitedFileIO(io.FileIO):
        def write(self, data):
            view = memoryview(data).cast("B")
            return super().write(view[:disk.take(len(view))])

    monkeypatch.setattr(mcap_file, "io", types.SimpleNamespace(FileIO=LimitedFileIO))
    real = writer_mod.write_metadata_file

    def metadata(folder, info):
        text = yaml.safe_dump(info)
        if disk.take(len(text)) < len(text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC),
                          str(folder / "metadata.yaml.tmp"))
        return real(folder, info)

    monkeypatch.setattr(writer_mod, "write_metadata_file", metadata)
    return disk


def record(folder, plan, **kwargs):
    """Write the plan until the disk is full; (writer, error, messages handed over)."""
    writer = BagWriter(folder, chunk_size=4096, flush_interval_s=None, **kwargs)
    handed = 0
    try:
        for topic, msgtype in TOPICS.items():
            writer.add_topic(topic, msgtype, yaml.safe_dump(QOS))
        for topic, msg, log, pub in plan:
            writer.write(topic, cdr(msg), log, pub)
            handed += 1
        writer.close()
    except BagWriteError as exc:
        return writer, exc, handed
    return writer, None, handed


@pytest.mark.parametrize("free", [3_000, 9_000, 17_000, 30_000, 43_000])
def test_full_disk_stops_the_writer_with_one_line_and_repair_keeps_the_chunks(
        monkeypatch, tmp_path, plan, complete_bag, free):
    fill_after(monkeypatch, free)
    folder = tmp_path / "bag"
    writer, error, handed = record(folder, plan)
    assert error is not None, "the disk was meant to fill up"
    line = str(error)
    assert "\n" not in line and error.errno == errno.ENOSPC
    assert "No space left on device" in line and str(writer.mcap_path) in line
    assert f"after {writer.message_count:,} message" in line
    assert f"meteorot bag repair {folder}" in line
    assert error.messages_written == writer.message_count
    assert writer.closed and writer.write_error is error
    with pytest.raises(BagWriteError):          # later writes are refused, no traceback
        writer.write("/clock", cdr(plan[6][1]), plan[-1][2] + 1)
    writer.close()                              # idempotent
    assert not (folder / "metadata.yaml.tmp").exists()
    monkeypatch.undo()                          # space freed
    # what reached the disk: every complete chunk, in order, as written
    on_disk = (folder / "bag_0.mcap").read_bytes()
    reference = chunk_ends(complete_bag / "run1_0.mcap")   # same plan, same chunking
    whole = [t for end, t in reference if end <= len(on_disk)]
    expected = [p for p in plan if whole and p[2] <= whole[-1]]
    integrity = check_bag(folder)
    if integrity.complete:                      # failed on metadata.yaml only... not here
        pytest.fail(f"a bag on a full disk looks complete: {integrity}")
    with pytest.raises(IncompleteBagError, match="bag repair"):
        read_bag(folder)
    info = repair_bag(folder)
    assert info.complete
    got = list(read_bag(folder))
    assert [(m.topic, m.log_time_ns, m.data) for m in got] == [
        (t, log, cdr(msg)) for t, msg, log, _ in expected]
    assert len(got) <= writer.message_count <= handed


def test_full_disk_at_close_names_what_failed(monkeypatch, tmp_path, plan):
    """Room for the data but not for summary + metadata.yaml."""
    probe = tmp_path / "probe"
    record(probe, plan)
    size = (probe / "probe_0.mcap").stat().st_size
    fill_after(monkeypatch, size + 200)         # the file fits, metadata.yaml does not
    folder = tmp_path / "bag"
    writer, error, handed = record(folder, plan)
    assert handed == len(plan) and error is not None
    assert "while writing metadata.yaml" in str(error), str(error)
    monkeypatch.undo()
    integrity = check_bag(folder)
    assert integrity.problems == ("no metadata.yaml",)
    assert integrity.readable_messages == len(plan)
    repair_bag(folder)
    assert len(list(read_bag(folder))) == len(plan)


TMPFS_SCRIPT = r"""
import sys
sys.path[:0] = [sys.argv[2], sys.argv[3]]
from bag_samples import message_plan, write_bag
from meteorot_ros.bags.errors import BagWriteError
try:
    write_bag(sys.argv[1], message_plan(400), chunk_size=8192, flush_interval_s=None,
              compression="none")
except BagWriteError as exc:
    print(exc)
    sys.exit(3)
"""


def test_a_real_full_tmpfs(tmp_path):
    """A 300 kB tmpfs (root only): the writer's one line, then repair."""
    mount = tmp_path / "small"
    mount.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=300k", "tmpfs", str(mount)],
                          capture_output=True, text=True)
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        here = os.path.dirname(__file__)
        repo = os.path.dirname(os.path.dirname(here))
        result = subprocess.run([sys.executable, "-c", TMPFS_SCRIPT, str(mount / "bag"),
                                 here, repo], capture_output=True, text=True, timeout=120)
        assert result.returncode == 3, result.stderr
        lines = result.stdout.strip().splitlines()
        assert len(lines) == 1 and "No space left on device" in lines[0], result.stdout
        assert "Traceback" not in result.stderr
        with pytest.raises(IncompleteBagError):
            read_bag(mount / "bag")
        readable = check_bag(mount / "bag").readable_messages
        assert readable > 0
        before = (mount / "bag" / "bag_0.mcap").read_bytes()
        with pytest.raises(OSError, match="cannot repair .*No space left on device"):
            repair_bag(mount / "bag")           # still full: refused, nothing changed
        assert (mount / "bag" / "bag_0.mcap").read_bytes() == before
        assert sorted(p.name for p in (mount / "bag").iterdir()) == ["bag_0.mcap"]
        moved = tmp_path / "bag"                # room elsewhere: copy it out, repair
        moved.mkdir()
        (moved / "bag_0.mcap").write_bytes(before)
        info = repair_bag(moved)
        assert info.complete and info.message_count == readable
    finally:
        subprocess.run(["umount", str(mount)], check=False)
