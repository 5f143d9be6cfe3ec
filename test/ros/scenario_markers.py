"""A viewer that joins late: the scenes of meteorot/marker from the publisher's history.

Run by test_markers.py inside the tests' DDS isolation:

    scenario_markers.py ROCK

Starts a simulator process (2 meteoroids, batch, `exit_when_done` false, so
that it stays up with its publishers after its population), waits with a
final-state subscriber for its population_complete status, and only then
creates a MarkerArray subscriber, transient local (as rviz/meteorot.rviz
subscribes; a volatile publisher would not even match it). It prints one
JSON line: how many arrays the simulator published (its own count), how many
the late subscriber got, the nucleus radius of the first array and the
meshes added and deleted over the arrays received; the test judges it.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import threading
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from diagnostic_msgs.msg import DiagnosticArray
from visualization_msgs.msg import Marker, MarkerArray

from meteorot_ros.ros import conversions as conv
from scenario_cosim import simulator_params, start, wait_until

LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def main(rock: str) -> None:
    rclpy.init()
    node = Node("late_viewer")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    done = []
    node.create_subscription(DiagnosticArray, conv.TOPIC_FINAL_STATE,
                             lambda m: done.append(m) if conv.is_population_complete(m)
                             else None, LATCHED)
    log = Path(tempfile.mkdtemp(prefix="meteorot-markers-")) / "simulator.log"
    proc = start("simulator_node", simulator_params(
        rock, count=2, markers=True, sample_interval=240.0, mesh_display_scale=100.0), log)
    try:
        wait_until(lambda: done, 120.0, "the population_complete status")
        complete = conv.population_complete_from_msg(done[0])
        published = complete.published[f"/{conv.TOPIC_MARKER}"]
        late = []
        node.create_subscription(MarkerArray, conv.TOPIC_MARKER, late.append, LATCHED)
        wait_until(lambda: len(late) >= published, 60.0, "the marker history")
        markers = [m for a in late for m in a.markers]
        report = {
            "published": published, "transient_local": len(late),
            "first_nucleus_radius": late[0].markers[0].scale.x / 2.0,
            "meshes_added": len({m.id for m in markers
                                 if m.ns == "meteoroid" and m.action == Marker.ADD}),
            "meshes_deleted": len({m.id for m in markers
                                   if m.ns == "meteoroid" and m.action == Marker.DELETE}),
        }
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        executor.shutdown(timeout_sec=2.0)
    print(json.dumps(report), flush=True)
    os._exit(0)                         # as the other scenarios: no rclpy teardown at exit


if __name__ == "__main__":
    main(sys.argv[1])
