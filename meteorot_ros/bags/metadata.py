"""rosbag2's metadata.yaml: building, writing (atomically) and reading it.

``metadata_dict`` builds the ``rosbag2_bagfile_information`` mapping
(version 9) from per-file entries and per-topic infos; ``dump_yaml`` is the
one YAML form used for the file and for the copy embedded in the MCAP
file's ``rosbag2`` Metadata record; ``write_metadata_file`` replaces
metadata.yaml atomically; ``read_metadata`` reads it back.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml

from meteorot_ros.bags.conventions import (BAG_VERSION, MAX_TIME_NS, METADATA_FILE,
                                           ROS_DISTRO, SERIALIZATION_FORMAT,
                                           STORAGE_IDENTIFIER)
from meteorot_ros.bags.errors import BagError
from meteorot_ros.bags.records import TopicInfo

__all__ = ["dump_yaml", "metadata_dict", "read_metadata", "write_metadata_file"]

FileEntry = tuple[str, int, int, int]       # (relative path, start_ns, end_ns, count)


def metadata_dict(files: list[FileEntry], topics: list[tuple[TopicInfo, list]],
                  custom_data: dict[str, str] | None) -> dict:
    """files: (relative path, start_ns, end_ns, count); topics: (info, qos list)."""
    counted = [f for f in files if f[3]]
    count = sum(f[3] for f in files)
    start = min((f[1] for f in counted), default=MAX_TIME_NS)
    end = max((f[2] for f in counted), default=MAX_TIME_NS)
    return {
        "version": BAG_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": max(0, end - start)},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": info.name,
                "type": info.msgtype,
                "serialization_format": SERIALIZATION_FORMAT,
                "offered_qos_profiles": qos,
                "type_description_hash": info.type_hash,
            },
             "message_count": info.message_count}
            for info, qos in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f[0] for f in files],
        "files": [
            {"path": path,
             "starting_time": {"nanoseconds_since_epoch": s if n else MAX_TIME_NS},
             "duration": {"nanoseconds": max(0, e - s) if n else 0},
             "message_count": n}
            for path, s, e, n in files],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ROS_DISTRO,
    }


def dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False,
                          allow_unicode=True, width=100000)


def write_metadata_file(folder: Path, info: dict) -> Path:
    path = folder / METADATA_FILE
    tmp = folder / (METADATA_FILE + ".tmp")
    tmp.write_text(dump_yaml({"rosbag2_bagfile_information": info}), encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_metadata(path: str | os.PathLike) -> dict:
    """The rosbag2_bagfile_information mapping of a bag folder's metadata.yaml."""
    folder = Path(path)
    meta = folder / METADATA_FILE if folder.is_dir() else folder
    try:
        loaded = yaml.safe_load(meta.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BagError(f"cannot read {meta}: {exc.strerror or exc}") from None
    except yaml.YAMLError as exc:
        raise BagError(f"{meta} is not YAML: {exc}") from None
    if not isinstance(loaded, dict) or not isinstance(
            loaded.get("rosbag2_bagfile_information"), dict):
        raise BagError(f"{meta} has no rosbag2_bagfile_information mapping")
    return loaded["rosbag2_bagfile_information"]

