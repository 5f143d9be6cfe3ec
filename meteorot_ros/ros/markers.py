"""The viewers' markers: each meteoroid's mesh in its own frame, the nucleus in `comet`.

`meteorot/marker` carries visualization_msgs/MarkerArray messages. Each one
is the whole scene a 3-D viewer (RViz, Foxglove, Lichtblick) should show
from its time on (`MarkerScene.array`):

- the nucleus: a SPHERE in `comet` (ns `nucleus`, id 0), its scale the
  nucleus diameter 2 Rc, at its true size;
- every meteoroid in flight: a TRIANGLE_LIST of its decimated mesh (ns
  `meteoroid`, id = the meteoroid id) in its own body frame
  `meteoroid_<id>`, with the identity pose and `frame_locked` true, so that
  the viewer moves it with its TF frame and nothing is sent per sample. Its
  points are the body-frame mesh times `mesh_display_scale` (1: true size),
  so that a body of millimetres shows at coma distances; `Marker.text`
  names the factor (`mesh_display_scale=<s>`) and `true_points` divides it
  out again;
- a DELETE (ns `meteoroid`, the id, frame `meteoroid_<id>`, stamped at the
  flight's end) for each meteoroid whose flight ended since the array before.

The simulator publishes an array when the scene changes: in the publishing
group of the first release (the nucleus with it), then in every group that
released or ended a meteoroid, after that group's samples (so a mesh comes
after the first transform of its frame, a DELETE after the last). Why whole
scenes rather than one Marker per event: a viewer that joins late gets the
latest arrays from the publisher's history (TRANSIENT_LOCAL, `qos.py`), and
a bag viewer after a seek gets only the latest message of each topic before
the new time (Lichtblick's backfill), so the latest array alone must hold
every mesh in flight and the nucleus. When flights do not overlap
(`release_rate` 0, the default) each mesh is therefore sent exactly once
per flight; when they do, an array repeats the meshes still in flight.
"""

from __future__ import annotations

import numpy as np

from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from meteorot_ros.ros.conversions import (COMET_FRAME, MARKER_NAMESPACE, meteoroid_frame,
                                          stamp_from_ns)

NUCLEUS_NAMESPACE = "nucleus"
NUCLEUS_ID = 0
MESH_COLOR = (0.85, 0.55, 0.25, 1.0)        # warm brown, bright under a viewer's light
NUCLEUS_COLOR = (0.45, 0.45, 0.48, 1.0)
SCALE_KEY = "mesh_display_scale="


def _color(rgba) -> ColorRGBA:
    return ColorRGBA(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _identity_pose() -> Pose:
    return Pose(position=Point(x=0.0, y=0.0, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _marker(ns: str, marker_id: int, frame_id: str, stamp_ns: int, action: int) -> Marker:
    msg = Marker()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = frame_id
    msg.ns = ns
    msg.id = int(marker_id)
    msg.action = action
    return msg


def mesh_marker(mesh, meteoroid_id: int, stamp_ns: int, *, display_scale: float = 1.0,
                color=MESH_COLOR) -> Marker:
    """The ADD of meteoroid <id>'s mesh: TRIANGLE_LIST in `meteoroid_<id>`, frame-locked.

    `mesh` = (vertices, faces), decimated, in the body frame at true size [m];
    the points are its triangles times `display_scale`.
    """
    display_scale = float(display_scale)
    if not (np.isfinite(display_scale) and display_scale > 0.0):
        raise ValueError(f"mesh_display_scale {display_scale!r} is not a positive number")
    vertices, faces = mesh
    msg = _marker(MARKER_NAMESPACE, meteoroid_id, meteoroid_frame(meteoroid_id), stamp_ns,
                  Marker.ADD)
    msg.type = Marker.TRIANGLE_LIST
    msg.pose = _identity_pose()
    msg.scale = Vector3(x=1.0, y=1.0, z=1.0)
    msg.color = _color(color)
    msg.frame_locked = True
    msg.text = f"{SCALE_KEY}{display_scale!r}"
    tri = np.asarray(vertices, dtype=float)[np.asarray(faces).reshape(-1)] * display_scale
    msg.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in tri]
    return msg


def mesh_delete(meteoroid_id: int, stamp_ns: int) -> Marker:
    """The DELETE of meteoroid <id>'s mesh: its flight ended at `stamp_ns`."""
    return _marker(MARKER_NAMESPACE, meteoroid_id, meteoroid_frame(meteoroid_id), stamp_ns,
                   Marker.DELETE)


def nucleus_marker(radius: float, stamp_ns: int, color=NUCLEUS_COLOR) -> Marker:
    """The nucleus: a sphere of radius `radius` [m] about the origin of `comet`."""
    radius = float(radius)
    if not (np.isfinite(radius) and radius > 0.0):
        raise ValueError(f"nucleus radius {radius!r} is not a positive number")
    msg = _marker(NUCLEUS_NAMESPACE, NUCLEUS_ID, COMET_FRAME, stamp_ns, Marker.ADD)
    msg.type = Marker.SPHERE
    msg.pose = _identity_pose()
    msg.scale = Vector3(x=2.0 * radius, y=2.0 * radius, z=2.0 * radius)
    msg.color = _color(color)
    return msg


class MarkerScene:
    """What the viewers should show: the nucleus and the meshes in flight.

    `add` and `end` record a release and an end; `pending` says whether an
    array is due; `array(stamp_ns)` is that array (and clears the pending
    changes).
    """

    def __init__(self, nucleus_radius: float, display_scale: float = 1.0):
        self.nucleus_radius = float(nucleus_radius)
        self.display_scale = float(display_scale)
        self.in_flight = {}                 # meteoroid id -> its mesh Marker (ADD)
        self.ended = {}                     # meteoroid id -> end stamp [ns], since the last array
        self.nucleus = None                 # the nucleus Marker, from the first array on
        self._changed = False

    def add(self, meteoroid_id: int, mesh, stamp_ns: int) -> None:
        self.in_flight[int(meteoroid_id)] = mesh_marker(mesh, meteoroid_id, stamp_ns,
                                                        display_scale=self.display_scale)
        self._changed = True

    def end(self, meteoroid_id: int, stamp_ns: int) -> None:
        if self.in_flight.pop(int(meteoroid_id), None) is not None:
            self.ended[int(meteoroid_id)] = int(stamp_ns)
            self._changed = True

    def pending(self) -> bool:
        return self.nucleus is None or self._changed

    def array(self, stamp_ns: int) -> MarkerArray:
        if self.nucleus is None:
            self.nucleus = nucleus_marker(self.nucleus_radius, stamp_ns)
        markers = [self.nucleus, *(self.in_flight[i] for i in sorted(self.in_flight)),
                   *(mesh_delete(i, s) for i, s in sorted(self.ended.items()))]
        self.ended, self._changed = {}, False
        return MarkerArray(markers=markers)


# --- reading markers back ------------------------------------------------------------

def display_scale_of(msg: Marker) -> float:
    """The mesh_display_scale a meteoroid's mesh Marker was drawn at (1 if unnamed)."""
    text = msg.text or ""
    return float(text[len(SCALE_KEY):]) if text.startswith(SCALE_KEY) else 1.0


def true_points(msg: Marker) -> np.ndarray:
    """(N, 3) points of a mesh Marker at the body's true size, in its own frame."""
    points = np.array([[p.x, p.y, p.z] for p in msg.points], dtype=float).reshape(-1, 3)
    return points / display_scale_of(msg)
