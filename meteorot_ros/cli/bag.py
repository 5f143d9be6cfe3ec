"""`meteorot bag repair BAG` / `meteorot bag info BAG`: mend and inspect bags.

`bag repair` makes a bag whose recorder was killed, ran out of disk or was
cut short whole again: each .mcap without a footer is rewritten from its
complete chunks (summary, indexes and footer rebuilt; the original is kept
as <file>.broken unless --discard-original) and metadata.yaml is rewritten
from what the files hold. `bag info` tells whether a bag is complete and
what it holds. No ROS is needed.
"""

from __future__ import annotations

import sys


def register(subparsers):
    p = subparsers.add_parser("bag", help="repair or inspect a recorded bag",
                              description=__doc__.split("\n\n")[1])
    sub = p.add_subparsers(dest="bag_command", metavar="SUBCOMMAND")
    sub.required = True
    r = sub.add_parser("repair", help="rebuild the summary, indexes and metadata.yaml of a "
                                      "killed or truncated bag")
    r.add_argument("bag", metavar="BAG", help="bag folder (or .mcap file)")
    r.add_argument("--discard-original", action="store_true",
                   help="do not keep the cut-short file as <file>.broken")
    r.set_defaults(func=repair_command)
    i = sub.add_parser("info", help="whether a bag is complete, its topics and counts")
    i.add_argument("bag", metavar="BAG", help="bag folder (or .mcap file)")
    i.set_defaults(func=info_command)


def require_bag(bag, allow_incomplete: bool, command: str):
    """The bag's BagIntegrity; IncompleteBagError (a ValueError: one line,
    exit 2) for an incomplete bag unless allow_incomplete, which prints the
    one-line warning instead."""
    from meteorot_ros.bags.integrity import require_complete
    integrity = require_complete(bag, allow_incomplete)
    if not integrity.complete:
        print(f"meteorot {command}: warning: {integrity.warning_line}", file=sys.stderr)
    return integrity


def repair_command(args) -> int:
    from meteorot_ros.bags.integrity import check_bag
    from meteorot_ros.bags.repair import repair_bag
    before = check_bag(args.bag)
    broken = [f for f, s in before.summaries.items() if not s.complete]
    info = repair_bag(args.bag, keep_original=not args.discard_original)
    counts = ", ".join(f"{t} {i.message_count:,}" for t, i in sorted(info.topics.items()))
    if before.complete:
        print(f"meteorot bag repair: {args.bag} was complete ({info.message_count:,} "
              f"messages); metadata.yaml rewritten")
        return 0
    print(f"meteorot bag repair: {args.bag}: found {'; '.join(before.problems)}")
    for file in broken:
        kept = ("" if args.discard_original
                else f"; the original is kept as {file.name}.broken")
        print(f"  {file.name}: rewritten from its complete chunks: "
              f"{before.summaries[file].count:,} messages recovered, "
              f"{before.summaries[file].lost_bytes:,} bytes after the last complete "
              f"record lost{kept}")
    print(f"  recovered {info.message_count:,} messages"
          f"{f' ({counts})' if counts else ''}; summary, indexes and metadata.yaml rebuilt"
          f"; the bag is {'complete' if info.complete else 'STILL INCOMPLETE'}")
    return 0 if info.complete else 1


def info_command(args) -> int:
    from meteorot_ros.bags.integrity import check_bag
    from meteorot_ros.bags.reader import bag_info
    integrity = check_bag(args.bag)
    info = bag_info(args.bag, allow_incomplete=True)
    state = "complete" if integrity.complete else "INCOMPLETE: " + "; ".join(integrity.problems)
    print(f"{args.bag}: {info.message_count:,} messages over {info.duration_ns * 1e-9:.3f} s "
          f"in {len(info.files)} file(s); {state}")
    for name, topic in sorted(info.topics.items()):
        print(f"  {name:<32} {topic.msgtype:<40} {topic.message_count:,}")
    if not integrity.complete:
        print(f"  repair it with `meteorot bag repair {args.bag}`")
    return 0 if integrity.complete else 1
