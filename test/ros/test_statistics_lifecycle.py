"""The `statistics` node as a managed (lifecycle) node, and its bag log times
in simulation time (docs/reference/ros-interface.md, "Co-simulation").

Each test runs one scenario of this module as a separate process inside the
test's network namespace (`python test_statistics_lifecycle.py SCENARIO OUT`,
as the other scenario_*.py scripts run; the pytest process never joins DDS):
it starts a statistics node process, drives it as any lifecycle client does,
with lifecycle_msgs services only (ChangeState, GetState,
GetAvailableTransitions), plays a stand-in simulator where needed, and
prints a JSON report that the test checks. Every wait is on a condition with
a generous deadline; no verdict depends on how fast the machine is.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEADLINE = 120.0          # s: the most any one condition is waited for (never reached)
SIM_T0 = 5000.0          # s: the stand-in's simulation time, far from wall time
SIM_STEP = 0.5           # s of sim time between its /clock messages
SIM_STEPS = 20
LOOKAHEAD = 3.0          # s: its wrenches are stamped this far ahead of the clock


# --- the scenarios (run in a child process) --------------------------------------------

class Client:
    """A lifecycle client of one node, and a stand-in simulator, in one rclpy node."""

    def __init__(self, node_name: str):
        import rclpy
        from lifecycle_msgs.srv import ChangeState, GetAvailableTransitions, GetState
        from meteorot_ros.ros import conversions as conv
        from meteorot_ros.ros import qos
        self.rclpy = rclpy
        self.conv = conv
        self.node = rclpy.create_node("lifecycle_client")
        self.target = node_name
        self.change = self.node.create_client(ChangeState, f"/{node_name}/change_state")
        self.get = self.node.create_client(GetState, f"/{node_name}/get_state")
        self.available = self.node.create_client(
            GetAvailableTransitions, f"/{node_name}/get_available_transitions")
        self.pubs = {topic: self.node.create_publisher(conv.TOPIC_TYPES[topic], topic,
                                                       qos.publisher_qos(topic))
                     for topic in (conv.TOPIC_FINAL_STATE, conv.TOPIC_ODOMETRY,
                                   conv.TOPIC_WRENCH, conv.TOPIC_CLOCK)}
        self.published = {topic: 0 for topic in self.pubs}
        self.summaries = []
        self.node.create_subscription(conv.DiagnosticArray, conv.TOPIC_SUMMARY,
                                      self._on_summary, qos.recorder_qos(conv.TOPIC_SUMMARY))

    def _on_summary(self, msg):
        summaries, complete = self.conv.summary_from_msg(msg)
        self.summaries.append((summaries, complete))

    def released(self) -> int:
        """Meteoroids in the latest summary the recorder published."""
        if not self.summaries:
            return 0
        return sum(int(s["n_released"]) for s in self.summaries[-1][0].values())

    def spin_for(self, seconds: float):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def spin_until(self, condition, what: str, deadline: float = DEADLINE):
        end = time.monotonic() + deadline
        while not condition():
            if time.monotonic() > end:
                raise TimeoutError(f"not within {deadline} s: {what}")
            self.rclpy.spin_once(self.node, timeout_sec=0.05)

    def call(self, client, request):
        self.spin_until(lambda: client.service_is_ready(), f"{client.srv_name} available")
        future = client.call_async(request)
        self.spin_until(future.done, f"reply of {client.srv_name}")
        return future.result()

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState
        return self.call(self.get, GetState.Request()).current_state.label

    def transitions(self) -> list:
        from lifecycle_msgs.srv import GetAvailableTransitions
        reply = self.call(self.available, GetAvailableTransitions.Request())
        return sorted(t.transition.label for t in reply.available_transitions)

    def transition(self, label: str) -> bool:
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState
        ids = {"configure": Transition.TRANSITION_CONFIGURE,
               "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE,
               "cleanup": Transition.TRANSITION_CLEANUP}
        request = ChangeState.Request()
        if label in ids:
            request.transition.id = ids[label]
        else:                           # shutdown: by label (from any primary state)
            request.transition.label = label
        return bool(self.call(self.change, request).success)

    def step(self, label: str, log: list) -> None:
        """One transition, then get_state: both into the report."""
        ok = self.transition(label)
        log.append({"transition": label, "success": ok, "state": self.state()})

    def wait_subscribed(self, topics):
        self.spin_until(lambda: all(self.pubs[t].get_subscription_count() >= 1
                                    for t in topics), f"the recorder subscribes to {topics}")

    def publish(self, topic, msg):
        self.pubs[topic].publish(msg)
        self.published[topic] += 1

    def final_state(self, meteoroid_id: int, stamp: float):
        sys.path.insert(0, str(HERE))
        from scenario_burst import synthetic_state
        self.publish(self.conv.TOPIC_FINAL_STATE,
                     self.conv.final_state_to_msg(synthetic_state(meteoroid_id), stamp))

    def close(self):
        self.node.destroy_node()


def start_node(out: Path, name: str, *params, env=None) -> tuple:
    """A statistics node process named `name`, its log in out/<name>.log."""
    log_path = out / f"{name}.log"
    log = open(log_path, "w")
    command = [sys.executable, "-m", "meteorot_ros.ros.statistics_node", "--ros-args",
               "-r", f"__node:={name}", "-p", "n_bootstrap:=0", "-p", "summary_period:=0.05"]
    for p in params:
        command += ["-p", p]
    env = dict(env or os.environ, RCUTILS_LOGGING_BUFFERED_STREAM="0")
    proc = subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT)
    return proc, log, log_path


def wait_exit(proc, deadline: float = DEADLINE):
    try:
        return proc.wait(timeout=deadline)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return "hung"


def log_lines(path: Path, text: str) -> int:
    return path.read_text(errors="replace").count(text)


def scenario_cycle(out: Path) -> dict:
    """autostart:=false; configure, activate, deactivate, activate, (a
    refused cleanup from active), deactivate, cleanup, shutdown, with
    get_state after each; final states sent while inactive are dropped."""
    from meteorot_ros.ros import conversions as conv
    proc, log, log_path = start_node(out, "statistics", "autostart:=false",
                                     f"bag_path:={out / 'bag'}")
    client = Client("statistics")
    steps = []
    try:
        steps.append({"transition": None, "state": client.state(),
                      "available": client.transitions()})
        bag_before_configure = (out / "bag").exists()
        client.step("configure", steps)
        steps[-1]["bag_exists"] = (out / "bag").exists()
        # configured, never active: no subscription yet, so a simulator that
        # waits for its subscribers does not start before the recorder records
        client.spin_for(1.0)
        steps[-1]["subscribers"] = client.pubs[conv.TOPIC_FINAL_STATE].get_subscription_count()
        client.step("activate", steps)
        client.wait_subscribed([conv.TOPIC_FINAL_STATE])
        for i in range(3):
            client.final_state(i, 2.0 + i)
        client.spin_until(lambda: client.released() >= 3, "a summary of 3 meteoroids")
        steps[-1]["released"] = client.released()
        client.step("deactivate", steps)
        client.final_state(200, 6.0)
        # inactive after an active period: what arrives is dropped (logged once)
        client.spin_until(lambda: log_lines(log_path, "dropping") >= 1,
                          "the recorder reports a message dropped while inactive")
        client.step("activate", steps)
        client.final_state(3, 7.0)
        client.spin_until(lambda: client.released() >= 4, "a summary of 4 meteoroids")
        steps[-1]["released"] = client.released()
        client.step("cleanup", steps)              # not from active: refused
        client.step("deactivate", steps)
        client.step("cleanup", steps)
        steps[-1]["bag_closed"] = (out / "bag" / "metadata.yaml").is_file()
        client.step("configure", steps)            # the bag exists now: refused
        # shutdown ends the node process by itself, once it has replied
        ok = client.transition("shutdown")
        steps.append({"transition": "shutdown", "success": ok})
    finally:
        client.close()
        status = wait_exit(proc)
        log.close()
    return {"steps": steps, "bag_before_configure": bag_before_configure,
            "status": status, "log": log_path.read_text(errors="replace")[-4000:]}


def scenario_refuse(out: Path) -> dict:
    """Two nodes with autostart:=false whose configure breaks a rule: topics
    without meteorot/final_state, and a bag_path that exists."""
    existing = out / "existing_bag"
    existing.mkdir()
    cases = {"no_final_state": ["topics:=[meteorot/odometry,/clock]"],
             "bag_exists": [f"bag_path:={existing}"]}
    procs = {name: start_node(out, name, "autostart:=false", *params)
             for name, params in cases.items()}
    report = {}
    try:
        for name in cases:
            client = Client(name)
            try:
                before = client.state()
                ok = client.transition("configure")
                after = client.state()
                # refused again the same way, and the node still shuts down
                again = client.transition("configure")
                shutdown = client.transition("shutdown")
            finally:
                client.close()
            report[name] = {"before": before, "configure": ok, "after": after,
                            "configure_again": again, "shutdown": shutdown}
    finally:
        for name, (proc, log, log_path) in procs.items():
            report.setdefault(name, {})["status"] = wait_exit(proc)
            log.close()
            report[name]["log"] = log_path.read_text(errors="replace")[-4000:]
    report["existing"] = str(existing)
    return report


def scenario_sim_time(out: Path) -> dict:
    """use_sim_time:=true (autostart): a stand-in publishes /clock from
    SIM_T0 and Odometry, WrenchStamped (stamped LOOKAHEAD ahead of the clock)
    and final states on that axis, then its population_complete marker; the
    recorder completes; then deactivate, cleanup, shutdown."""
    from meteorot_ros.ros import conversions as conv
    from meteorot_ros.ros.conversions import PopulationComplete
    proc, log, log_path = start_node(out, "statistics", "use_sim_time:=true",
                                     f"bag_path:={out / 'bag'}", "exit_when_complete:=false",
                                     "drain_timeout:=60.0")
    client = Client("statistics")
    report = {}
    try:
        client.wait_subscribed(list(client.pubs))
        # before any /clock: the log time is the message's own stamp
        client.final_state(0, SIM_T0)
        client.spin_until(lambda: client.released() >= 1, "the first final state recorded")
        meteoroids = 1
        for k in range(1, SIM_STEPS + 1):
            t = SIM_T0 + k * SIM_STEP
            client.publish(conv.TOPIC_CLOCK, conv.clock_msg(t))
            odometry = conv.Odometry()
            odometry.header.stamp = conv.stamp_from_seconds(t)
            odometry.header.frame_id = conv.COMET_FRAME
            odometry.child_frame_id = conv.meteoroid_frame(k % 3)
            odometry.pose.pose.orientation.w = 1.0
            client.publish(conv.TOPIC_ODOMETRY, odometry)
            wrench = conv.WrenchStamped()
            wrench.header.stamp = conv.stamp_from_seconds(t + LOOKAHEAD)
            wrench.header.frame_id = conv.meteoroid_frame(k % 3)
            client.publish(conv.TOPIC_WRENCH, wrench)
            if k % 5 == 0:
                client.final_state(meteoroids, t)
                meteoroids += 1
            client.rclpy.spin_once(client.node, timeout_sec=0.01)
        end = SIM_T0 + SIM_STEPS * SIM_STEP
        published = dict(client.published)
        published[conv.TOPIC_FINAL_STATE] += 1          # the marker itself
        published = {client.pubs[t].topic_name: n for t, n in published.items()}
        client.publish(conv.TOPIC_FINAL_STATE, conv.population_complete_msg(PopulationComplete(
            source="/stand_in", seed=0, first_index=0, count=meteoroids,
            published=published, end_time=end, first_id=0)))
        client.spin_until(lambda: client.summaries and client.summaries[-1][1],
                          "the final summary", deadline=90.0)
        report["released"] = client.released()
        report["steps"] = []
        client.step("deactivate", report["steps"])
        client.step("cleanup", report["steps"])
        report["steps"].append({"transition": "shutdown",
                                "success": client.transition("shutdown")})
        report["published"] = published
        report["meteoroids"] = meteoroids
    finally:
        client.close()
        report["status"] = wait_exit(proc)
        log.close()
        report["log"] = log_path.read_text(errors="replace")[-4000:]
    return report


SCENARIOS = {"cycle": scenario_cycle, "refuse": scenario_refuse, "sim_time": scenario_sim_time}


def scenario_main(argv) -> int:
    import rclpy
    name, out = argv[0], Path(argv[1])
    out.mkdir(parents=True, exist_ok=True)
    rclpy.init()
    try:
        report = SCENARIOS[name](out)
    finally:
        rclpy.shutdown()
    print(json.dumps(report), flush=True)
    return 0


# --- the tests --------------------------------------------------------------------------

def run_scenario(name: str, out: Path, env, timeout: float = 120) -> dict:
    from ros_helpers import run_isolated
    result = run_isolated([sys.executable, Path(__file__), name, out], env, timeout=timeout)
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_lifecycle_client_drives_the_recorder(tmp_path, ros_env):
    """A lifecycle client takes a statistics node started with
    autostart:=false through every transition; it records only while active,
    and shutdown ends its process (status 0) with the bag closed."""
    report = run_scenario("cycle", tmp_path, ros_env)
    steps = report["steps"]
    log = report["log"]
    assert steps[0]["state"] == "unconfigured", log
    assert {"configure", "shutdown"} <= set(steps[0]["available"]), steps[0]
    assert not report["bag_before_configure"], "nothing is opened before configure"
    expected = [("configure", True, "inactive"), ("activate", True, "active"),
                ("deactivate", True, "inactive"), ("activate", True, "active"),
                ("cleanup", False, "active"), ("deactivate", True, "inactive"),
                ("cleanup", True, "unconfigured"), ("configure", False, "unconfigured"),
                ("shutdown", True, None)]
    assert [(s["transition"], s["success"], s.get("state")) for s in steps[1:]] == expected, \
        (steps, log)
    assert steps[1]["bag_exists"]
    assert steps[1]["subscribers"] == 0        # subscribed at the first activate
    assert steps[2]["released"] == 3 and steps[4]["released"] == 4
    assert steps[7]["bag_closed"]
    assert report["status"] == 0, log
    assert "already exists" in log                 # the refused second configure
    # the bag holds what arrived while active, nothing of the inactive periods
    from meteorot_ros.bags.reader import bag_info, read_bag
    from meteorot_ros.ros import conversions as conv
    from rclpy.serialization import deserialize_message
    info = bag_info(tmp_path / "bag")
    assert info.complete
    ids = sorted(conv.final_state_from_msg(deserialize_message(r.data, conv.DiagnosticArray))
                 .meteoroid_id for r in read_bag(tmp_path / "bag",
                                                 topics=[conv.TOPIC_FINAL_STATE]))
    assert ids == [0, 1, 2, 3]


def test_a_configure_that_breaks_a_rule_fails_and_stays_unconfigured(tmp_path, ros_env):
    report = run_scenario("refuse", tmp_path, ros_env)
    for name, named in (("no_final_state", "meteorot/final_state"),
                        ("bag_exists", report["existing"])):
        case = report[name]
        assert case["before"] == "unconfigured", case
        assert case["configure"] is False and case["configure_again"] is False, case
        assert case["after"] == "unconfigured", case
        assert case["shutdown"] is True and case["status"] == 0, case
        # the node's log names the parameter and the value, in one line
        lines = [line for line in case["log"].splitlines() if "[ERROR]" in line]
        assert len(lines) == 2, case["log"]          # one per refused configure
        assert all("statistics." in line and named in line for line in lines), lines
        assert "Traceback" not in case["log"]


def test_bag_log_times_follow_simulation_time(tmp_path, ros_env):
    """With use_sim_time true, every log time in the bag (read by the
    independent rosbags reader) is on the simulation axis: never before the
    stamp it logs, never past the latest sim time sent, and /clock at its
    own value; wall time (about 1.7e9 s) is nowhere."""
    report = run_scenario("sim_time", tmp_path, ros_env)
    log = report["log"]
    assert report["status"] == 0, log
    assert report["released"] == report["meteoroids"], report
    assert [(s["transition"], s["success"], s.get("state")) for s in report["steps"]] == [
        ("deactivate", True, "inactive"), ("cleanup", True, "unconfigured"),
        ("shutdown", True, None)], (report["steps"], log)
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    ns = 1_000_000_000
    first, last = int(SIM_T0 * ns), int((SIM_T0 + SIM_STEPS * SIM_STEP + LOOKAHEAD) * ns)
    per_topic = {}
    with AnyReader([tmp_path / "bag"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) \
            as reader:
        assert first <= reader.start_time and reader.end_time <= last + 1, \
            (reader.start_time, reader.end_time)
        for connection, log_time, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/clock":
                stamp = msg.clock.sec * ns + msg.clock.nanosec
            elif connection.topic in ("/tf", "/tf_static"):
                stamp = None
            else:
                stamp = msg.header.stamp.sec * ns + msg.header.stamp.nanosec
            per_topic.setdefault(connection.topic, []).append((log_time, stamp))
    for topic, published in report["published"].items():
        assert len(per_topic[topic]) == published, topic
    for topic, records in per_topic.items():
        times = [t for t, _ in records]
        assert times == sorted(times), f"{topic}: log times go back"
        assert all(first <= t <= last for t in times), (topic, times[:3], times[-3:])
        for log_time, stamp in records:
            if stamp is not None:
                assert log_time >= stamp, (topic, log_time, stamp)
    # /clock logs its own value; the first final state (before any /clock)
    # its stamp; the summaries their stamp (the latest final state seen)
    assert all(t == stamp for t, stamp in per_topic["/clock"])
    assert per_topic["/meteorot/final_state"][0] == (first, first)
    assert all(t == stamp for t, stamp in per_topic["/meteorot/summary"])
    # (the wrenches, stamped LOOKAHEAD ahead of the clock, are not logged
    # before their stamp either: checked above with every stamped message)
    # the bag's /tf shares the log times of the Odometry it comes from
    assert [t for t, _ in per_topic["/tf"]] == [t for t, _ in per_topic["/meteorot/odometry"]]
    # and the publish times equal the log times
    from meteorot_ros.bags.reader import read_bag
    assert all(r.publish_time_ns == r.log_time_ns for r in read_bag(tmp_path / "bag"))


if __name__ == "__main__":
    sys.exit(scenario_main(sys.argv[1:]))
