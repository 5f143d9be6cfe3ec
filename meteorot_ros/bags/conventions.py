"""The rosbag2 (Jazzy) conventions a bag follows, as constants.

A bag is a folder, as rosbag2 lays it out::

    <folder>/metadata.yaml          rosbag2_bagfile_information, version 9
    <folder>/<folder name>_0.mcap   profile ros2, ros2msg schemas, cdr channels

Shared by the writer, the reader, metadata.yaml and repair; no code here.
"""

from __future__ import annotations

__all__ = [
    "BAG_VERSION",
    "DEFAULT_CHUNK_SIZE",
    "MAX_TIME_NS",
    "MCAP_MAGIC",
    "METADATA_FILE",
    "METADATA_KEY",
    "METADATA_RECORD",
    "PROFILE",
    "ROS_DISTRO",
    "SCHEMA_ENCODING",
    "SERIALIZATION_FORMAT",
    "STORAGE_IDENTIFIER",
]

BAG_VERSION = 9                    # rosbag2 metadata version (Jazzy)
ROS_DISTRO = "jazzy"
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
SCHEMA_ENCODING = "ros2msg"
PROFILE = "ros2"
METADATA_FILE = "metadata.yaml"
METADATA_RECORD = "rosbag2"        # name of the MCAP Metadata record ...
METADATA_KEY = "serialized_metadata"   # ... and its key, holding metadata.yaml's text
DEFAULT_CHUNK_SIZE = 512 * 1024    # bytes of uncompressed records per chunk
MAX_TIME_NS = 2**63 - 1            # rosbag2's starting_time of an empty bag
MCAP_MAGIC = b"\x89MCAP0\r\n"
