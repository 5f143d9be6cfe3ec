"""Replay a bag into a fresh statistics node (inside the test's namespace).

    python scenario_replay.py BAG OUT_BAG RATE [sim]

Starts a statistics node recording OUT_BAG (as a separate process), then
`meteorot replay BAG --rate RATE --wait-for-subscribers 1`; with `sim`, both
run with use_sim_time true (the recorder's clock then follows the replayed
/clock, which stops with the bag's last message); the recorder ends
by itself when the replayed population_complete marker and every message it
announces have arrived. Prints a JSON report with the replay's wall time.
"""

import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1]))


def summary_listener(done, received, listening):
    """This process listens to /meteorot/summary of the (other) statistics process
    (`listening` is set once it has matched the statistics node's publisher)."""
    import rclpy
    from rclpy.serialization import deserialize_message
    from meteorot_ros.ros import conversions as conv
    from meteorot_ros.ros import qos
    rclpy.init()
    node = rclpy.create_node("summary_listener")

    def on_summary(data):
        msg = deserialize_message(data, conv.DiagnosticArray)
        summaries, complete = conv.summary_from_msg(msg)
        received.append({"complete": complete, "summaries": summaries})
        if complete:
            done.set()
    sub = node.create_subscription(conv.DiagnosticArray, conv.TOPIC_SUMMARY, on_summary,
                                   qos.recorder_qos(conv.TOPIC_SUMMARY), raw=True)
    while not done.is_set() and rclpy.ok():
        rclpy.spin_once(node, timeout_sec=0.1)
        if sub.get_publisher_count() > 0:
            listening.set()
    node.destroy_node()
    rclpy.shutdown()


def main():
    import threading
    bag, out, rate = sys.argv[1], Path(sys.argv[2]), sys.argv[3]
    sim = sys.argv[4:5] == ["sim"]
    env = dict(os.environ)
    done, received, listening = threading.Event(), [], threading.Event()
    listener = threading.Thread(target=summary_listener, args=(done, received, listening),
                                daemon=True)
    listener.start()
    stats = subprocess.Popen(
        [sys.executable, "-m", "meteorot_ros.ros.statistics_node", "--ros-args",
         "-p", f"bag_path:={out}", "-p", "n_bootstrap:=200", "-p", "drain_timeout:=20.0",
         *(["-p", "use_sim_time:=true"] if sim else [])],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    # the replay starts once the listener hears the statistics node, so that
    # discovery cannot lose it a summary, however slow (the deadline bounds a hang)
    deadline = time.monotonic() + 120
    while not listening.wait(0.05) and stats.poll() is None and time.monotonic() < deadline:
        pass
    try:
        replay = subprocess.run([sys.executable, str(HERE / "cli_main.py"), "replay", bag,
                                 "--rate", rate, "--wait-for-subscribers", "1",
                                 *(["--use-sim-time"] if sim else [])],
                                env=env, capture_output=True, text=True, timeout=100)
    except BaseException:
        stats.kill()                    # a replay that hung leaves no recorder behind
        stats.communicate()
        raise
    try:
        stats_out, _ = stats.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        stats.kill()
        stats_out, _ = stats.communicate()
    done.wait(60)                       # set at once when the final summary came
    match = re.search(r"published (\d+) messages in ([0-9.]+) s", replay.stdout)
    print(json.dumps({"replay_status": replay.returncode, "statistics_status": stats.returncode,
                      "play_seconds": float(match.group(2)) if match else None,
                      "published": int(match.group(1)) if match else None,
                      "replay_stdout": replay.stdout[-2000:],
                      "replay_stderr": replay.stderr[-2000:],
                      "statistics_log": stats_out[-2000:],
                      "summaries_received": received}))
    if replay.returncode != 0 or stats.returncode != 0:
        sys.exit(1)


if __name__ == "__main__":
    main()
