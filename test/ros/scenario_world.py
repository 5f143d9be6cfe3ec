"""A stand-in host that owns the comet: its heliocentric state and a spacecraft.

Run by test_world.py inside the tests' DDS isolation:

    scenario_world.py OUT ROCK

The simulator runs with comet_state_source topic and publish_comet_frame
false, the statistics node records its streams, the host's comet state and
the host's spacecraft odometry (host_topics), each a separate process. This
process is the host. It first publishes nothing for 3 s of watching (the
simulator must hold its releases), then publishes the comet's state (0.5 AU
from the Sun, along an axis-free direction, moving at 30 km/s) and its
spacecraft's pose in the same heliocentric frame at 20 Hz until the
population is complete. It prints one JSON line of what it saw.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry

from scenario_cosim import DEEP, start, stop_all, wait_until

AU = 1.495978707e11
HOST_FRAME = "heliocentric"
COMET_DIRECTION = np.array([0.48, -0.6, 0.64]) / np.linalg.norm([0.48, -0.6, 0.64])
COMET_POSITION = 0.5 * AU * COMET_DIRECTION
COMET_VELOCITY = 3.0e4 * np.cross(COMET_DIRECTION, [0.0, 0.0, 1.0]) / np.linalg.norm(
    np.cross(COMET_DIRECTION, [0.0, 0.0, 1.0]))
# the spacecraft: 40 km from the comet centre, turned about an axis-free axis
SPACECRAFT_POSITION = COMET_POSITION + np.array([2.5e4, -3.0e4, 1.0e4])
SPACECRAFT_ROTATION = np.array([0.2, -0.3, 0.4, 0.8]) / np.linalg.norm([0.2, -0.3, 0.4, 0.8])
COUNT = 4


def odometry(frame: str, child: str, position, rotation=(0.0, 0.0, 0.0, 1.0),
             velocity=(0.0, 0.0, 0.0)) -> Odometry:
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id = frame, child
    p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    p.x, p.y, p.z = (float(c) for c in position)
    q.x, q.y, q.z, q.w = (float(c) for c in rotation)
    v.x, v.y, v.z = (float(c) for c in velocity)
    return msg


class WorldHost(Node):
    def __init__(self):
        super().__init__("host")
        self.lock = threading.Lock()
        self.diagnostics = []
        self.odometry = 0
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, DEEP)
        self.create_subscription(Odometry, "meteorot/odometry", self._on_odometry, DEEP)
        self.comet_pub = self.create_publisher(Odometry, "meteorot/comet_state", 10)
        self.spacecraft_pub = self.create_publisher(Odometry, "/spacecraft/odometry", 10)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name.startswith("meteorot:"):
                with self.lock:
                    self.diagnostics.append({kv.key: kv.value for kv in status.values})

    def _on_odometry(self, msg):
        with self.lock:
            self.odometry += 1

    def latest(self) -> dict:
        with self.lock:
            return dict(self.diagnostics[-1]) if self.diagnostics else {}

    def publish_world(self):
        stamp = self.get_clock().now().to_msg()
        comet = odometry(HOST_FRAME, "comet", COMET_POSITION, velocity=COMET_VELOCITY)
        spacecraft = odometry(HOST_FRAME, "spacecraft", SPACECRAFT_POSITION,
                              SPACECRAFT_ROTATION)
        comet.header.stamp = spacecraft.header.stamp = stamp
        self.comet_pub.publish(comet)
        self.spacecraft_pub.publish(spacecraft)


def main():
    out, rock = Path(sys.argv[1]), sys.argv[2]
    out.mkdir(parents=True, exist_ok=True)
    rclpy.init()
    host = WorldHost()
    executor = SingleThreadedExecutor()
    executor.add_node(host)
    threading.Thread(target=executor.spin, daemon=True).start()
    statistics = start("statistics_node", {
        "bag_path": str(out / "bag"), "summary_file": str(out / "summary.json"),
        "n_bootstrap": 0, "topics": "[meteorot/final_state,meteorot/inertia,"
                                    "meteorot/odometry,meteorot/comet_state]",
        "host_topics": "[/spacecraft/odometry]",
        "host_topic_types": "[nav_msgs/msg/Odometry]"},
        out / "statistics.log")
    simulator = start("simulator_node", {
        "shape": rock, "size": 0.01, "rtol": 1.0e-6, "sample_interval": 600.0,
        "markers": False, "workers": 1, "seed": 7, "count": COUNT,
        "comet_state_source": "topic", "publish_comet_frame": False,
        "wait_for_subscribers": 1, "diagnostics_period": 0.2}, out / "simulator.log")
    procs = [statistics, simulator]
    report = {}
    try:
        wait_until(lambda: int(host.latest().get("releases_held_for_comet_state", 0)) >= 1,
                   120, "a release held for the comet state")
        time.sleep(3.0)                         # 3 s watched without a comet state
        report["held"] = host.latest()
        with host.lock:
            report["odometry_before_state"] = host.odometry
        deadline = time.monotonic() + 240
        while statistics.poll() is None and time.monotonic() < deadline:
            host.publish_world()
            time.sleep(0.05)
        report["after"] = host.latest()
        report["exits"] = [statistics.wait(timeout=30), None]
    finally:
        stop_all(procs)
    report["exits"][1] = simulator.returncode
    report["comet_position"] = COMET_POSITION.tolist()
    report["spacecraft"] = [SPACECRAFT_POSITION.tolist(), SPACECRAFT_ROTATION.tolist()]
    print(json.dumps(report), flush=True)
    os._exit(0)


if __name__ == "__main__":
    main()
