"""A PNG contact sheet of a shape library: one row per set, lit to show relief.

Each mesh is drawn in its principal-axis frame (long axis across), seen
obliquely from above its flattest side, with back faces culled and the
front facets painted far to near (painter's algorithm: exact enough for
closed rocks at this size). Shading is Lambert from a low key light plus a
fill light and a little ambient, so that facets, bumps, pits and cracks
show. Matplotlib's Agg backend: no screen needed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SET_COLOURS = {
    "fragments": (0.50, 0.50, 0.52),  # grey volcanic rock
    "gravel": (0.72, 0.68, 0.60),     # light metamorphic pebble
    "clay": (0.74, 0.56, 0.38),       # dry ochre clay
}
_DEFAULT_COLOUR = (0.65, 0.62, 0.58)


def _view_rotation(azimuth_deg=-30.0, elevation_deg=50.0):
    """Rows: screen x, screen y, towards the viewer, in body coordinates."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    towards = np.array([np.sin(az) * np.cos(el), -np.cos(az) * np.cos(el), np.sin(el)])
    right = np.cross([0.0, 0.0, 1.0], towards)
    right /= np.linalg.norm(right)
    up = np.cross(towards, right)
    return np.vstack([right, up, towards])


def draw_body(ax, vertices, faces, colour=_DEFAULT_COLOUR):
    """Draw one mesh (body frame, any units) into a 2-D matplotlib axes."""
    from matplotlib.collections import PolyCollection

    rotation = _view_rotation()
    view = np.asarray(vertices, dtype=float) @ rotation.T
    tri = view[np.asarray(faces)]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    front = normal[:, 2] > 0.0
    tri, normal = tri[front], normal[front]
    order = np.argsort(tri[:, :, 2].mean(axis=1))  # far first
    tri, normal = tri[order], normal[order]
    key = np.array([-0.55, 0.65, 0.52])
    key /= np.linalg.norm(key)
    fill = np.array([0.6, -0.3, 0.75])
    fill /= np.linalg.norm(fill)
    half = key + np.array([0.0, 0.0, 1.0])
    half /= np.linalg.norm(half)
    light = (0.18 + 0.75 * np.clip(normal @ key, 0.0, None)
             + 0.18 * np.clip(normal @ fill, 0.0, None))
    colours = np.clip(np.outer(light, colour)
                      + 0.12 * np.clip(normal @ half, 0.0, None)[:, None] ** 24, 0.0, 1.0)
    collection = PolyCollection(tri[:, :, :2], facecolors=colours, edgecolors=colours,
                                linewidths=0.15, antialiaseds=False)
    ax.add_collection(collection)
    extent = np.abs(view[:, :2]).max() * 1.05
    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_axis_off()


def render_contact_sheet(sets: dict, out_file, *, title: str = "", dpi: int = 110,
                         labels: dict | None = None) -> Path:
    """Render {set name: [Body or trimesh.Trimesh, ...]} to a PNG, one row per set.

    Shapes are drawn at equal volume, so their forms, not sizes, compare.
    `labels` ({shape name: text}) adds a second title line per shape (the
    library's: its windmill asymmetry W).
    """
    import matplotlib
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from meteorot_ros.physics.body import body_from_mesh

    out_file = Path(out_file)
    rows = len(sets)
    columns = max(len(v) for v in sets.values())
    fig, axes = plt.subplots(rows, columns, figsize=(1.75 * columns, 1.85 * rows + 0.3),
                             squeeze=False)
    fig.patch.set_facecolor("white")
    bodies = {name: [shape if hasattr(shape, "content_hash")  # a Body already
                     else body_from_mesh(shape, 1.0, name=f"{name}_{k + 1}")
                     for k, shape in enumerate(shapes)]
              for name, shapes in sets.items()}
    rotation = _view_rotation()
    extent = 1.02 * max(np.abs((b.vertices / b.size) @ rotation[:2].T).max()
                        for shapes in bodies.values() for b in shapes)
    for row, (name, shapes) in enumerate(bodies.items()):
        for column in range(columns):
            ax = axes[row, column]
            ax.set_axis_off()
            if column >= len(shapes):
                continue
            shape = shapes[column]
            draw_body(ax, shape.vertices / shape.size, shape.faces,
                      SET_COLOURS.get(name, _DEFAULT_COLOUR))
            ax.set_xlim(-extent, extent)
            ax.set_ylim(-extent, extent)
            label = (labels or {}).get(shape.name)
            ax.set_title(shape.name if label is None else f"{shape.name}\n{label}",
                         fontsize=6, pad=1)
        axes[row, 0].text(-0.08, 0.5, name, transform=axes[row, 0].transAxes, rotation=90,
                          ha="right", va="center", fontsize=10, fontweight="bold")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.subplots_adjust(left=0.03, right=0.995, top=0.86 if title else 0.97, bottom=0.01,
                        wspace=0.02, hspace=0.12)
    out_file.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_file, dpi=dpi, facecolor="white", metadata={"Software": None})
    plt.close(fig)
    return out_file
