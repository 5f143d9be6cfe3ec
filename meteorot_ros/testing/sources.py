"""Reading one side of a comparison: a bag or a campaign results folder.

`load_run(path)` -> `compare.RunData`. A bag (rosbag2 folder or bare .mcap)
gives the final states, the odometry/wrench trajectories and the topic
counts (and, with `payloads=True`, every message's bytes); a campaign
folder (`campaign.json` + `results.parquet/`) gives final states only.

Bad input raises `BagDiffInputError` (a ValueError): a path that does not
exist, a file that is not a bag, a truncated or unclosed bag (the bag reader's
`IncompleteBagError`, see `bags.integrity`), a bag without final states.

May import: `compare`, `meteorot_ros.bags`, `meteorot_ros.physics`, rclpy's
serialization and `meteorot_ros.ros.conversions` (to decode messages exactly
as the statistics node does), and the campaign's `ResultsStore`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from meteorot_ros.bags.errors import BagError
from meteorot_ros.testing.compare import TRAJECTORY_COLUMNS, RunData

__all__ = ["BagDiffInputError", "load_run", "is_campaign_folder"]

#: topics whose payloads are not compared byte for byte: the summary is the
#: recorder's own, published on its wall-clock period
UNCOMPARED_PAYLOAD_TOPICS = ("meteorot/summary",)       # interface names (any namespace)


class BagDiffInputError(ValueError):
    """One side of a comparison cannot be read (exit status 2 in the CLI)."""


def is_campaign_folder(path: Path) -> bool:
    return path.is_dir() and (path / "campaign.json").is_file()


def load_run(path, *, payloads: bool = False) -> RunData:
    path = Path(path)
    if not path.exists():
        raise BagDiffInputError(f"{path}: no such file or folder")
    if is_campaign_folder(path):
        return load_campaign(path)
    return load_bag(path, payloads=payloads)


def load_campaign(path: Path) -> RunData:
    from meteorot_ros.physics.final_state import FinalState
    from meteorot_ros.population.results_store import ResultsStore
    try:
        frame = ResultsStore(path).read()
    except (OSError, ValueError) as exc:
        raise BagDiffInputError(f"{path}: unreadable campaign results: {exc}") from None
    if frame.empty:
        raise BagDiffInputError(f"{path}: the campaign folder holds no results")
    states = {}
    for row in frame.to_dict("records"):
        state = FinalState.from_row(row)
        states[state.meteoroid_id] = state
    return RunData(str(path), "campaign", states)


def _bag_info(path: Path):
    from meteorot_ros.bags.reader import bag_info
    try:
        info = bag_info(path)
    except BagError as exc:       # IncompleteBagError (bags.integrity) included: one line
        raise BagDiffInputError(f"{path}: {exc}") from None
    except OSError as exc:
        raise BagDiffInputError(f"{path}: unreadable: {exc}") from None
    return info


def load_bag(path: Path, *, payloads: bool = False) -> RunData:
    from rclpy.serialization import deserialize_message
    from meteorot_ros.bags.reader import read_bag
    from meteorot_ros.ros import conversions as conv
    info = _bag_info(path)
    topics = {name: (t.msgtype, t.message_count) for name, t in info.topics.items()}
    if conv.TOPIC_FINAL_STATE not in {conv.interface_name(t) for t in topics}:
        raise BagDiffInputError(f"{path}: no {conv.TOPIC_FINAL_STATE} topic: not a meteorot bag")
    states = {}
    odometry: dict[int, dict[int, list]] = {}
    wrench: dict[int, dict[int, list]] = {}
    raw: dict[str, list] = {}
    n_bootstrap = 1000
    wanted = None if payloads else {conv.TOPIC_FINAL_STATE, conv.TOPIC_ODOMETRY,
                                    conv.TOPIC_WRENCH, conv.TOPIC_SUMMARY}
    try:
        for record in read_bag(path, topics=wanted):
            topic = conv.interface_name(record.topic)     # streams in any namespace
            if payloads and topic not in UNCOMPARED_PAYLOAD_TOPICS:
                raw.setdefault(record.topic, []).append(record.data)
            if topic == conv.TOPIC_FINAL_STATE:
                msg = deserialize_message(record.data, conv.DiagnosticArray)
                if not conv.is_population_complete(msg):
                    state = conv.final_state_from_msg(msg)
                    states[state.meteoroid_id] = state
            elif topic == conv.TOPIC_ODOMETRY:
                m = deserialize_message(record.data, conv.Odometry)
                p, q = m.pose.pose.position, m.pose.pose.orientation
                v, w = m.twist.twist.linear, m.twist.twist.angular
                odometry.setdefault(conv.meteoroid_id_of(m), {})[
                    conv.stamp_to_ns(m.header.stamp)] = [p.x, p.y, p.z, q.x, q.y, q.z, q.w,
                                                         v.x, v.y, v.z, w.x, w.y, w.z]
            elif topic == conv.TOPIC_WRENCH:
                m = deserialize_message(record.data, conv.WrenchStamped)
                f, t = m.wrench.force, m.wrench.torque
                wrench.setdefault(conv.meteoroid_id_of(m), {})[
                    conv.stamp_to_ns(m.header.stamp)] = [f.x, f.y, f.z, t.x, t.y, t.z]
            elif topic == conv.TOPIC_SUMMARY:
                summaries, _ = conv.summary_from_msg(
                    deserialize_message(record.data, conv.DiagnosticArray))
                for values in summaries.values():
                    if "n_bootstrap" in values:
                        n_bootstrap = int(values["n_bootstrap"])
    except BagError as exc:
        raise BagDiffInputError(f"{path}: {exc}") from None
    except (ValueError, TypeError) as exc:
        raise BagDiffInputError(f"{path}: a message does not decode: {exc}") from None
    trajectories = {}
    for mid in sorted(set(odometry) | set(wrench)):
        o, w = odometry.get(mid, {}), wrench.get(mid, {})
        stamps = np.array(sorted(set(o) | set(w)), dtype=np.int64)
        samples = np.full((len(stamps), TRAJECTORY_COLUMNS), np.nan)
        for k, stamp in enumerate(stamps.tolist()):
            if stamp in o:
                samples[k, :13] = o[stamp]
            if stamp in w:
                samples[k, 13:] = w[stamp]
        trajectories[mid] = (stamps, samples)
    return RunData(str(path), "bag", states, trajectories, topics,
                   raw if payloads else None, n_bootstrap)
