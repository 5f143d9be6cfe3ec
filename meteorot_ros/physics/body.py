"""A meteoroid as a rigid body: validated closed mesh -> mass properties.

`load_body` reads a mesh (STL, OBJ, PLY), refuses anything that is not a
closed, consistently outward-oriented polyhedron of positive volume, rescales
it to the equal-volume diameter D (physics spec section 2), moves it to its
centre of mass and rotates it onto its principal axes (I1 <= I2 <= I3,
right-handed). The result, `Body`, carries the facet arrays that the drag
laws sum over.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from . import fixed_order

MESH_SUFFIXES = (".stl", ".obj", ".ply")


class MeshError(ValueError):
    """A mesh that cannot be a meteoroid; the message names file and defect."""


@dataclass(frozen=True, eq=False)
class Body:
    """A uniform-density polyhedral meteoroid in its principal-axis frame.

    The mesh is expressed in the body frame: origin at the centre of mass,
    x along the axis of the smallest moment of inertia (I1), z along the
    largest (I3). The content hash of the mesh as given keys the drag
    direction tables, which are computed at D = 1 m (they scale as D^2, D^3).
    """

    name: str
    shape_set: str
    source: str
    size: float                 # D [m]
    density: float              # [kg m^-3]
    mass: float                 # [kg]
    inertia: np.ndarray         # (3,) principal moments, ascending [kg m^2]
    vertices: np.ndarray        # (V, 3) body frame [m]
    faces: np.ndarray           # (F, 3) int
    normals: np.ndarray         # (F, 3) unit outward normals
    areas: np.ndarray           # (F,) [m^2]
    centroids: np.ndarray       # (F, 3) facet centroids relative to the CoM [m]
    content_hash: str           # sha256 of the mesh as given (vertices, faces)
    unit_vertices: np.ndarray | None = None  # (V, 3) the same body at D = 1 m, exactly

    def at_unit_size(self) -> "Body":
        """This body at D = 1 m, computed from the unit-size vertices that every
        size is scaled from, so it is the same object bit for bit whatever D
        this body has (the direction tables are built from it)."""
        return self.at_size(1.0)

    def at_size(self, size: float, density: float | None = None) -> "Body":
        """The same shape at equal-volume diameter `size` [m] (and `density`, by
        default this body's), scaled from the unit-size vertices, so the result
        does not depend on the size this body has; the content hash, and so the
        direction table, is shared."""
        if self.unit_vertices is None:
            raise ValueError(f"body {self.name!r} has no unit-size geometry (not built by "
                             "body_from_mesh)")
        density = self.density if density is None else density
        _check_size_density(size, density)
        return _sized_body(self.unit_vertices, self.faces, float(size), float(density),
                           name=self.name, shape_set=self.shape_set, source=self.source,
                           content_hash=self.content_hash)

    @property
    def facet_count(self) -> int:
        return int(self.faces.shape[0])

    def trimesh(self) -> trimesh.Trimesh:
        """The body-frame mesh as a trimesh object (for ray casting, export)."""
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


def read_mesh(path: str | Path) -> trimesh.Trimesh:
    """Read a mesh file; MeshError if it cannot be read as a triangle mesh."""
    path = Path(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(
            f"shape file {path}: unsupported format {path.suffix!r} "
            f"(expected one of {', '.join(MESH_SUFFIXES)})")
    if not path.is_file():
        raise MeshError(f"shape file {path}: no such file")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshError(f"shape file {path}: cannot be read ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"shape file {path}: holds no triangles")
    return mesh


def validate_mesh(mesh: trimesh.Trimesh, source: str) -> None:
    """Refuse a mesh that is not a closed, outward, positive-volume polyhedron."""
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError(f"shape file {source}: vertex coordinates are not finite")
    degenerate = mesh.area_faces <= 0.0
    if np.any(degenerate):
        raise MeshError(
            f"shape file {source}: {int(degenerate.sum())} degenerate facets of zero area")
    if not mesh.is_watertight:
        edges = trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1)
        raise MeshError(
            f"shape file {source}: not closed (not watertight: {len(edges)} open edges)")
    if not mesh.is_winding_consistent:
        raise MeshError(f"shape file {source}: facet winding is inconsistent")
    volume = float(mesh.volume)
    if not volume > 0.0:
        raise MeshError(
            f"shape file {source}: facets point inward (signed volume {volume:.6g} <= 0)")


def principal_frame(mesh: trimesh.Trimesh):
    """Centre of mass, ascending principal moments and a right-handed rotation.

    Returns (com, moments, axes) for unit density, with `axes` columns the
    principal directions so that body = (x - com) @ axes.
    """
    props = trimesh.triangles.mass_properties(mesh.triangles, density=1.0)
    tensor = np.asarray(props["inertia"], dtype=float)
    # fixed-order arithmetic, not LAPACK: the frame must not depend on the CPU
    moments, axes = fixed_order.symmetric_eigen3(0.5 * (tensor + tensor.T))
    return np.asarray(props["center_mass"], dtype=float), moments, orient_axes(axes)


def orient_axes(axes: np.ndarray) -> np.ndarray:
    """Fix the signs of eigenvector columns `axes` deterministically, in place.

    Each column gets its largest component positive, then the third column
    is flipped if needed so that the frame is right-handed (det > 0).
    Returns `axes`.
    """
    for k in range(3):
        if axes[np.argmax(np.abs(axes[:, k])), k] < 0.0:
            axes[:, k] = -axes[:, k]
    if fixed_order.det3(axes) < 0.0:
        axes[:, 2] = -axes[:, 2]
    return axes


def body_from_mesh(mesh: trimesh.Trimesh, size: float, density: float = 1600.0, *,
                   name: str = "mesh", shape_set: str = "", source: str = "") -> Body:
    """Build a `Body` of equal-volume diameter `size` from a closed mesh."""
    source = source or name
    _check_size_density(size, density)
    validate_mesh(mesh, source)

    # unit size first: D = 1 m, so that the content hash does not depend on D
    target_volume = math.pi / 6.0
    vertices = np.asarray(mesh.vertices, dtype=float)
    vertices = vertices * (target_volume / float(mesh.volume)) ** (1.0 / 3.0)
    unit = trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False)
    com, _, axes = principal_frame(unit)
    unit_vertices = fixed_order.matmul(vertices - com, axes)
    unit_vertices = np.ascontiguousarray(unit_vertices)
    faces = np.ascontiguousarray(np.asarray(mesh.faces, dtype=np.int64))
    # the key of the direction-table cache: the mesh exactly as given (its
    # principal frame, and so its table, follow from it deterministically)
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    digest.update(faces.astype("<i8").tobytes())
    content_hash = digest.hexdigest()

    return _sized_body(unit_vertices, faces, float(size), float(density), name=name,
                       shape_set=shape_set, source=str(source), content_hash=content_hash)


def _check_size_density(size, density) -> None:
    """ValueError naming the bad value unless both are positive finite numbers."""
    if not (isinstance(size, (int, float)) and math.isfinite(size) and size > 0.0):
        raise ValueError(f"size must be a positive finite diameter in m, got {size!r}")
    if not (isinstance(density, (int, float)) and math.isfinite(density) and density > 0.0):
        raise ValueError(f"density must be positive and finite, got {density!r}")


def _sized_body(unit_vertices: np.ndarray, faces: np.ndarray, size: float, density: float, *,
                name: str, shape_set: str, source: str, content_hash: str) -> Body:
    """The body of diameter `size` scaled from its unit-size principal-frame vertices."""
    body_vertices = unit_vertices * size
    body_mesh = trimesh.Trimesh(body_vertices, faces, process=False)
    triangles = body_mesh.triangles
    props = trimesh.triangles.mass_properties(triangles, density=density)
    tensor = np.asarray(props["inertia"], dtype=float)
    inertia = np.array([tensor[0, 0], tensor[1, 1], tensor[2, 2]])
    cross = triangles[:, 1] - triangles[:, 0]
    cross = np.cross(cross, triangles[:, 2] - triangles[:, 0])
    double_area = fixed_order.row_norms(cross)
    return Body(
        name=name,
        shape_set=shape_set,
        source=str(source),
        size=float(size),
        density=float(density),
        mass=float(props["mass"]),
        inertia=inertia,
        vertices=body_vertices,
        faces=faces,
        normals=np.ascontiguousarray(cross / double_area[:, None]),
        areas=np.ascontiguousarray(0.5 * double_area),
        centroids=np.ascontiguousarray(triangles.mean(axis=1)),
        content_hash=content_hash,
        unit_vertices=unit_vertices,
    )


def load_body(path: str | Path, size: float, density: float = 1600.0, *,
              shape_set: str = "") -> Body:
    """Read, validate and normalise a mesh file into a `Body` of size `size`."""
    path = Path(path)
    mesh = read_mesh(path)
    return body_from_mesh(mesh, size, density, name=path.stem,
                          shape_set=shape_set or path.parent.name, source=str(path))
