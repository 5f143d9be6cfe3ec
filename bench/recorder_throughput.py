"""How many Odometry messages a second the statistics node records without loss.

    python bench/recorder_throughput.py [--rates 500,1000,2000,4000] [--seconds 15]
                                        [--baseline-root DIR]

Not a CI test. Two real processes over DDS kept on this host (a fresh
ROS_DOMAIN_ID, loopback only): this process publishes meteorot/odometry
(CDR bytes serialized once, stamps advancing, `--ids` meteoroids in turn) at
each rate for `--seconds` of wall time, in bursts every 10 ms, with the
simulator's QoS; a `statistics_node` process records it (and, as it does
for every Odometry, the matching /tf) into an MCAP bag. Per rate it
reports the rate achieved by the publisher, the messages in the bag (read
back with the `mcap` reader) against those published, and the recorder's
CPU time per recorded message (utime + stime from /proc, over the window).

--baseline-root DIR: each rate is also recorded by the statistics node of
another checkout (e.g. `git worktree add DIR <commit>`), in the same run,
one after the other, so that the two are compared on the same machine state.

Prints one JSON object per rate and recorder; --json FILE writes them all.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bag_counts(folder: Path) -> dict:
    from mcap.reader import make_reader
    counts = {}
    for path in folder.glob("*.mcap"):
        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
            for channel_id, n in summary.statistics.channel_message_counts.items():
                topic = summary.channels[channel_id].topic
                counts[topic] = counts.get(topic, 0) + n
    return counts


def odometry_bytes(ids: int) -> list:
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    out = []
    for i in range(ids):
        msg = Odometry()
        msg.header.frame_id = "comet"
        msg.child_frame_id = f"meteoroid_{i}"
        msg.pose.pose.position.x = 1.0e4 + i
        msg.pose.pose.orientation.w = 1.0
        out.append(bytearray(serialize_message(msg)))
    return out


def one_rate(node, publisher, env, out: Path, rate: float, seconds: float, ids: int,
             label: str = "this checkout") -> dict:
    import rclpy
    from rclpy.duration import Duration
    tag = f"{rate:g}-{abs(hash(label)) % 10**6}"
    folder = out / f"bag-{tag}"
    log = open(out / f"statistics-{tag}.log", "w")
    recorder = subprocess.Popen(
        [sys.executable, "-m", "meteorot_ros.ros.statistics_node", "--ros-args",
         "-p", f"bag_path:={folder}", "-p", "topics:=[meteorot/final_state,meteorot/odometry]",
         "-p", "n_bootstrap:=0"], env=env, stdout=log, stderr=subprocess.STDOUT,
        cwd=env["PYTHONPATH"].split(os.pathsep)[0])        # `-m` imports from the cwd first
    try:
        deadline = time.monotonic() + 60
        while publisher.get_subscription_count() < 1:
            if time.monotonic() > deadline or recorder.poll() is not None:
                raise RuntimeError("the recorder never subscribed")
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(1.0)
        templates = odometry_bytes(ids)
        published, stamp_s = 0, 1000
        cpu0, t0 = cpu_seconds(recorder.pid), time.monotonic()
        while (now := time.monotonic()) - t0 < seconds:
            due = int(rate * (now - t0)) - published
            for _ in range(due):
                data = templates[published % ids]
                stamp_s += 1
                data[4:8] = stamp_s.to_bytes(4, "little")      # header.stamp.sec
                publisher.publish(bytes(data))
                published += 1
            time.sleep(0.01)
        wall = time.monotonic() - t0
        # drained, read rather than waited for: every message acknowledged by the
        # recorder's reader, then the recorder idle (its queue taken and written)
        publisher.wait_for_all_acked(Duration(seconds=60))
        drain_start = time.monotonic()
        idle, last = 0, cpu_seconds(recorder.pid)
        while idle < 2 and time.monotonic() - drain_start < 120:
            time.sleep(0.5)
            now_cpu = cpu_seconds(recorder.pid)
            idle = idle + 1 if now_cpu - last < 0.05 * 0.5 else 0
            last = now_cpu
        drain_s = time.monotonic() - drain_start
        elapsed = time.monotonic() - t0                 # publishing, acknowledgements, drain
        cpu = cpu_seconds(recorder.pid) - cpu0
    finally:
        recorder.send_signal(2)
        recorder.wait(timeout=60)
        log.close()
    counts = bag_counts(folder)
    recorded = counts.get("/meteorot/odometry", 0)
    return {"recorder": label, "rate": rate, "achieved_per_s": round(published / wall, 1), "published": published,
            "recorded": recorded, "tf_recorded": counts.get("/tf", 0),
            "lost": published - recorded,
            "recorder_cpu_us_per_message": round(1e6 * cpu / max(1, recorded), 1),
            "recorder_cpu_share": round(cpu / elapsed, 3),
            "drain_s": round(drain_s, 1)}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rates", default="500,1000,2000,4000")
    parser.add_argument("--seconds", type=float, default=15.0)
    parser.add_argument("--ids", type=int, default=150, help="meteoroids the stream cycles through")
    parser.add_argument("--baseline-root", help="another checkout whose recorder runs too")
    parser.add_argument("--json")
    args = parser.parse_args(argv)

    from meteorot_ros.ros import dds, qos
    claim = dds.claim_domain_id()
    env = dds.isolated_env(claim.domain_id, base={**os.environ, "PYTHONPATH": str(ROOT)})
    dds.apply_to_current_process(claim.domain_id)
    import rclpy
    from nav_msgs.msg import Odometry
    rclpy.init()
    node = rclpy.create_node("odometry_flood", namespace="/")
    publisher = node.create_publisher(Odometry, "meteorot/odometry",
                                      qos.publisher_qos("meteorot/odometry", 100_000))
    out = Path(tempfile.mkdtemp(prefix="meteorot-recorder-"))
    results = []
    recorders = [("this checkout", env)]
    if args.baseline_root:
        root = str(Path(args.baseline_root).resolve())
        recorders.append((f"baseline {root}", {**env, "PYTHONPATH": root}))
    for rate in [float(r) for r in args.rates.split(",")]:
        for label, recorder_env in recorders:
            results.append(one_rate(node, publisher, recorder_env, out, rate, args.seconds,
                                    args.ids, label))
            print(json.dumps(results[-1]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    claim.release()
    os._exit(0)


if __name__ == "__main__":
    main()
