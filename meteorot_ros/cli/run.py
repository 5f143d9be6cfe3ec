"""`meteorot run`: the simulator and the statistics node over real DDS.

    meteorot run [--config FILE ...] [--output DIR] [--count N] [--seed S]
                 [--workers W] [--shards K] [--composed] [--netns]
                 [--set node.param=value ...]

Starts the `statistics` node (recorder) and one simulator (or K shard
simulators in namespaces /shard_<k>, each a disjoint index range of the same
seeded population) as separate processes -- or, with --composed, both nodes
in this process -- on a fresh ROS_DOMAIN_ID with discovery and traffic kept on
this host (`meteorot_ros.ros.dds`), shows progress, and at the end prints
where the bag, the summary and the plots are. The ROS variables the user set
(RMW_IMPLEMENTATION, ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE,
ROS_STATIC_PEERS, the profile files) are kept, and a line says which
(`dds.run_environment`). Parameters come from
config/simulator.yaml and config/statistics.yaml, then each --config file
(ROS 2 parameter files; later ones win), then the options; the merged file
is written to DIR/params.yaml and handed to the nodes, so a run can be
repeated exactly.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml

from meteorot_ros.cli import CommandError
from meteorot_ros.cli.progress import Progress, prepare_tables

NODES = ("simulator", "statistics")


def register(subparsers):
    p = subparsers.add_parser(
        "run", help="simulate a population over ROS 2 (simulator + statistics nodes), "
                    "record a bag, print the statistics",
        description=__doc__.split("\n\n")[2] if __doc__ else None)
    p.add_argument("--config", action="append", default=[], metavar="FILE",
                   help="ROS 2 parameter file (node keys simulator / statistics); repeatable")
    p.add_argument("--output", "-o", metavar="DIR",
                   help="folder for the bag, summary, plots and logs "
                        "(default: runs/run-<date>-<time>)")
    p.add_argument("--count", type=int, help="meteoroids in the population")
    p.add_argument("--seed", type=int, help="campaign seed")
    p.add_argument("--workers", type=int, help="integrator processes per simulator")
    p.add_argument("--shards", type=int, default=1,
                   help="split the population over this many simulator processes")
    p.add_argument("--namespace", default="/", metavar="NS",
                   help="run every node in this ROS namespace (streams NS/meteorot/..., "
                        "/clock remapped to NS/clock)")
    p.add_argument("--domain-id", type=int, metavar="N",
                   help="join this ROS_DOMAIN_ID instead of claiming a fresh one")
    p.add_argument("--composed", action="store_true",
                   help="run both nodes in this process (one executor)")
    p.add_argument("--netns", action="store_true",
                   help="run everything in a private network namespace (only lo)")
    p.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                   help="override one parameter, e.g. simulator.size=0.001 (YAML value)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--timeout", type=float, default=0.0,
                   help="give up after this many seconds (0: never)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress line")
    p.set_defaults(func=run_command)


# --- parameters ----------------------------------------------------------------------

def _node_of(key: str) -> str:
    return str(key).rstrip("/").split("/")[-1]


def load_param_file(path) -> dict:
    """{node name: {param: value}} from a ROS 2 parameter file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise CommandError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(data, dict):
        raise CommandError(f"{path}: not a ROS 2 parameter file (top level is not a mapping)")
    out = {}
    for key, section in data.items():
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise CommandError(f"{path}: section {key!r} has no ros__parameters "
                               f"(expected `node_name: ros__parameters: ...`)")
        node = _node_of(key)
        if node not in NODES:
            raise CommandError(f"{path}: unknown node {key!r} (expected one of "
                               f"{', '.join(NODES)})")
        out.setdefault(node, {}).update(section["ros__parameters"] or {})
    return out


def merged_parameters(configs, overrides) -> dict:
    from meteorot_ros.resources import config_directory
    params = {node: {} for node in NODES}
    base = config_directory()
    for path in [base / "simulator.yaml", base / "statistics.yaml", *configs]:
        if not Path(path).is_file():
            raise CommandError(f"--config {path}: no such file")
        for node, values in load_param_file(path).items():
            params[node].update(values)
    for node, values in overrides.items():
        params[node].update(values)
    return params


def checked_parameters(params: dict) -> dict:
    """The merged parameters of a run, every one checked against the nodes'
    specification (`meteorot_ros.ros.parameters`, ROS-free) and coerced as
    the nodes read it (an integer for a double is that double); the defaults
    filled in. ValueError, one line naming the parameter, otherwise."""
    from meteorot_ros.ros.parameters import check_parameters
    checked = check_parameters(params)
    if checked["simulator"]["count"] < 1:
        raise CommandError(f"parameter simulator.count: {checked['simulator']['count']!r} "
                           f"is out of range (allowed: at least 1 meteoroid for a run)")
    return checked


def _parse_sets(items) -> dict:
    out = {}
    for item in items:
        match = re.fullmatch(r"(simulator|statistics)\.([A-Za-z_][A-Za-z0-9_]*)=(.*)", item)
        if not match:
            raise CommandError(f"--set {item!r}: expected simulator.PARAM=VALUE or "
                               f"statistics.PARAM=VALUE")
        out.setdefault(match.group(1), {})[match.group(2)] = yaml.safe_load(match.group(3))
    return out


PROVENANCE_PREFIX = "#   "


def write_param_file(params: dict, path: Path) -> Path:
    """The merged ROS 2 parameter file of a run, headed by a commented provenance block.

    The block (YAML behind PROVENANCE_PREFIX, read back by `read_provenance`)
    is a comment, so the nodes and `load_param_file` never see it.
    """
    data = {f"/**/{node}": {"ros__parameters": values} for node, values in params.items()}
    block = yaml.safe_dump(simulator_provenance(params.get("simulator", {})), sort_keys=False)
    path.write_text(
        "# meteorot run: the merged parameters of this run\n"
        "#\n"
        "# Provenance, not read by the nodes: the simulator's integrator settings\n"
        "# resolved with this version's defaults (what rtol, max_time, max_steps = 0\n"
        "# stand for), the physics kernel versions, and the fingerprint of the\n"
        "# population (population.config.CampaignConfig.fingerprint; its digest is\n"
        "# the campaign.json fingerprint_sha256 of a campaign of the same population).\n"
        + "".join(PROVENANCE_PREFIX + line + "\n" for line in block.splitlines())
        + yaml.safe_dump(data, sort_keys=False))
    return path


def simulator_provenance(values: dict) -> dict:
    """Resolved integrator settings, kernel versions and fingerprint of a simulator's run."""
    from meteorot_ros.population.config import fingerprint_digest, kernel_versions
    from meteorot_ros.ros.simulator_node import PARAMETERS, campaign_config
    params = {name: default for name, (default, _) in PARAMETERS.items()}
    params.update(values)
    out = {"kernel": kernel_versions()}
    try:
        config = campaign_config(params)
        out["integrator"] = config.settings().resolved()
        shapes = [("custom", Path(params["shape"]))] if params["shape"] else None
        out["fingerprint_sha256"] = fingerprint_digest(config.fingerprint(shapes))
    except (ValueError, TypeError, KeyError, OSError) as exc:
        out["unresolved"] = f"{type(exc).__name__}: {exc}"   # the simulator will say why
    return out


def read_provenance(path) -> dict:
    """The provenance block of a params.yaml that `write_param_file` wrote."""
    lines = [line[len(PROVENANCE_PREFIX):] for line in Path(path).read_text().splitlines()
             if line.startswith(PROVENANCE_PREFIX)]
    return yaml.safe_load("\n".join(lines)) or {}


# --- the command -----------------------------------------------------------------------

def run_command(args) -> int:
    if args.netns and os.environ.get("METEOROT_IN_NETNS") != "1":
        from meteorot_ros.ros import dds
        argv = [a for a in sys.argv[1:]]
        cmd = dds.netns_command([sys.executable, "-m", "meteorot_ros.cli", *argv])
        env = dict(_child_base_env(), METEOROT_IN_NETNS="1")
        return subprocess.call(cmd, env=env)
    overrides = _parse_sets(args.set)
    sim = overrides.setdefault("simulator", {})
    for name in ("count", "seed", "workers"):
        value = getattr(args, name)
        if value is not None:
            if value < (0 if name == "seed" else 1):
                raise CommandError(f"--{name} must be positive, got {value}")
            sim[name] = value
    out = Path(args.output or Path("runs") / time.strftime("run-%Y%m%d-%H%M%S"))
    if (out / "bag").exists():
        raise CommandError(f"--output {out}: already holds a bag (choose a new folder)")
    stats = overrides.setdefault("statistics", {})
    stats.update(bag_path=str((out / "bag").resolve()),
                 summary_file=str((out / "summary.json").resolve()),
                 exit_when_complete=True)
    params = merged_parameters(args.config, overrides)
    params["simulator"]["exit_when_done"] = True
    # the bag's log times on the simulation axis, so that a player's timeline is
    # the simulation's (unless a --config or --set says otherwise)
    params["statistics"].setdefault("use_sim_time", True)
    # every parameter checked (and coerced as the nodes read it) before the run
    # folder exists or any process starts
    params = checked_parameters(params)
    from meteorot_ros.ros import shards, topics
    try:
        namespace = topics.normalize_namespace(args.namespace)
        plan = shards.run_plan(params["simulator"]["count"], args.shards,
                               first_index=params["simulator"]["first_index"],
                               namespace=namespace, clock_in_namespace=True)
    except ValueError as exc:
        raise CommandError(f"--shards / --namespace: {exc}") from None
    params["statistics"]["shards"] = args.shards
    if args.domain_id is not None and not 1 <= args.domain_id <= 232:
        raise CommandError(f"--domain-id must be in 1..232, got {args.domain_id}")
    from meteorot_ros.ros import dds
    dds.check_user_settings(dds.user_ros_settings())     # a bad ROS variable: one line
    if args.composed and (args.shards != 1 or namespace != "/"):
        raise CommandError("--composed runs one simulator in the root namespace "
                           "(use --shards / --namespace without --composed)")
    out.mkdir(parents=True, exist_ok=True)
    param_file = write_param_file(params, out / "params.yaml")

    base = _child_base_env()
    # the user's ROS variables are kept; a domain is claimed only where none is chosen
    claim = (dds.claim_domain_id() if dds.needs_fresh_domain(base, args.domain_id)
             else dds.DomainClaim(None, None))
    try:
        run_env = dds.run_environment(base, domain_id=args.domain_id,
                                      fresh_domain=claim.domain_id)
        env = run_env.env
        count = int(params["simulator"].get("count", 0))
        print(f"meteorot run: {count} meteoroids "
              f"({params['simulator'].get('gas_model')}, "
              f"{params['simulator'].get('interaction')}, "
              f"D = {params['simulator'].get('size')} m, seed "
              f"{params['simulator'].get('seed')}) on ROS_DOMAIN_ID {run_env.domain_id}, "
              f"discovery {run_env.discovery}{', private netns' if args.netns else ''}"
              f"{f', namespace {namespace}' if namespace != '/' else ''}; "
              f"{'composed' if args.composed else f'{args.shards + 1} processes'}",
              flush=True)
        print(f"meteorot run: {run_env.describe()}", flush=True)
        prepare_tables(params["simulator"], quiet=args.quiet)
        started = time.monotonic()
        if args.composed:
            status = _run_composed(param_file, params, args, env)
        else:
            status = _run_processes(param_file, plan, params, args, env, out)
        elapsed = time.monotonic() - started
    finally:
        claim.release()
    return _report(out, params, status, elapsed, plots=not args.no_plots)


def _child_base_env() -> dict:
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])
    if (Path(root) / "meteorot_ros").is_dir():
        paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
        if root not in paths:
            env["PYTHONPATH"] = os.pathsep.join([root, *paths])
    return env


def _tail(path: Path, progress: Progress, stop: threading.Event):
    """Follow a simulator log and feed the progress line."""
    position = 0
    while True:
        if path.exists():
            with open(path, "r", errors="replace") as f:
                f.seek(position)
                while True:
                    line = f.readline()
                    if not line or not line.endswith("\n"):
                        break
                    position = f.tell()
                    match = Progress.PATTERN.search(line)
                    if match:
                        progress.record(match.group(2))
        if stop.is_set():
            return
        stop.wait(0.2)


def _node_command(module: str, param_file: Path, extra=()):
    return [sys.executable, "-m", module, "--ros-args", "--params-file", str(param_file),
            *extra]


def _run_processes(param_file, plan, params, args, env, out: Path) -> int:
    """The plan's nodes (`ros.shards.run_plan`) as processes, the recorder first."""
    from meteorot_ros.ros import runtime
    count = int(params["simulator"].get("count", 0))
    logs = []
    procs = []
    progress = Progress(count, args.quiet)
    stop_tail = threading.Event()
    tails = []

    def start(name, cmd):
        log = open(out / f"{name}.log", "w")
        logs.append(log)
        procs.append((name, subprocess.Popen(cmd, env=env, stdout=log,
                                             stderr=subprocess.STDOUT)))

    # the recorder first: the simulators wait for its subscriptions anyway
    for node in plan:
        start(node.label, _node_command(f"meteorot_ros.ros.{node.name}_node", param_file,
                                        node.ros_arguments()))
        if node.name == "simulator":
            tails.append(runtime.start_worker(_tail, out / f"{node.label}.log", progress,
                                              stop_tail, name=f"tail {node.label}"))

    interrupted = False
    deadline = time.monotonic() + args.timeout if args.timeout > 0 else None
    statistics = procs[0][1]
    try:
        while statistics.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                print(f"\nmeteorot run: --timeout {args.timeout} s reached; stopping",
                      file=sys.stderr)
                interrupted = True
                break
            failed = [(n, p.returncode) for n, p in procs[1:]
                      if p.poll() is not None and p.returncode != 0]
            if failed:
                print(f"\nmeteorot run: {failed[0][0]} ended with status {failed[0][1]} "
                      f"(see {out / (failed[0][0] + '.log')}):", file=sys.stderr)
                print(_last_lines(out / f"{failed[0][0]}.log", 4), file=sys.stderr)
                interrupted = True
                break
            time.sleep(0.2)
    except KeyboardInterrupt:
        interrupted = True
        print("\nmeteorot run: interrupted; closing the bag", file=sys.stderr)
    finally:
        for name, proc in reversed(procs):
            if proc.poll() is None and (interrupted or name != "statistics"):
                proc.send_signal(signal.SIGINT)
        for name, proc in procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        stop_tail.set()
        for tail in tails:
            tail.join(timeout=2)
        progress.finish()
        for log in logs:
            log.close()
    status = statistics.returncode
    if status != 0:
        log = out / "statistics.log"
        print(f"meteorot run: the statistics node ended with status {status} (see {log})",
              file=sys.stderr)
        print(_last_lines(log), file=sys.stderr)
        for name, proc in procs[1:]:
            if proc.returncode not in (0, None):
                print(_last_lines(out / f"{name}.log"), file=sys.stderr)
    return 1 if interrupted else int(status != 0)


def _last_lines(path: Path, n: int = 8) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-n:])
    except OSError:
        return ""


def _run_composed(param_file, params, args, env) -> int:
    """Both nodes in this process, one multi-threaded executor."""
    from meteorot_ros.ros import dds
    dds.apply_run_environment(env)          # the run's ROS variables, before rclpy.init
    from rclpy.executors import MultiThreadedExecutor
    from meteorot_ros.ros import runtime
    from meteorot_ros.ros.simulator_node import SimulatorNode
    from meteorot_ros.ros.statistics_node import StatisticsNode
    progress = Progress(int(params["simulator"].get("count", 0)), args.quiet)
    with runtime.session(["meteorot", "--ros-args", "--params-file", str(param_file)]) \
            as stop:
        statistics = simulator = None
        try:
            statistics = StatisticsNode()
            runtime.autostart(statistics)
            simulator = SimulatorNode()
            executor = MultiThreadedExecutor(num_threads=2)
            executor.add_node(statistics)
            executor.add_node(simulator)
            worker = runtime.start_worker(simulator.run_population, stop, name="population",
                                          quiet=True)
            seen = 0
            deadline = time.monotonic() + args.timeout if args.timeout > 0 else None

            def finished() -> bool:
                nonlocal seen
                done, _ = simulator.progress
                while seen < done:
                    seen += 1
                    progress.record("done")
                if statistics.complete.is_set() or statistics.write_error is not None:
                    return True         # done, or the recording failed (status 1)
                if simulator.done.is_set() and simulator.error is not None:
                    print(f"\nmeteorot run: simulator failed: {simulator.error}",
                          file=sys.stderr)
                    return True
                if deadline is not None and time.monotonic() > deadline:
                    print(f"\nmeteorot run: --timeout {args.timeout} s reached",
                          file=sys.stderr)
                    return True
                return False

            runtime.spin(executor, stop, until=finished)
            progress.finish()
            stop.set()
            worker.join(timeout=30)
            return 0 if statistics.complete.is_set() else 1
        finally:
            if statistics is not None:
                statistics.close_bag()
                statistics.destroy_node()
            if simulator is not None:
                simulator.destroy_node()


# --- the report ----------------------------------------------------------------------

def _report(out: Path, params: dict, status: int, elapsed: float, *, plots: bool) -> int:
    bag = out / "bag"
    summary_path = out / "summary.json"
    print(f"meteorot run: {'finished' if status == 0 else 'stopped'} after {elapsed:.1f} s")
    if bag.exists():
        from meteorot_ros.bags.reader import bag_info
        try:
            info = bag_info(bag)
            counts = ", ".join(f"{t} {i.message_count}" for t, i in sorted(info.topics.items()))
            print(f"  bag:      {bag}  ({info.message_count} messages: {counts}"
                  f"{'' if info.complete else '; INCOMPLETE'})")
        except Exception as exc:    # a bag that cannot be read is reported, not hidden
            print(f"  bag:      {bag}  (cannot be read: {exc})")
    if summary_path.is_file():
        data = json.loads(summary_path.read_text())
        print(f"  summary:  {summary_path}")
        expected, counts = data.get("expected", {}), data.get("counts", {})
        lost = {t: n - counts.get(t, 0) for t, n in expected.items() if counts.get(t, 0) < n}
        print(f"  messages: {sum(counts.values())} recorded of {sum(expected.values())} "
              f"published{'' if not lost else f'; MISSING {lost}'}")
        from meteorot_ros.cli.stats import format_summaries
        print(format_summaries(data.get("summaries", {})))
    elif status == 0:
        print("  summary:  (none written)")
    if plots and bag.exists():
        from meteorot_ros.cli.stats import render_plots
        try:
            paths = render_plots(bag, out / "plots")
            if paths:
                print(f"  plots:    {out / 'plots'}  ({', '.join(p.name for p in paths)})")
        except Exception as exc:
            print(f"  plots:    not drawn ({exc})")
    return status
