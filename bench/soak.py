"""Soak: a sustained stream from a simulator into the statistics recorder.

    python bench/soak.py [--minutes 10] [--rate 3000] [--out DIR] [--json FILE]

Not a CI test (it runs for minutes). Two real processes over real DDS,
discovery and traffic kept on this host (a fresh ROS_DOMAIN_ID, loopback
only: `meteorot_ros.ros.dds`): the `statistics` node as a subprocess,
recording a bag, and a `SimulatorNode` in this process. The simulator
integrates a few real meteoroids once (D = 1 cm, library shapes, a trajectory
sample every `--sample-interval` s of sim time) and then publishes their
streams (Odometry, WrenchStamped, /clock per sample; InertiaStamped and the
final state per flight), again and again under new meteoroid ids, through
its own rate limiter (`max_publish_rate` = --rate trajectory messages per
wall second), until --minutes have passed; then its population_complete
marker with the counts it published. The recorder closes the bag when it
has them all (or after its drain timeout).

Reported (stdout, and --json): messages published per topic, recorded in the
bag per topic, lost (published - recorded; goal 0); the achieved rate; the
recorder's resident memory (VmRSS of /proc/<pid>/status, sampled every
--rss-every s) as a time series with its least-squares slope after the first
minute (goal: flat); the load average.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def rss_kib(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def slope_per_minute(samples, skip_s: float) -> float | None:
    """Least-squares slope of RSS (KiB per minute) over samples after skip_s."""
    points = [(t, r) for t, r in samples if t >= skip_s]
    if len(points) < 3:
        return None
    n = len(points)
    mt = sum(t for t, _ in points) / n
    mr = sum(r for _, r in points) / n
    var = sum((t - mt) ** 2 for t, _ in points)
    cov = sum((t - mt) * (r - mr) for t, r in points)
    return 60.0 * cov / var if var > 0 else None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    parser.add_argument("--rate", type=float, default=3000.0,
                        help="max_publish_rate: trajectory messages per wall second")
    parser.add_argument("--sample-interval", type=float, default=2.0,
                        help="sim seconds between trajectory samples")
    parser.add_argument("--depth", type=int, default=0,
                        help="trajectory_depth (KEEP_LAST history of the trajectory "
                             "streams; 0: the node's default)")
    parser.add_argument("--flights", type=int, default=4, help="distinct flights integrated")
    parser.add_argument("--rss-every", type=float, default=5.0)
    parser.add_argument("--out", help="folder for the bag and logs (default: a temp folder)")
    parser.add_argument("--json", help="also write the report here")
    args = parser.parse_args(argv)

    from meteorot_ros.ros import dds
    out = Path(args.out or tempfile.mkdtemp(prefix="meteorot-soak-"))
    out.mkdir(parents=True, exist_ok=True)
    claim = dds.claim_domain_id()
    env = dds.isolated_env(claim.domain_id, base={**os.environ, "PYTHONPATH": str(ROOT)})
    dds.apply_to_current_process(claim.domain_id)
    load_before = os.getloadavg()
    log = open(out / "statistics.log", "w")
    stats = subprocess.Popen(
        [sys.executable, "-m", "meteorot_ros.ros.statistics_node", "--ros-args",
         "-p", f"bag_path:={out / 'bag'}", "-p", f"summary_file:={out / 'summary.json'}",
         "-p", "n_bootstrap:=0", "-p", "summary_period:=30.0", "-p", "drain_timeout:=120.0",
         "-p", "exit_when_complete:=true"],
        env=env, stdout=log, stderr=subprocess.STDOUT)

    import rclpy
    from rclpy.parameter import Parameter

    from meteorot_ros.ros.simulator_node import SimulatorNode, integrate_member
    rclpy.init()
    depth = [Parameter("trajectory_depth", value=args.depth)] if args.depth > 0 else []
    node = SimulatorNode(parameter_overrides=depth + [
        Parameter("count", value=10**6), Parameter("sample_interval", value=args.sample_interval),
        Parameter("marker_every", value=0), Parameter("workers", value=1),
        Parameter("max_publish_rate", value=args.rate), Parameter("ack_timeout", value=300.0)])
    flights = [integrate_member(node.params, i) for i in range(args.flights)]
    per_flight = [len(f.samples) for f in flights]

    rss, stop = [], threading.Event()
    counts_over_time = []

    def sampler():
        t0 = time.monotonic()
        while not stop.is_set():
            r = rss_kib(stats.pid)
            if r is not None:
                rss.append((round(time.monotonic() - t0, 1), r))
            counts_over_time.append((round(time.monotonic() - t0, 1), sum(node.published.values())))
            stop.wait(args.rss_every)

    node.wait_for_subscribers()
    watcher = threading.Thread(target=sampler, daemon=True)
    watcher.start()
    started = time.monotonic()
    deadline = started + 60.0 * args.minutes
    offset, k = 0.0, 0
    while time.monotonic() < deadline:
        flight = flights[k % len(flights)]
        state = dataclasses.replace(flight.state, meteoroid_id=k)
        offset = node.publish_member(dataclasses.replace(flight, index=k, state=state), offset)
        k += 1
    streamed_s = time.monotonic() - started
    streamed = sum(node.published.values())
    node.publish_complete(0, k, offset)
    published = dict(node.published)          # the population_complete marker included
    try:
        stats.wait(timeout=300)
    except subprocess.TimeoutExpired:
        stats.kill()
        stats.wait()
    stop.set()
    watcher.join()
    log.close()
    claim.release()

    from meteorot_ros.bags.reader import bag_info
    info = bag_info(out / "bag")
    recorded = {t: i.message_count for t, i in info.topics.items()}
    lost = {t: n - recorded.get(t, 0) for t, n in published.items()}
    report = {
        "minutes": args.minutes, "streamed_s": round(streamed_s, 1),
        "meteoroids_published": k, "samples_per_flight": per_flight,
        "published": published, "recorded": recorded, "lost": lost,
        "lost_total": sum(lost.values()),
        "rate_msg_per_s": round(streamed / streamed_s, 1),
        "recorder_exit": stats.returncode, "bag_complete": info.complete,
        "rss_kib": rss, "rss_first_kib": rss[0][1] if rss else None,
        "rss_last_kib": rss[-1][1] if rss else None,
        "rss_max_kib": max((r for _, r in rss), default=None),
        "rss_slope_kib_per_min_after_1min": slope_per_minute(rss, 60.0),
        "published_over_time": counts_over_time,
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
        "trajectory_depth": int(node.params["trajectory_depth"]),
        "cpus": os.cpu_count(), "out": str(out),
    }
    text = {k: v for k, v in report.items() if k not in ("rss_kib", "published_over_time")}
    print(json.dumps(text, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    node.destroy_node()
    rclpy.shutdown()
    return 0 if report["lost_total"] == 0 and stats.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
