"""A 3-D view of a bag: the meteoroids' meshes along their paths in the `comet` frame.

Everything drawn comes from the bag's own messages: each meteoroid's mesh
(the first ADD of its TRIANGLE_LIST in the bag's MarkerArrays, body frame,
at true size: `markers.true_points`) placed at poses of its frame from the
bag's /tf transforms comet -> meteoroid_<id>, which are also its flight
path (`bags.transforms`; a bag without /tf falls back to the Odometry
poses), and the nucleus radius from the first transform of each flight (the
release point lies on the surface). Each meteoroid leaves from its own release direction on the
sunlit hemisphere (Sun along +x), so the paths fan out into a coma. Meteoroids are centimetres across and fly 100 km, so the meshes
are enlarged by a stated factor; the right panel shows one meteoroid's
successive markers side by side at their true attitudes (its tumbling).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def load_view_data(bag, *, allow_incomplete: bool = False):
    """{meteoroid id: {"markers": [(t, Marker)], "path": (N, 3) positions,
    "poses": [(t, translation, rotation)]}}: "markers" holds the mesh Marker
    (its first ADD) once per pose drawn, at the attitudes of up to 8 poses.

    Paths from the bag's /tf (comet -> meteoroid_<id>), or from its Odometry
    when it has no /tf (a bag recorded before the recorder wrote TF)."""
    from rclpy.serialization import deserialize_message
    from meteorot_ros.bags.reader import bag_info, read_bag
    from meteorot_ros.bags.transforms import decode_tf_message
    from meteorot_ros.ros import conversions as conv
    has_tf = conv.TOPIC_TF in bag_info(bag, allow_incomplete=allow_incomplete).topics
    paths = conv.TOPIC_TF if has_tf else conv.TOPIC_ODOMETRY
    data, meshes = {}, {}

    def entry(mid):
        return data.setdefault(mid, {"markers": [], "path": [], "poses": []})
    for record in read_bag(bag, topics=[conv.TOPIC_MARKER, paths],
                           allow_incomplete=allow_incomplete):
        if conv.interface_name(record.topic) == conv.TOPIC_MARKER:
            array = deserialize_message(record.data, conv.TOPIC_TYPES[conv.TOPIC_MARKER])
            for msg in array.markers:
                if msg.ns == conv.MARKER_NAMESPACE and msg.action == conv.Marker.ADD:
                    meshes.setdefault(int(msg.id), msg)
        elif record.topic == conv.TOPIC_TF:
            for t in decode_tf_message(record.data):
                if t.parent == conv.COMET_FRAME:
                    entry(conv.meteoroid_id_from_frame(t.child))["poses"].append(
                        (t.stamp_ns * 1e-9, t.translation, t.rotation))
        else:
            msg = deserialize_message(record.data, conv.Odometry)
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            entry(conv.meteoroid_id_of(msg))["poses"].append(
                (conv.stamp_to_seconds(msg.header.stamp), (p.x, p.y, p.z),
                 (q.x, q.y, q.z, q.w)))
    for mid, e in data.items():
        e["poses"].sort(key=lambda pose: pose[0])
        e["path"] = np.array([p for _, p, _ in e["poses"]], dtype=float).reshape(-1, 3)
        if mid in meshes and e["poses"]:
            picks = np.unique(np.linspace(0, len(e["poses"]) - 1, 8).astype(int))
            e["markers"] = [(e["poses"][k][0], meshes[mid], e["poses"][k]) for k in picks]
    return data


def _triangles(item, enlarge: float, about=None):
    """A mesh Marker's triangles in `comet` at one pose of its frame, true size
    times `enlarge` (about the pose's position, or about `about`)."""
    from meteorot_ros.physics.spin import rotate
    from meteorot_ros.ros.markers import true_points
    _, msg, (_, translation, rotation) = item
    body = true_points(msg)
    turned = np.array([rotate(rotation, p) for p in body]).reshape(-1, 3)
    centre = np.asarray(translation if about is None else about, dtype=float)
    return (centre + enlarge * turned).reshape(-1, 3, 3)


def render_bag_view(bag, path, *, max_meteoroids: int = 12, title: str | None = None,
                    allow_incomplete: bool = False) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    from meteorot_ros.ros.markers import true_points

    data = load_view_data(bag, allow_incomplete=allow_incomplete)
    ids = sorted(i for i, e in data.items() if e["markers"])[:max_meteoroids]
    if not ids:
        raise ValueError(f"bag {bag}: no meteorot/marker messages to draw")
    starts = [data[i]["path"][0] for i in ids if len(data[i]["path"])]
    radius = float(np.median([np.linalg.norm(p) for p in starts])) if starts else 1.0
    extent = max(float(np.max(np.abs(data[i]["path"]))) for i in ids if len(data[i]["path"]))
    size = max(float(np.ptp(true_points(data[ids[0]]["markers"][0][1]), axis=0).max()), 1e-9)
    target = 0.06 * extent / size
    decade = 10 ** math.floor(math.log10(target))
    enlarge = max(m * decade for m in (1, 2, 5) if m * decade <= target)

    fig = plt.figure(figsize=(13, 6.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    u, v = np.mgrid[0:2 * np.pi:40j, 0:np.pi:20j]
    ax.plot_surface(radius * np.cos(u) * np.sin(v), radius * np.sin(u) * np.sin(v),
                    radius * np.cos(v), color="0.55", alpha=0.5, linewidth=0)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, len(ids)))
    for colour, mid in zip(colours, ids):
        entry = data[mid]
        if len(entry["path"]):
            p = entry["path"]
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colour, lw=0.8)
        for item in entry["markers"]:
            poly = Poly3DCollection(_triangles(item, enlarge), facecolor=colour,
                                    edgecolor="none", alpha=0.9)
            ax.add_collection3d(poly)
    points = np.vstack([data[i]["path"] for i in ids if len(data[i]["path"])]
                       + [np.zeros((1, 3))])
    low = np.minimum(points.min(axis=0), -1.2 * radius)
    high = np.maximum(points.max(axis=0), 1.2 * radius)
    pad = 0.05 * (high - low)
    low, high = low - pad, high + pad
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_zlim(low[2], high[2])
    ax.set_box_aspect(tuple(high - low))
    ax.view_init(elev=24, azim=-60)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(f"{len(ids)} meteoroids in the comet frame (Sun along +x, meshes "
                 f"x{enlarge:g}),\npaths from /tf, nucleus R = {radius / 1e3:.2f} km, "
                 f"from {Path(bag).name}", fontsize=10)

    _draw_one_meteoroid(fig.add_subplot(1, 2, 2, projection="3d"), data, ids, size)
    fig.suptitle(title or "meteorot bag: /tf paths and the meshes of meteorot/marker in "
                          "`comet`",
                 fontsize=12)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _draw_one_meteoroid(ax2, data, ids, size) -> None:
    """The right panel: one meteoroid's mesh at successive attitudes, in flight order."""
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    mid = max(ids, key=lambda i: len(data[i]["markers"]))
    markers = data[mid]["markers"][:8]
    spacing = 1.6 * size
    for k, item in enumerate(markers):
        t = item[0]
        tri = _triangles(item, 1.0, about=(k * spacing, 0.0, 0.0))
        ax2.add_collection3d(Poly3DCollection(tri, facecolor=plt.cm.copper(0.3 + 0.08 * k),
                                              edgecolor="0.2", linewidth=0.1))
        ax2.text(k * spacing, 0.0, -0.9 * size, f"t={t:.0f}s", fontsize=7, ha="center")
    half = 0.6 * spacing
    ax2.set_xlim(-half, (len(markers) - 1) * spacing + half)
    ax2.set_ylim(-half, half)
    ax2.set_zlim(-half, half)
    ax2.set_box_aspect((len(markers) * 2 * half, 2 * half, 2 * half))
    ax2.view_init(elev=20, azim=-75)
    ax2.set_axis_off()
    ax2.set_title(f"meteoroid_{mid}: its mesh at the attitudes of its frame (comet "
                  f"frame) along its flight", fontsize=10)
