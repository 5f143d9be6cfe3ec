"""meteorot/swarm: every meteoroid in flight at one tick, as one PointCloud2.

A host with thousands of meteoroids in flight reads one message per tick
(frame `comet`) instead of thousands of Odometry messages.
"""

from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import PointCloud2, PointField

from meteorot_ros.ros.conversions import (COMET_FRAME, meteoroid_id_from_frame,
                                          odometry_velocity_comet, stamp_from_ns)

# one point per meteoroid: its id, position and velocity in `comet` (the
# Odometry's pose and comet-frame velocity of the same sample), spin frequency,
# and time_offset: the sample's stamp minus the message's (the tick) [s]
SWARM_FIELDS = (("id", PointField.UINT32, "<u4"), ("x", PointField.FLOAT64, "<f8"),
                ("y", PointField.FLOAT64, "<f8"), ("z", PointField.FLOAT64, "<f8"),
                ("vx", PointField.FLOAT64, "<f8"), ("vy", PointField.FLOAT64, "<f8"),
                ("vz", PointField.FLOAT64, "<f8"), ("spin_frequency", PointField.FLOAT64, "<f8"),
                ("time_offset", PointField.FLOAT64, "<f8"))
SWARM_DTYPE = np.dtype([(name, code) for name, _, code in SWARM_FIELDS])


def swarm_row(odometry: Odometry, sample, time_offset: float = 0.0) -> tuple:
    """One swarm point: the Odometry's position and comet-frame velocity (the
    very floats a subscriber reads from it), the sample's spin frequency."""
    p = odometry.pose.pose.position
    v = odometry_velocity_comet(odometry)
    wx, wy, wz = (float(c) for c in sample.angular_velocity)
    spin = math.sqrt(wx * wx + wy * wy + wz * wz) / (2.0 * math.pi)
    return (meteoroid_id_from_frame(odometry.child_frame_id), p.x, p.y, p.z,
            float(v[0]), float(v[1]), float(v[2]), spin, float(time_offset))


def swarm_cloud(stamp_ns: int, rows) -> PointCloud2:
    """The meteorot/swarm PointCloud2 (frame `comet`) of `rows` (`swarm_row`)."""
    data = np.array(list(rows), dtype=SWARM_DTYPE)
    msg = PointCloud2()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = COMET_FRAME
    msg.height, msg.width = 1, len(data)
    msg.fields = [PointField(name=name, offset=SWARM_DTYPE.fields[name][1], datatype=kind,
                             count=1) for name, kind, _ in SWARM_FIELDS]
    msg.is_bigendian = False
    msg.point_step = SWARM_DTYPE.itemsize
    msg.row_step = msg.point_step * len(data)
    msg.data = data.tobytes()
    msg.is_dense = True
    return msg


def swarm_points(msg: PointCloud2) -> np.ndarray:
    """The structured array (SWARM_DTYPE) of a meteorot/swarm message."""
    return np.frombuffer(bytes(msg.data), dtype=SWARM_DTYPE, count=msg.width * msg.height)
