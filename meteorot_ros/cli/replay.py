"""`meteorot replay BAG [--rate X]`: republish a bag onto the ROS graph.

Every recorded message goes out again as its recorded bytes, with the
recorded QoS, spaced by the recorded times divided by --rate, and the bag's
/clock (simulation time) with them. Discovery stays on this host
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, loopback/SHM-only Fast DDS
profile) on the ROS_DOMAIN_ID of the environment, or --domain-id, or a
fresh one that is printed so that other nodes can join it.
"""

from __future__ import annotations

import os
import sys
import time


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
        raise ValueError(f"--rate must be positive, got {args.rate}")
    if not Path(args.bag).exists():
        raise ValueError(f"bag {args.bag}: no such file or folder")
    from meteorot_ros.cli.bag import require_bag
    # an incomplete bag is refused (one line, exit 2) before any DDS starts
    allow = not require_bag(args.bag, args.allow_incomplete, "replay").complete
    claim = None
    domain = args.domain_id
    if domain is None and "ROS_DOMAIN_ID" in os.environ:
        domain = int(os.environ["ROS_DOMAIN_ID"])
    if domain is None:
        claim = dds.claim_domain_id()
        domain = claim.domain_id
    dds.apply_to_current_process(domain)
    from meteorot_ros.ros import runtime
    from meteorot_ros.ros.replay import BagPlayer
    try:
        with runtime.session(["meteorot_replay"]) as stop:
            player = None
            try:
                player = BagPlayer(args.bag, rate=args.rate, topics=args.topics,
                                   clock=not args.no_clock, allow_incomplete=allow,
                                   parameter_overrides=_sim_time(args.use_sim_time))
                return _play(player, args, domain, stop)
            finally:
                if player is not None:
                    player.destroy_node()
    finally:
        if claim is not None:
            claim.release()


def _sim_time(on: bool) -> list:
    from rclpy.parameter import Parameter
    return [Parameter("use_sim_time", Parameter.Type.BOOL, bool(on))]


def _play(player, args, domain, stop) -> int:
    info = player.info
    print(f"meteorot replay: {args.bag}: {info.message_count} messages over "
          f"{info.duration_ns * 1e-9:.1f} s, at rate {args.rate:g} "
          f"(ROS_DOMAIN_ID {domain}, discovery LOCALHOST)", flush=True)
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
