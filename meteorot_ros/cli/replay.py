"""`meteorot replay BAG [--rate X]`: republish a bag onto the ROS graph.

Every recorded message goes out again as its recorded bytes, with the
recorded QoS, spaced by the recorded times divided by --rate, and the bag's
/clock (simulation time) with them. The ROS variables the user set
(RMW_IMPLEMENTATION, ROS_DOMAIN_ID or --domain-id, ROS_AUTOMATIC_DISCOVERY_RANGE,
ROS_STATIC_PEERS, the profile files) are kept, so that a replay can feed a
viewer on another host or a graph on another RMW; what is unset keeps DDS on
this host (a fresh ROS_DOMAIN_ID, printed so that other nodes can join it,
LOCALHOST discovery, the loopback/SHM-only Fast DDS profile), and a line says
which is which (`meteorot_ros.ros.dds.run_environment`).
"""

from __future__ import annotations

import os
import sys
import time

from meteorot_ros.cli import CommandError


def register(subparsers):
    p = subparsers.add_parser("replay", help="republish a recorded bag with its timing and /clock",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("bag", metavar="BAG", help="bag folder (or .mcap file)")
    p.add_argument("--rate", type=float, default=1.0, help="speed factor (2: twice as fast)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID (default: the environment's, else a fresh one)")
    p.add_argument("--allow-incomplete", action="store_true",
                   help="replay what an incomplete bag holds (with a warning) instead of "
                        "refusing it")
    p.add_argument("--use-sim-time", action="store_true",
                   help="run the replay node with use_sim_time true (its pacing is wall "
                        "time either way)")
    p.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                   help="wait (up to 30 s) until N subscribers match every topic")
    p.set_defaults(func=replay_command)


def replay_command(args) -> int:
    from pathlib import Path
    from meteorot_ros.ros import dds
    if not args.rate > 0.0:
        raise CommandError(f"--rate must be positive, got {args.rate}")
    if not Path(args.bag).exists():
        raise CommandError(f"bag {args.bag}: no such file or folder")
    from meteorot_ros.cli.bag import require_bag
    # an incomplete bag is refused (one line, exit 2) before any DDS starts
    allow = not require_bag(args.bag, args.allow_incomplete, "replay").complete
    if args.domain_id is not None and not 1 <= args.domain_id <= 232:
        raise CommandError(f"--domain-id must be in 1..232, got {args.domain_id}")
    # the user's ROS variables are kept; a domain is claimed only where none is chosen
    claim = (dds.claim_domain_id() if dds.needs_fresh_domain(os.environ, args.domain_id)
             else dds.DomainClaim(None, None))
    try:
        run_env = dds.run_environment(os.environ, domain_id=args.domain_id,
                                      fresh_domain=claim.domain_id)
        dds.apply_run_environment(run_env.env)      # before rclpy loads its middleware
        print(f"meteorot replay: {run_env.describe()}", flush=True)
        from meteorot_ros.ros import runtime
        from meteorot_ros.ros.replay import BagPlayer
        with runtime.session(["meteorot_replay"]) as stop:
            player = None
            try:
                player = BagPlayer(args.bag, rate=args.rate, topics=args.topics,
                                   clock=not args.no_clock, allow_incomplete=allow,
                                   parameter_overrides=_sim_time(args.use_sim_time))
                return _play(player, args, run_env, stop)
            finally:
                if player is not None:
                    player.destroy_node()
    finally:
        claim.release()


def _sim_time(on: bool) -> list:
    from rclpy.parameter import Parameter
    return [Parameter("use_sim_time", Parameter.Type.BOOL, bool(on))]


def _play(player, args, run_env, stop) -> int:
    info = player.info
    print(f"meteorot replay: {args.bag}: {info.message_count} messages over "
          f"{info.duration_ns * 1e-9:.1f} s, at rate {args.rate:g} "
          f"(ROS_DOMAIN_ID {run_env.domain_id}, discovery {run_env.discovery})", flush=True)
    if player.skipped:
        print(f"meteorot replay: not replaying {', '.join(player.skipped)}: their message "
              f"package is not installed here (tf2_msgs comes with a ROS installation)",
              flush=True)
    if args.wait_for_subscribers > 0 and not player.wait_for_subscribers(
            args.wait_for_subscribers, 30.0):
        print("meteorot replay: not every topic has its subscribers; playing anyway",
              file=sys.stderr)
    started = time.monotonic()
    counts = player.play(stop)
    played = time.monotonic() - started
    player.wait_for_acks(10.0)
    print(f"meteorot replay: published {sum(counts.values())} messages in "
          f"{played:.2f} s: "
          + ", ".join(f"{t} {n}" for t, n in sorted(counts.items())))
    return 0 if not stop.is_set() else 130
