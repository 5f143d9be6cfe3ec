"""Offered QoS profiles as rosbag2 (version 9) writes them in YAML.

``qos_profile_dict`` turns a mapping with rosbag2's keys (policy names or
numbers) or an rclpy QoSProfile-like object into rosbag2's form;
``qos_profiles_yaml`` gives the YAML text ``BagWriter.add_topic`` takes;
``parse_qos_yaml`` / ``qos_list_lenient`` read such text back.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import yaml

from meteorot_ros.bags.errors import BagError

__all__ = ["parse_qos_yaml", "qos_list_lenient", "qos_profile_dict", "qos_profiles_yaml"]

_QOS_NAMES = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": ("system_default", "automatic", "manual_by_node", "manual_by_topic",
                   "unknown", "best_available"),
}
_QOS_TIMES = ("deadline", "lifespan", "liveliness_lease_duration")
_INFINITE = {"sec": 9223372036, "nsec": 854775807}   # RMW_DURATION_INFINITE


def _policy_name(key: str, value: Any) -> str:
    names = _QOS_NAMES[key]
    if isinstance(value, bool):
        raise BagError(f"QoS {key} must be a policy name or number, not {value!r}")
    if isinstance(value, int):
        if not 0 <= value < len(names):
            raise BagError(f"QoS {key} {value!r} is not one of 0..{len(names) - 1}")
        return names[value]
    name = getattr(value, "name", value)          # an enum (rclpy's) -> its name
    name = str(name).strip().lower()
    if name not in names:
        raise BagError(f"QoS {key} {value!r} is not one of {', '.join(names)}")
    return name


def _qos_time(key: str, value: Any) -> dict:
    if value is None:
        return dict(_INFINITE)
    if isinstance(value, dict):
        try:
            return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
        except (KeyError, TypeError, ValueError):
            raise BagError(f"QoS {key} {value!r} needs integer 'sec' and 'nsec'") from None
    nanoseconds = getattr(value, "nanoseconds", value)   # rclpy Duration or int ns
    if isinstance(nanoseconds, bool) or not isinstance(nanoseconds, int) or nanoseconds < 0:
        raise BagError(f"QoS {key} {value!r} is not a duration")
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def qos_profile_dict(profile: Any) -> dict:
    """One offered QoS profile in rosbag2's version-9 form.

    ``profile`` is a mapping with rosbag2's keys (policy names or numbers) or
    any object with rclpy QoSProfile's attributes (history, depth,
    reliability, durability, deadline, lifespan, liveliness,
    liveliness_lease_duration, avoid_ros_namespace_conventions).
    """
    def get(key, default=None):
        if isinstance(profile, dict):
            return profile.get(key, default)
        return getattr(profile, key, default)

    out: dict[str, Any] = {
        "history": _policy_name("history", get("history", "keep_last")),
        "depth": int(get("depth", 0) or 0),
        "reliability": _policy_name("reliability", get("reliability", "reliable")),
        "durability": _policy_name("durability", get("durability", "volatile")),
    }
    out["deadline"] = _qos_time("deadline", get("deadline"))
    out["lifespan"] = _qos_time("lifespan", get("lifespan"))
    out["liveliness"] = _policy_name("liveliness", get("liveliness", "automatic"))
    out["liveliness_lease_duration"] = _qos_time(
        "liveliness_lease_duration", get("liveliness_lease_duration"))
    out["avoid_ros_namespace_conventions"] = bool(get("avoid_ros_namespace_conventions", False))
    if out["depth"] < 0:
        raise BagError(f"QoS depth {out['depth']} is negative")
    return out


def qos_profiles_yaml(profiles: Iterable[Any]) -> str:
    """YAML text of a list of offered QoS profiles (see qos_profile_dict);
    '' for none -- what ``BagWriter.add_topic(offered_qos_profiles_yaml=)`` takes."""
    dicts = [qos_profile_dict(p) for p in profiles]
    if not dicts:
        return ""
    return yaml.safe_dump(dicts, default_flow_style=False, sort_keys=False).strip()


def parse_qos_yaml(text: str, topic: str) -> list[dict]:
    if text is None or not str(text).strip():
        return []
    try:
        loaded = yaml.safe_load(str(text))
    except yaml.YAMLError as exc:
        raise BagError(f"offered_qos_profiles of {topic!r} is not YAML: {exc}") from None
    if loaded is None:
        return []
    if isinstance(loaded, dict):
        loaded = [loaded]
    if not isinstance(loaded, list):
        raise BagError(f"offered_qos_profiles of {topic!r} must be a list of profiles, "
                       f"not {type(loaded).__name__}")
    try:
        return [qos_profile_dict(p) for p in loaded]
    except BagError as exc:
        raise BagError(f"offered_qos_profiles of {topic!r}: {exc}") from None


def qos_list_lenient(text: str) -> list:
    """Parse QoS YAML read from a file, never failing (for metadata)."""
    try:
        return parse_qos_yaml(text, "?")
    except BagError:
        try:
            loaded = yaml.safe_load(text)
            return loaded if isinstance(loaded, list) else []
        except yaml.YAMLError:
            return []

