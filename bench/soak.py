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
bag per topic, lost (published - recorded; goal 0), every topic under its
resolved (absolute) name on both sides -- the simulator counts under the
names it was given (`meteorot/odometry`), the bag holds what they resolve to
(`/meteorot/odometry`); the achieved rate; the recorder's resident memory
(VmRSS of /proc/<pid>/status, sampled every --rss-every s) as a time series,
and its growth per minute while the stream runs, after the first --warmup
seconds (default: the first minute): the least-squares slope and the end
points' difference (goal: flat); the load average. The last line says it in
words.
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


def growth_per_minute(samples, start_s: float, end_s: float) -> dict:
    """The recorder's RSS growth [KiB per minute] over samples in
    [start_s, end_s]: least-squares slope and (last - first) / elapsed."""
    points = [(t, r) for t, r in samples if start_s <= t <= end_s]
    result = {"from_s": start_s, "to_s": round(end_s, 1), "samples": len(points),
              "slope_kib_per_min": slope_per_minute(points, start_s),
              "endpoints_kib_per_min": None}
    if len(points) >= 2 and points[-1][0] > points[0][0]:
        (t0, r0), (t1, r1) = points[0], points[-1]
        result["endpoints_kib_per_min"] = round(60.0 * (r1 - r0) / (t1 - t0), 1)
    if result["slope_kib_per_min"] is not None:
        result["slope_kib_per_min"] = round(result["slope_kib_per_min"], 1)
    return result


def resolved_counts(node, counts: dict) -> dict:
    """{topic: n} with every topic resolved as `node` resolves it (namespace,
    remappings): the names the recorder subscribes to and the bag records."""
    resolved = {}
    for topic, n in counts.items():
        name = node.resolve_topic_name(topic)
        resolved[name] = resolved.get(name, 0) + n
    return resolved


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
    parser.add_argument("--warmup", type=float, default=60.0,
                        help="seconds of streaming left out of the memory growth")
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
    from meteorot_ros.ros import topics
    rclpy.init()
    depth = [Parameter("trajectory_depth", value=args.depth)] if args.depth > 0 else []
    node = SimulatorNode(parameter_overrides=depth + [
        Parameter("count", value=args.flights),
        Parameter("sample_interval", value=args.sample_interval),
        Parameter("markers", value=False), Parameter("workers", value=1),
        Parameter("max_publish_rate", value=args.rate), Parameter("ack_timeout", value=300.0)])
    managed = hasattr(node, "trigger_configure")
    if managed:
        # a managed simulator: configured (its publishers exist) but never
        # activated, so that its own emitter stays idle and this loop alone
        # publishes (its integrators go through `count` = --flights once)
        from rclpy.lifecycle import TransitionCallbackReturn
        if node.trigger_configure() != TransitionCallbackReturn.SUCCESS:
            raise SystemExit(f"soak: simulator configure refused: "
                             f"{getattr(node, 'configure_error', None)}")
    flights = [integrate_member(node.params, i) for i in range(args.flights)]
    per_flight = [len(f.samples) for f in flights]

    rss, stop = [], threading.Event()
    counts_over_time = []

    t0 = None

    def sampler():
        while not stop.is_set():
            r = rss_kib(stats.pid)
            if r is not None:
                rss.append((round(time.monotonic() - t0, 1), r))
            counts_over_time.append((round(time.monotonic() - t0, 1), sum(node.published.values())))
            stop.wait(args.rss_every)

    node.wait_for_subscribers()
    t0 = time.monotonic()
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
    streamed_until = time.monotonic() - t0           # on the samples' time axis
    streamed = sum(node.published.values())
    node.publish_complete(0, k, offset)
    # the population_complete marker included; under the resolved names, as
    # the bag has them
    published = resolved_counts(node, node.published)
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
    # what the recorder subscribes to (its default `topics`), resolved as the
    # simulator resolves its names (both nodes are in the root namespace)
    recordable = {node.resolve_topic_name(t) for t in topics.SIMULATOR_TOPICS}
    lost = {t: n - recorded.get(t, 0) for t, n in published.items() if t in recordable}
    not_recorded = {t: n for t, n in published.items() if t not in recordable}
    growth = growth_per_minute(rss, args.warmup, streamed_until)
    report = {
        "minutes": args.minutes, "streamed_s": round(streamed_s, 1),
        "meteoroids_published": k, "samples_per_flight": per_flight,
        "published": published, "recorded": recorded, "lost": lost,
        "published_not_recorded": not_recorded,
        "lost_total": sum(lost.values()),
        "rate_msg_per_s": round(streamed / streamed_s, 1),
        "recorder_exit": stats.returncode, "bag_complete": info.complete,
        "rss_kib": rss, "rss_first_kib": rss[0][1] if rss else None,
        "rss_last_kib": rss[-1][1] if rss else None,
        "rss_max_kib": max((r for _, r in rss), default=None),
        "rss_slope_kib_per_min_after_1min": slope_per_minute(rss, 60.0),
        "rss_growth_while_streaming": growth,
        "published_over_time": counts_over_time,
        "loadavg_before": load_before, "loadavg_after": os.getloadavg(),
        "trajectory_depth": int(node.params["trajectory_depth"]),
        "cpus": os.cpu_count(), "out": str(out),
    }
    text = {k: v for k, v in report.items() if k not in ("rss_kib", "published_over_time")}
    print(json.dumps(text, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    if growth["slope_kib_per_min"] is None:
        memory = (f"too few samples after the first {args.warmup:g} s of streaming "
                  f"({growth['samples']}; run longer or lower --warmup / --rss-every)")
    else:
        memory = (f"{growth['slope_kib_per_min']:+.1f} KiB/min (least squares), "
                  f"{growth['endpoints_kib_per_min']:+.1f} KiB/min (end points), "
                  f"{args.warmup:g} s .. {streamed_until:.0f} s of streaming")
    print(f"lost_total {report['lost_total']}; recorder exit {stats.returncode}; "
          f"recorder memory growth: {memory}")
    if managed:
        node.trigger_shutdown()              # stops its integrators
    node.destroy_node()
    rclpy.shutdown()
    return 0 if report["lost_total"] == 0 and stats.returncode == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
