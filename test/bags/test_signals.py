"""Closing a bag from signal handlers (meteorot_ros.bags.signals and
BagWriter.request_close), and recorder processes stopped by SIGINT, SIGTERM
or SIGKILL."""

import os
import pickle
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from rosgraph_msgs.msg import Clock

from bag_samples import REPO, T0, TOPICS, cdr, stamp
from meteorot_ros.bags.metadata import read_metadata
from meteorot_ros.bags.reader import bag_info, read_bag
from meteorot_ros.bags.repair import repair_bag
from meteorot_ros.bags.signals import install_signal_close
from meteorot_ros.bags.writer import BagWriter


def test_close_from_a_handler_interrupting_write_is_deferred(tmp_path):
    folder = tmp_path / "deferred"
    writer = BagWriter(folder)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    real = writer._file.message
    calls = []

    def interrupted(*args):
        writer.close()                 # what a signal handler would do mid-write
        calls.append(writer.closed)
        real(*args)

    writer._file.message = interrupted
    writer.write("/clock", serialize_message(Clock(clock=stamp(1))), T0)
    assert calls == [False] and writer.closed
    assert bag_info(folder).complete
    with AnyReader([folder]) as reader:
        assert reader.message_count == 1


def test_install_signal_close_closes_and_chains(tmp_path):
    folder = tmp_path / "sig"
    writer = BagWriter(folder)
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", serialize_message(Clock()), T0)
    seen = []

    def previous(signum, frame):
        seen.append(writer.closed)

    old = signal.signal(signal.SIGUSR1, previous)
    try:
        restore = install_signal_close(writer, signals=(signal.SIGUSR1,))
        assert signal.getsignal(signal.SIGUSR1) is not previous
        os.kill(os.getpid(), signal.SIGUSR1)
        deadline = time.monotonic() + 5
        while not seen and time.monotonic() < deadline:
            time.sleep(0.01)
        assert seen == [True]
        restore()
        assert signal.getsignal(signal.SIGUSR1) is previous     # the very handler, back
        assert read_metadata(folder)["message_count"] == 1
    finally:
        signal.signal(signal.SIGUSR1, old)


CHILD = textwrap.dedent("""
    import pickle, sys, time, signal
    sys.path.insert(0, {repo!r})
    from meteorot_ros.bags.signals import install_signal_close
    from meteorot_ros.bags.writer import BagWriter
    folder, mode, payload = sys.argv[1], sys.argv[2], sys.argv[3]
    items = pickle.load(open(payload, "rb"))
    writer = BagWriter(folder, chunk_size=2048, flush_interval_s=None)
    for topic, msgtype in {topics!r}.items():
        writer.add_topic(topic, msgtype)
    if mode == "kill":
        for topic, data, log, pub in items[:-3]:
            writer.write(topic, data, log, pub)
        writer.flush()                      # everything so far is on disk ...
        for topic, data, log, pub in items[-3:]:
            writer.write(topic, data, log, pub)   # ... these three are not
        print("ready", flush=True)
        sys.stdin.read()                    # held until killed, however long that takes
    elif mode == "kill-auto":
        for topic, data, log, pub in items:
            writer.write(topic, data, log, pub)   # no flush: only finished chunks
        print("ready", flush=True)
        sys.stdin.read()
    else:
        # the dispositions a terminal gives; a shell starting the test run in
        # the background (no job control) hands the child SIGINT ignored
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        install_signal_close(writer)
        k = 0
        while True:                          # write until the signal arrives
            topic, data, log, pub = items[k % len(items)]
            writer.write(topic, data, {t0!r} + k, {t0!r} + k)
            k += 1
            if k == 50:
                print("ready", flush=True)
""")


def run_child(tmp_path, mode, plan):
    payload = tmp_path / "payload.pkl"
    items = [(topic, cdr(msg), log, pub) for topic, msg, log, pub in plan]
    payload.write_bytes(pickle.dumps(items))
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(repo=str(REPO), topics=TOPICS, t0=T0))
    folder = tmp_path / f"child_{mode}"
    # stdin: a pipe the kill modes block on (it ends only with this process)
    proc = subprocess.Popen([sys.executable, str(script), str(folder), mode, str(payload)],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        raise AssertionError(f"child failed: {line!r} {proc.stderr.read()}")
    return proc, folder, items


@pytest.mark.parametrize("mode", ["kill", "kill-auto"])
def test_sigkilled_recorder_leaves_its_finished_chunks(tmp_path, plan, mode):
    proc, folder, items = run_child(tmp_path, mode, plan)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    assert not (folder / "metadata.yaml").exists()
    got = list(read_bag(folder, allow_incomplete=True))
    if mode == "kill":      # flushed explicitly: all but the last three survive
        n = len(items) - 3
    else:                   # the chunks the writer finished on its own survive
        n = len(got)
        assert len(items) // 4 < n < len(items)
    assert [(m.topic, m.data, m.log_time_ns) for m in got] == [
        (t, d, log) for t, d, log, _ in items[:n]]
    info = repair_bag(folder, keep_original=False)
    assert info.message_count == n
    assert not list(folder.glob("*.broken")) and not list(folder.glob("*.repairing"))
    with AnyReader([folder]) as reader:
        assert reader.message_count == n
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_sigterm_leave_a_complete_bag(tmp_path, plan, signum):
    proc, folder, _ = run_child(tmp_path, "signal", plan)
    time.sleep(0.2)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=20)
    if signum == signal.SIGTERM:
        assert proc.returncode in (-signal.SIGTERM, 128 + signal.SIGTERM), err
    else:
        assert "KeyboardInterrupt" in err, err
    info = bag_info(folder)
    assert info.complete and info.message_count >= 50
    meta = read_metadata(folder)
    assert meta["message_count"] == info.message_count
    with AnyReader([folder]) as reader:
        assert reader.message_count == info.message_count
        n = sum(1 for conn, _, raw in reader.messages()
                if reader.deserialize(raw, conn.msgtype) is not None)
    assert n == info.message_count


def test_request_close_runs_the_follow_up_after_the_interrupted_write(tmp_path):
    writer = BagWriter(tmp_path / "then")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    real = writer._file.message
    order = []

    def interrupted(*args):
        assert writer.request_close(then=lambda: order.append(("then", writer.closed))) is False
        real(*args)
        order.append(("written", writer.closed))

    writer._file.message = interrupted
    writer.write("/clock", cdr(Clock()), T0)
    assert order == [("written", False), ("then", True)]
    assert writer.request_close() is True                 # already closed: no-op
    assert read_metadata(tmp_path / "then")["message_count"] == 1


def test_a_second_signal_during_close_waits_for_the_close(tmp_path):
    writer = BagWriter(tmp_path / "twice")
    writer.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    writer.write("/clock", cdr(Clock()), T0)
    real = writer._file.finish
    order = []

    def finish(*args):
        # a second signal arrives while the footer is being written
        assert writer.request_close(then=lambda: order.append(bag_info(
            tmp_path / "twice").complete)) is False
        real(*args)

    writer._file.finish = finish
    writer.close()
    assert order == [True]
