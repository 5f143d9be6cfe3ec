"""The ROS environment of meteorot's processes, and the launch file's arguments.

`meteorot run` / `meteorot replay` keep every ROS variable the user set and
isolate the run where the user set none (`dds.run_environment`); the nodes'
own entry points take the environment as it is; a plain node with the ROS
defaults and LOCALHOST discovery on the run's domain sees an isolated run.
Real processes over real DDS: each scenario runs in one private network
namespace (when the host allows it) that has, besides `lo`, a veth pair both
of whose ends are in it, with an address -- the host's situation, where a
default participant announces a non-loopback address -- and nothing can leave
it. What rcl reads at rclpy.init is recorded in the processes (PROBE).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ros_helpers import (DATA, HERE, ROOT, TEST_COUNT, dds, meteorot_run_command,
                         run_isolated)

GOLDEN_BAG = DATA / "golden_bag"
NAMESPACE_ADDRESS = "10.254.254.1"   # of a veth pair both of whose ends are in the namespace

# Runs a module or script as __main__ with rclpy.init wrapped: the process's ROS
# variables at init, its RMW and domain go to the JSON lines file $METEOROT_PROBE.
PROBE = textwrap.dedent("""
    import json, os, runpy, sys
    import rclpy
    NAMES = %r
    _init = rclpy.init

    def init(*args, **kwargs):
        record = {"environ": {n: os.environ.get(n) for n in NAMES}}
        _init(*args, **kwargs)
        record["rmw"] = rclpy.get_rmw_implementation_identifier()
        record["domain_id"] = rclpy.get_default_context().get_domain_id()
        with open(os.environ["METEOROT_PROBE"], "a") as f:
            f.write(json.dumps(record) + "\\n")
    rclpy.init = init
    target, sys.argv = sys.argv[1], sys.argv[1:]
    if os.path.isfile(target):
        runpy.run_path(target, run_name="__main__")
    else:
        runpy.run_module(target, run_name="__main__", alter_sys=True)
""") % (dds.ROS_VARIABLES,)

# A plain rclpy node: counts the other publishers of /clock, takes /clock and
# meteorot/final_state (reliable, transient local) until it has `want` final
# states and one clock message (or a deadline that only bounds a hang).
OBSERVER = textwrap.dedent("""
    import json, sys, time
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    want = int(sys.argv[1])
    rclpy.init()
    node = rclpy.create_node("plain_observer")
    clocks, finals = [], []
    node.create_subscription(Clock, "/clock", clocks.append, 100)
    node.create_subscription(DiagnosticArray, "meteorot/final_state", finals.append,
        QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL))
    publishers, started, discovered = set(), time.monotonic(), None
    while time.monotonic() < started + 120 and not (clocks and len(finals) >= want):
        rclpy.spin_once(node, timeout_sec=0.05)
        publishers |= {i.node_name for i in node.get_publishers_info_by_topic("/clock")}
        if discovered is None and node.count_publishers("/clock"):
            discovered = time.monotonic() - started
    print(json.dumps({"clock_publishers": sorted(publishers), "clocks": len(clocks),
                      "discovered_s": discovered, "final_states": len(finals),
                      "rmw": rclpy.get_rmw_implementation_identifier(),
                      "domain_id": node.context.get_domain_id()}), flush=True)
""")

# Inside the namespace: starts the first command, reads its domain from its
# output where asked, starts the second with it; until the first ends, follows
# the UDP sockets of its process tree and (in a namespace) counts the UDP/IPv4
# frames on every interface but lo. Prints one JSON report.
DRIVER = textwrap.dedent(r"""
    import json, os, re, socket, subprocess, sys, threading
    spec = json.loads(sys.argv[1])

    def tree(pid):
        try:
            with open(f"/proc/{pid}/task/{pid}/children") as f:
                return [pid] + [p for kid in f.read().split() for p in tree(int(kid))]
        except OSError:
            return [pid]

    def udp_binds(pids):
        inodes = {}
        for pid in pids:
            try:
                links = [os.readlink(f"/proc/{pid}/fd/{fd}") for fd in os.listdir(f"/proc/{pid}/fd")]
                inodes.update({link[8:-1]: pid for link in links if link.startswith("socket:[")})
            except OSError:
                pass
        with open("/proc/net/udp") as f:
            rows = [line.split() for line in f.readlines()[1:]]
        return {(inodes[r[9]], r[1].split(":")[0], int(r[1].split(":")[1], 16))
                for r in rows if r[9] in inodes}

    def sniff(counts, done):
        raw = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(3))
        raw.settimeout(0.1)
        while not done.is_set():
            try:
                frame, address = raw.recvfrom(65535)
            except socket.timeout:
                continue
            if address[0] != "lo" and frame[12:14] == b"\x08\x00" and frame[23] == 17:
                counts[address[0]] = counts.get(address[0], 0) + 1

    first = subprocess.Popen(spec["first"]["argv"], env=spec["first"]["env"], text=True,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    lines, seen, done, packets = [], set(), threading.Event(), {} if spec["sniff"] else None

    def follow():
        while not done.wait(0.02):
            seen.update(udp_binds(tree(first.pid)[1:]))
    watcher = threading.Thread(target=follow, daemon=True)
    watcher.start()
    if spec["sniff"]:
        threading.Thread(target=sniff, args=(packets, done), daemon=True).start()
    second_env = dict(spec["second"]["env"])
    while spec["domain_from"]:
        lines.append(first.stdout.readline().rstrip("\n"))
        match = re.search(spec["domain_from"], lines[-1])
        if match or first.poll() is not None:
            second_env["ROS_DOMAIN_ID"] = match.group(1) if match else "unknown"
            break
    second = subprocess.Popen(spec["second"]["argv"], env=second_env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines += first.stdout.read().splitlines()
    first.wait()
    done.set()
    watcher.join()
    out, err = second.communicate(timeout=150)
    print(json.dumps({"interfaces": [n for _, n in socket.if_nameindex()],
                      "first": {"status": first.returncode, "output": lines},
                      "second": {"status": second.returncode, "output": out.splitlines(),
                                 "errors": err[-3000:]},
                      "udp_binds": sorted(seen), "udp_packets_off_lo": packets}))
""")


def _scenario(first, second, *, domain_from=None, timeout=240) -> dict:
    """Run DRIVER with two commands {argv, env} in one namespace; its report."""
    spec = {"first": first, "second": second, "domain_from": domain_from,
            "sniff": dds.netns_available()}
    command = [sys.executable, "-c", DRIVER, json.dumps(spec)]
    if spec["sniff"]:
        command = dds.netns_command(
            ["sh", "-c", f"ip link add meteorot0 type veth peer name meteorot1 && "
                         f"ip addr add {NAMESPACE_ADDRESS}/24 dev meteorot0 && "
                         f"ip link set meteorot1 up && ip link set meteorot0 up && "
                         f"exec \"$@\"", "sh", *command])
    result = subprocess.run(command, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    # the situation of a host: a default participant announces another address than lo
    assert [n for n in report["interfaces"] if n != "lo"], report["interfaces"]
    return report


def _plain_env(**ros) -> dict:
    """The environment of the test process without any ROS variable, plus `ros`."""
    env = {k: v for k, v in os.environ.items() if k not in dds.ROS_VARIABLES}
    env.pop("METEOROT_IN_NETNS", None)
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *paths])
    env["AMENT_PREFIX_PATH"] = sys.prefix
    env.update({k: str(v) for k, v in ros.items()})
    return env


def _probe(target, *args) -> list:
    return [sys.executable, "-c", PROBE, str(target), *map(str, args)]


@pytest.fixture
def user_ros(tmp_path, domain_claim) -> dict:
    """A user's ROS variables that still keep everything on this host, with a
    Fast DDS profile file of the user's own (shared memory and loopback)."""
    profile = tmp_path / "my_fastdds_profile.xml"
    profile.write_text(dds.PROFILE_XML.replace("meteorot_loopback_only", "my_own_profile"))
    return {"ROS_DOMAIN_ID": str(domain_claim.domain_id),
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": "127.0.0.1",
            "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "FASTRTPS_DEFAULT_PROFILES_FILE": str(profile)}


# --- must show: the environment ------------------------------------------------------

def test_a_run_with_nothing_set_is_isolated_and_a_plain_localhost_node_sees_it(
        tmp_path, rock_mesh):
    """`meteorot run` with none of the ROS variables set isolates the run (a
    claimed domain, LOCALHOST, the loopback profile, Fast DDS: one line says
    so), every receiving socket of its processes is on 127.0.0.1, and a plain
    rclpy node -- ROS defaults plus LOCALHOST, no profile -- on the run's domain
    counts the simulator's /clock publisher and receives /clock and every final
    state. The simulator waits for two final-state subscribers, the recorder
    and the plain node, so the run completes only if the plain node was
    discovered (a precondition, no sleep)."""
    out = tmp_path / "run"
    run = meteorot_run_command(out, rock_mesh, "--set=simulator.wait_for_subscribers=2",
                               timeout=200)
    observer = [sys.executable, "-c", OBSERVER, str(TEST_COUNT)]
    report = _scenario({"argv": run, "env": _plain_env()},
                       {"argv": observer,
                        "env": _plain_env(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")},
                       domain_from=r"on ROS_DOMAIN_ID (\d+),")
    output = "\n".join(report["first"]["output"])
    assert report["first"]["status"] == 0, output + report["second"]["errors"]
    domain = int(re.search(r"on ROS_DOMAIN_ID (\d+), discovery LOCALHOST", output).group(1))
    line, = [x for x in report["first"]["output"] if "ROS environment:" in x]
    assert f"honoured none (none set: the run is isolated); set by meteorot ROS_DOMAIN_ID=" \
           f"{domain}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, RMW_IMPLEMENTATION=" \
           f"rmw_fastrtps_cpp, FASTRTPS_DEFAULT_PROFILES_FILE={dds.profile_path()} (" in line
    assert all(name in line for name in dds.ROS_VARIABLES)
    seen = json.loads(report["second"]["output"][-1])
    assert seen["domain_id"] == domain and seen["rmw"] == "rmw_fastrtps_cpp"
    assert "simulator" in seen["clock_publishers"], seen
    assert seen["clocks"] > 0 and seen["final_states"] >= TEST_COUNT, seen
    # the run's receiving sockets (the domain's RTPS ports): both node processes,
    # every one on 127.0.0.1; and no UDP packet on any other interface
    first_port = 7400 + 250 * domain
    listening = [(pid, address) for pid, address, port in report["udp_binds"]
                 if first_port <= port < first_port + 250]
    assert len({pid for pid, _ in listening}) >= 2, report["udp_binds"]
    assert {address for _, address in listening} == {"0100007F"}, report["udp_binds"]
    if report["udp_packets_off_lo"] is not None:
        assert report["udp_packets_off_lo"] == {}, report["udp_packets_off_lo"]


def test_replay_keeps_the_users_ros_variables(tmp_path, domain_claim, user_ros):
    """A user's domain, discovery range, static peers, RMW and profile file
    reach rcl in `meteorot replay` unchanged (recorded at rclpy.init), meteorot
    sets none of its own, and a node in the user's environment receives the
    replayed final states and /clock."""
    ros = user_ros
    probe = tmp_path / "probe.jsonl"
    # the replay waits for the node's final-state subscription (reliable, transient
    # local), then plays; it waits for the node's acknowledgements before it ends
    replay = _probe(HERE / "cli_main.py", "replay", GOLDEN_BAG, "--rate", "50", "--topics",
                    "/clock", "/meteorot/final_state", "--wait-for-subscribers", "1")
    report = _scenario({"argv": [sys.executable, "-c", OBSERVER, str(TEST_COUNT)],
                        "env": _plain_env(**ros)},
                       {"argv": replay, "env": _plain_env(**ros, METEOROT_PROBE=probe)})
    replayed = "\n".join(report["second"]["output"])
    assert report["second"]["status"] == 0, replayed + report["second"]["errors"]
    line, = [x for x in report["second"]["output"] if "ROS environment:" in x]
    assert "set by meteorot none" in line, line
    assert all(f"{name}={value}" in line for name, value in ros.items()), line
    record, = map(json.loads, probe.read_text().splitlines())
    assert record["environ"] == {name: ros.get(name) for name in dds.ROS_VARIABLES}
    assert record["rmw"] == "rmw_fastrtps_cpp"
    assert record["domain_id"] == domain_claim.domain_id
    seen = json.loads(report["first"]["output"][-1])
    assert seen["domain_id"] == domain_claim.domain_id
    assert seen["final_states"] >= TEST_COUNT and seen["clocks"] > 0, seen


def test_replay_keeps_another_rmw_implementation():
    """No second RMW can be installed here (rmw_cyclonedds_cpp has no PyPI
    wheel): a replay told to use it must hand it to rcl -- whose check at load
    refuses it, naming it (status 102), since only Fast DDS is there -- instead
    of replacing it by Fast DDS. What meteorot fills in beside it is a fresh
    domain and LOCALHOST, and no Fast DDS profile."""
    result = run_isolated([sys.executable, HERE / "cli_main.py", "replay", GOLDEN_BAG,
                           "--topics", "/clock"],
                          _plain_env(RMW_IMPLEMENTATION="rmw_cyclonedds_cpp"), timeout=60,
                          check=False)
    assert result.returncode == 102, result.stdout + result.stderr
    assert "Expected RMW implementation identifier of 'rmw_cyclonedds_cpp'" in result.stderr
    line, = [x for x in result.stdout.splitlines() if "ROS environment:" in x]
    assert "honoured RMW_IMPLEMENTATION=rmw_cyclonedds_cpp;" in line, line
    filled = line.split("set by meteorot ")[1].split(" (")[0]
    assert re.fullmatch(r"ROS_DOMAIN_ID=\d+, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST",
                        filled), line


@pytest.mark.parametrize("entry_point, bad", [
    ("meteorot_ros.ros.simulator_node", "count:=-5"),
    ("meteorot_ros.ros.statistics_node", "summary_period:=0.0"),
    (str(Path(sys.prefix) / "bin" / "simulator"), "count:=-5"),           # console scripts
    (str(Path(sys.prefix) / "bin" / "statistics"), "summary_period:=0.0")])
def test_node_entry_points_take_the_environment_as_it_is(tmp_path, domain_claim, user_ros,
                                                         entry_point, bad):
    """`python -m meteorot_ros.ros.<node>_node` and the console scripts change
    none of the ROS variables: rcl reads them at rclpy.init as given (here
    discovery OFF, so nothing is sent at all). The node then refuses a bad
    parameter (status 2), which ends the process."""
    if entry_point.startswith("/") and not Path(entry_point).is_file():
        pytest.skip(f"console script {entry_point} not installed")
    ros = dict(user_ros, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF")
    probe = tmp_path / "probe.jsonl"
    result = run_isolated(_probe(entry_point, "--ros-args", "-p", bad),
                          _plain_env(**ros, METEOROT_PROBE=probe), timeout=60, check=False)
    assert result.returncode == 2, result.stdout + result.stderr
    record, = map(json.loads, probe.read_text().splitlines())
    assert record["environ"] == {name: ros.get(name) for name in dds.ROS_VARIABLES}
    assert record["rmw"] == "rmw_fastrtps_cpp" and record["domain_id"] == domain_claim.domain_id


@pytest.mark.parametrize("command, variable, value, named", [
    ("run", "ROS_DOMAIN_ID", "abc", "0..232"),
    ("replay", "ROS_DOMAIN_ID", "233", "0..232"),
    ("run", "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCAL", "OFF, LOCALHOST, SUBNET, SYSTEM_DEFAULT"),
    ("replay", "FASTRTPS_DEFAULT_PROFILES_FILE", "/no/such/profile.xml", "no such file"),
])
def test_a_bad_ros_variable_is_refused_in_one_line(tmp_path, rock_mesh, command, variable,
                                                   value, named):
    if command == "run":
        argv = meteorot_run_command(tmp_path / "run", rock_mesh)
    else:
        argv = [sys.executable, HERE / "cli_main.py", "replay", GOLDEN_BAG]
    result = run_isolated(argv, _plain_env(**{variable: value}), timeout=60, check=False)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{variable}={value!r}" in lines[0] and named in lines[0], lines
    assert not (tmp_path / "run").exists()


# --- the rule, case by case (no process) ---------------------------------------------

FRESH = {"ROS_DOMAIN_ID": "42"}                                 # the claimed domain
LOCAL = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
LOOPBACK = {"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
            "FASTRTPS_DEFAULT_PROFILES_FILE": str(dds.profile_path())}


@pytest.mark.parametrize("user, filled", [
    ({}, {**FRESH, **LOCAL, **LOOPBACK}),                       # nothing set: isolated
    ({"ROS_DOMAIN_ID": "", "ROS_STATIC_PEERS": " "}, {**FRESH, **LOCAL, **LOOPBACK}),
    ({"ROS_DOMAIN_ID": "7"}, {**LOCAL, **LOOPBACK}),            # a domain alone
    ({"ROS_DOMAIN_ID": "0"}, {**LOCAL, **LOOPBACK}),
    # a viewer on another host: the user's range, no loopback-only profile
    ({"ROS_DOMAIN_ID": "7", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}, {}),
    # static peers: reached with LOCALHOST discovery, not from loopback sockets
    ({"ROS_STATIC_PEERS": "192.0.2.7"}, {**FRESH, **LOCAL}),
    # another RMW: no Fast DDS profile, no Fast DDS
    ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp", "CYCLONEDDS_URI": "file:///c.xml"},
     {**FRESH, **LOCAL}),
    ({"RMW_IMPLEMENTATION": "rmw_fastrtps_cpp"},
     {**FRESH, **LOCAL, "FASTRTPS_DEFAULT_PROFILES_FILE": str(dds.profile_path())}),
    # the user's own profile replaces meteorot's (Fast DDS 2.14 reads only FASTRTPS_)
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "PROFILE_FILE"}, {**FRESH, **LOCAL}),
    # the deprecated switch is the user's choice of range
    ({"ROS_LOCALHOST_ONLY": "1"}, {**FRESH, **LOOPBACK}),
    ({"ROS_AUTOMATIC_DISCOVERY_RANGE": "OFF"}, FRESH),
])
def test_what_the_user_set_is_kept_and_only_the_rest_filled(user, filled, user_ros):
    profile = user_ros["FASTRTPS_DEFAULT_PROFILES_FILE"]
    user = {k: profile if v == "PROFILE_FILE" else v for k, v in user.items()}
    run_env = dds.run_environment(_plain_env(**user), fresh_domain=42)
    kept = {k: v for k, v in user.items() if v.strip()}
    assert run_env.honoured == kept and run_env.filled == filled
    assert run_env.isolated == (not kept)
    assert {n: run_env.env[n] for n in dds.ROS_VARIABLES if n in run_env.env} == \
        {**kept, **filled}
    line = run_env.describe()
    assert "\n" not in line and all(f"{k}={v}" in line for k, v in {**kept, **filled}.items())
    if not kept:                            # the isolation of the tests and benchmarks
        isolated = dds.isolated_env(42, base=_plain_env())
        assert {n: isolated.get(n) for n in dds.ROS_VARIABLES} == \
            {n: run_env.env.get(n) for n in dds.ROS_VARIABLES}


def test_a_domain_option_is_the_users_domain():
    run_env = dds.run_environment(_plain_env(ROS_DOMAIN_ID="7"), domain_id=9)
    assert run_env.domain_id == 9 and run_env.honoured == {"ROS_DOMAIN_ID": "9"}
    assert not dds.needs_fresh_domain(_plain_env(), 9)
    assert dds.needs_fresh_domain(_plain_env(ROS_DOMAIN_ID=""), None)
    with pytest.raises(ValueError, match="fresh_domain"):
        dds.run_environment(_plain_env())


# --- must show: the launch file's arguments ------------------------------------------

LAUNCH_FILE = ROOT / "launch" / "meteorot.launch.py"
NEW_ARGUMENTS = ("clock_mode", "use_sim_time", "comet", "comet_state_source",
                 "publish_comet_frame", "rviz")


def _launch_module():
    """launch/meteorot.launch.py as a module (it imports `launch` only when it
    builds the launch description)."""
    module_spec = importlib.util.spec_from_file_location("meteorot_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    return module


def _arguments(**given) -> dict:
    defaults = _launch_module().argument_defaults()
    assert set(given) <= set(defaults)
    return dict({name: default for name, (default, _) in defaults.items()}, **given)


@pytest.mark.parametrize("name, text, named", [
    ("count", "abc", ["count:='abc'", "simulator.count", "not an integer",
                      "allowed: an integer in [0, 100000000]"]),
    ("count", "0", ["count must be an integer >= 1"]),
    ("clock_mode", "fast", ["clock_mode:='fast'", "not a known value",
                            "allowed: one of batch, paced, follow"]),
    ("use_sim_time", "maybe", ["use_sim_time:='maybe'", "a boolean (true or false)"]),
    ("comet", "halley", ["comet:='halley'", "encke, encke_small_nucleus, tempel_tuttle"]),
    ("comet_state_source", "gps", ["comet_state_source:='gps'", "one of orbit, topic"]),
    ("publish_comet_frame", "2", ["publish_comet_frame:='2'", "a boolean (true or false)"]),
    ("rviz", "please", ["rviz:='please'", "a boolean (true or false)"]),
    ("shards", "0", ["shards:='0'", "an integer in [1, 100000]"]),
    ("seed", "1.5", ["seed:='1.5'", "not an integer"]),
    ("clock_mode", "follow", ["simulator.clock_mode", "'follow' needs use_sim_time true"]),
])
def test_a_bad_launch_argument_is_refused_in_one_line(name, text, named):
    with pytest.raises(ValueError) as refused:
        _launch_module().launch_plan(_arguments(**{name: text}), ROOT)
    message = str(refused.value)
    assert "\n" not in message and all(n in message for n in named), message


def test_the_launch_arguments_reach_the_nodes_as_typed_parameters():
    plan = _launch_module().launch_plan(_arguments(
        count="4", shards="2", seed="9", clock_mode="follow", use_sim_time="true",
        comet="tempel_tuttle", comet_state_source="topic", publish_comet_frame="false",
        bag_path=""), ROOT)
    assert [n["executable"] for n in plan] == ["statistics", "simulator", "simulator"]
    statistics, *simulators = plan
    assert statistics["parameters"] == [str(ROOT / "config" / "statistics.yaml"),
                                        {"use_sim_time": True, "shards": 2}]
    for simulator in simulators:
        given = simulator["parameters"][1]
        assert {k: given[k] for k in ("seed", "clock_mode", "use_sim_time", "comet",
                                      "comet_state_source", "publish_comet_frame")} == {
            "seed": 9, "clock_mode": "follow", "use_sim_time": True, "comet": "tempel_tuttle",
            "comet_state_source": "topic", "publish_comet_frame": False}
    assert [(s["parameters"][1]["first_index"], s["parameters"][1]["count"])
            for s in simulators] == [(0, 2), (2, 2)]


def test_rviz_starts_on_request_with_the_package_config(tmp_path, monkeypatch):
    import shutil
    launch = _launch_module()
    share = tmp_path / "share" / "meteorot_ros"
    shutil.copytree(ROOT / "config", share / "config")
    assert not any(n["executable"] == "rviz2" for n in launch.launch_plan(_arguments(), share))
    with pytest.raises(ValueError, match=r"rviz:='true' is refused: no RViz config .*"
                                         r"rviz/meteorot.rviz"):
        launch.launch_plan(_arguments(rviz="true"), share)
    (share / "rviz").mkdir()
    (share / "rviz" / "meteorot.rviz").write_text("Panels: []\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "no_ros"))
    with pytest.raises(ValueError, match="rviz2 is not installed .*ros-jazzy-rviz2"):
        launch.launch_plan(_arguments(rviz="true"), share)
    index = tmp_path / "ros" / "share" / "ament_index" / "resource_index" / "packages"
    index.mkdir(parents=True)
    (index / "rviz2").write_text("")                # an installed rviz2, for the index
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "ros"))
    plan = launch.launch_plan(_arguments(rviz="true", use_sim_time="true", namespace="run_a",
                                         clock_in_namespace="true"), share)
    rviz = plan[-1]
    assert (rviz["executable"], rviz["arguments"], rviz["parameters"], rviz["namespace"]) == \
        ("rviz2", ["-d", str(share / "rviz" / "meteorot.rviz")], [{"use_sim_time": True}],
         "/run_a")
    assert ("/clock", "/run_a/clock") in rviz["remappings"]


def test_the_launch_file_under_the_launch_api(monkeypatch):
    """With stand-ins for the `launch` / `launch_ros` names it uses (launch is
    not installable here): every argument is declared with the specification's
    default, the nodes are the plan's, and a bad value ends the launch with one
    line (launch prints an OpaqueFunction's exception as its message)."""
    import types

    class Recorded:
        def __init__(self, *args, **kwargs):
            self.args, self.kwargs = args, kwargs

    class LaunchConfiguration:
        def __init__(self, name):
            self.name = name

        def perform(self, context):
            return context.launch_configurations[self.name]

    names = {"launch": {"LaunchDescription": Recorded},
             "launch.actions": {"DeclareLaunchArgument": Recorded, "OpaqueFunction": Recorded},
             "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
             "launch_ros": {}, "launch_ros.actions": {"Node": Recorded}}
    for module_name, members in names.items():
        module = types.ModuleType(module_name)
        module.__dict__.update(members)
        monkeypatch.setitem(sys.modules, module_name, module)
    monkeypatch.setattr("ament_index_python.packages.get_package_share_directory",
                        lambda package: str(ROOT))
    description = _launch_module().generate_launch_description()
    *declared, opaque = description.args[0]
    defaults = {a.args[0]: a.kwargs["default_value"] for a in declared}
    assert defaults == {name: d for name, (d, _) in _launch_module().argument_defaults().items()}
    assert {"count", "seed", "shards", "namespace", "clock_in_namespace", "bag_path",
            "summary_file"} <= set(defaults)
    assert {name: defaults[name] for name in NEW_ARGUMENTS} == {
        "clock_mode": "batch", "use_sim_time": "false", "comet": "encke",
        "comet_state_source": "orbit", "publish_comet_frame": "true", "rviz": "false"}
    context = types.SimpleNamespace(launch_configurations=dict(defaults, count="5",
                                                               ros_namespace="/outer"))
    nodes = opaque.kwargs["function"](context)
    assert [(n.kwargs["executable"], n.kwargs["namespace"]) for n in nodes] == \
        [("statistics", "/outer"), ("simulator", "/outer")]
    assert nodes[1].kwargs["parameters"][1]["count"] == 5
    context.launch_configurations["clock_mode"] = "fast"
    with pytest.raises(RuntimeError) as refused:
        opaque.kwargs["function"](context)
    assert str(refused.value).startswith("meteorot.launch.py: launch argument "
                                         "clock_mode:='fast' is refused: ")
    assert "\n" not in str(refused.value)


def test_package_xml_declares_what_ros2_launch_needs():
    import xml.etree.ElementTree as ET
    root = ET.parse(ROOT / "package.xml").getroot()
    depends = {e.text.strip() for e in root.iter("exec_depend")}
    assert {"launch", "launch_ros", "ros2launch", "ament_index_python"} <= depends
    # optional (rviz:=true only): the launch file names the package when it is missing
    assert "rviz2" not in depends
