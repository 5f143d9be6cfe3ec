"""A burst of final states into the recorder (inside the test's namespace).

    python scenario_burst.py OUT N ROCK

Starts the statistics node (a separate process, recording OUT/bag), then a
SimulatorNode in this process that publishes N synthetic final states as
fast as it can -- far beyond Fast DDS's default KEEP_ALL resource limit of
5,000 samples -- and its population_complete marker. Prints a JSON report.
"""

import dataclasses
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))


def synthetic_state(i):
    from meteorot_ros.physics.final_state import FinalState
    values = {}
    for field in dataclasses.fields(FinalState):
        values[field.name] = {"int": 0, "float": 0.5, "bool": True}.get(field.type, "x")
    values.update(meteoroid_id=i, outcome="ejected", gas_model="M2002-050",
                  interaction="diffuse", size=0.01, shape_set="gravel", spin_frequency=1.0 + i,
                  rotation_mode="LAM")
    return FinalState(**values)


def main():
    out, n, rock = Path(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
    env = dict(os.environ)
    stats = subprocess.Popen(
        [sys.executable, "-m", "meteorot_ros.ros.statistics_node", "--ros-args",
         "-p", f"bag_path:={out / 'bag'}", "-p", f"summary_file:={out / 'summary.json'}",
         "-p", f"n_bootstrap:={os.environ.get('BURST_BOOTSTRAP', '0')}", "-p", f"summary_period:={os.environ.get('BURST_PERIOD', '1000.0')}", "-p", "drain_timeout:=60.0"],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    import rclpy
    from meteorot_ros.ros import conversions as conv
    from meteorot_ros.ros.simulator_node import SimulatorNode
    from rclpy.parameter import Parameter
    rclpy.init()
    node = SimulatorNode(parameter_overrides=[
        Parameter("shape", value=rock), Parameter("sample_interval", value=0.0),
        Parameter("publish_clock", value=False), Parameter("count", value=n),
        Parameter("ack_timeout", value=120.0)])
    node.trigger_configure()        # publishers, not the emitter (that is activate)
    node.wait_for_subscribers()
    started = time.monotonic()
    for i in range(n):
        node._publish(conv.TOPIC_FINAL_STATE, conv.final_state_to_msg(synthetic_state(i), i))
    published_in = time.monotonic() - started
    node.publish_complete(0, n, float(n))
    try:
        stats_out, _ = stats.communicate(timeout=150)
    except subprocess.TimeoutExpired:
        stats.kill()
        stats_out, _ = stats.communicate()
    print(json.dumps({"published": node.published, "seconds": published_in,
                      "backpressure_waits": node.backpressure_waits,
                      "statistics_status": stats.returncode,
                      "statistics_log": stats_out[-1500:]}), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    os._exit(0)


if __name__ == "__main__":
    main()
