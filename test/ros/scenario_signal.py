"""Signal a recorder mid-run (run inside the test's network namespace).

    python scenario_signal.py OUT SIGNAL PARAMS_YAML

Starts the statistics node (recording OUT/bag) and a simulator as separate
processes, waits until the bag holds a complete chunk with final states in
it (the run is well under way and far from done), sends SIGNAL (INT, TERM
or KILL) to the recorder, stops the simulator, and prints a JSON report.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from meteorot_ros.cli.run import _node_command  # noqa: E402


def main():
    out, signame, params = Path(sys.argv[1]), sys.argv[2], Path(sys.argv[3])
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    logs = {name: open(out / f"{name}.log", "w") for name in ("statistics", "simulator")}
    stats = subprocess.Popen(_node_command("meteorot_ros.ros.statistics_node", params,
                                           ["-p", f"bag_path:={out / 'bag'}"]),
                             env=env, stdout=logs["statistics"], stderr=subprocess.STDOUT)
    sim = subprocess.Popen(_node_command("meteorot_ros.ros.simulator_node", params),
                           env=env, stdout=logs["simulator"], stderr=subprocess.STDOUT)
    from meteorot_ros.bags.reader import read_bag
    deadline = time.monotonic() + 120
    final_states = 0
    while time.monotonic() < deadline and stats.poll() is None:
        try:
            final_states = sum(1 for _ in read_bag(out / "bag", topics=["/meteorot/final_state"],
                                                        allow_incomplete=True))
        except Exception:
            final_states = 0
        if final_states >= 2:
            break
        time.sleep(0.2)
    sim_log = (out / "simulator.log").read_text()
    done_before = sim_log.count("meteoroid ") - sim_log.count("simulating meteoroids")
    stats.send_signal(getattr(signal, f"SIG{signame}"))
    try:
        stats_status = stats.wait(timeout=30)
    except subprocess.TimeoutExpired:
        stats.kill()
        stats_status = "hung"
    sim.send_signal(signal.SIGINT)
    try:
        sim_status = sim.wait(timeout=30)
    except subprocess.TimeoutExpired:
        sim.kill()
        sim_status = "hung"
    for log in logs.values():
        log.close()
    print(json.dumps({"statistics_status": stats_status, "simulator_status": sim_status,
                      "final_states_seen_before_signal": final_states,
                      "simulator_done_before_signal": done_before}))


if __name__ == "__main__":
    main()
