"""Shape sets on disk: listing, validation, statistics and the manifest.

A shape directory holds one subfolder per set (fragments/, gravel/, clay/
for the shipped library, anything for a user's own scans), each holding
STL, OBJ or PLY meshes. `shape_sets` lists them; `validate_shape_sets`
reads every file and refuses, with a `MeshError` naming the file and the
defect, anything that is not a closed, outward-oriented, non-self-
intersecting polyhedron. The shipped library also has a manifest
(manifest.json) with per-shape statistics; `read_manifest` reads it and
`manifest_mismatches` compares it with the files.

Statistics (all dimensionless except the volume):
- axis ratios b/a, c/a of the equivalent ellipsoid (same volume and second
  moments, i.e. the inertia ellipsoid of a uniform body);
- convexity = volume / convex-hull volume;
- crease index = total length of the edges whose dihedral angle (between
  the facet normals) exceeds 30 deg, divided by sqrt(surface area): about
  4.9 for a cube, 0 for a smooth body;
- planar fraction = area fraction of facets whose neighbourhood (centroids
  within 0.1 D) is, for at least 90 % of its area, within 10 deg of the
  facet's own normal;
- asymmetry = mean over quasi-uniform flow directions of |M| / (|F| D)
  (physics spec section 5), per interaction, with and without shadowing;
- windmill = the windmill asymmetry W (windmill.py: the rotation-averaged
  spin-up about each principal axis in a perpendicular flow), keyed like the
  asymmetry.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .. import resources
from .standard_spin import STANDARD_SPIN_DEFINITION
from .windmill import WINDMILL_AZIMUTHS, windmill_asymmetries
from meteorot_ros.physics.body import MESH_SUFFIXES, Body, MeshError, body_from_mesh, read_mesh, validate_mesh

LIBRARY_SETS = ("fragments", "gravel", "clay")   # the shipped sets, in display order
MANIFEST_NAME = "manifest.json"
CONTACT_SHEET_NAME = "contact_sheet.png"
ASYMMETRY_DIRECTIONS = 300
CREASE_ANGLE_DEG = 30.0
PLANAR_RADIUS = 0.1          # neighbourhood radius, in units of D
PLANAR_ANGLE_DEG = 10.0
PLANAR_SHARE = 0.9
ASYMMETRY_KEYS = ("specular_shadowed", "specular_unshadowed",
                  "diffuse_shadowed", "diffuse_unshadowed")


# --------------------------------------------------------------------------
# listing and validation

def shape_sets(directory=None) -> dict[str, list[Path]]:
    """{set name: sorted mesh paths} for each subfolder holding meshes.

    Sets come in LIBRARY_SETS order (fragments, gravel, clay), then any
    other subfolders alphabetically.

    `directory` defaults to the package's shapes/ folder. Files whose suffix
    is not a mesh format (README, manifest, images) are ignored; a missing
    folder or one with no mesh in any subfolder is a MeshError.
    """
    root = Path(directory) if directory is not None else resources.shapes_directory()
    if not root.is_dir():
        raise MeshError(f"shape directory {root}: no such directory")
    sets = {}
    folders = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")),
                     key=lambda p: (LIBRARY_SETS.index(p.name) if p.name in LIBRARY_SETS
                                    else len(LIBRARY_SETS), p.name))
    for folder in folders:
        meshes = sorted(p for p in folder.iterdir()
                        if p.is_file() and not p.name.startswith(".")
                        and p.suffix.lower() in MESH_SUFFIXES)
        if meshes:
            sets[folder.name] = meshes
    if not sets:
        raise MeshError(
            f"shape directory {root}: no subfolder holds a mesh "
            f"({', '.join(MESH_SUFFIXES)}); expected <dir>/<set>/<shape>.stl|.obj|.ply")
    return sets


def check_mesh_file(path, *, self_intersection: bool = True) -> trimesh.Trimesh:
    """Read and validate one shape file; MeshError naming file and defect."""
    mesh = read_mesh(path)
    validate_mesh(mesh, str(path))
    if self_intersection:
        count = self_intersections(mesh)
        if count:
            raise MeshError(f"shape file {path}: self-intersecting "
                            f"({count} pairs of facets cross each other)")
    return mesh


def validate_shape_sets(directory=None, *, self_intersection: bool = True
                        ) -> dict[str, list[Path]]:
    """`shape_sets` with every file read and validated.

    All bad files are reported in one MeshError, one 'file: defect' a line.
    """
    sets = shape_sets(directory)
    problems = []
    for paths in sets.values():
        for path in paths:
            try:
                check_mesh_file(path, self_intersection=self_intersection)
            except MeshError as exc:
                problems.append(str(exc))
    if problems:
        if len(problems) == 1:
            raise MeshError(problems[0])
        raise MeshError(f"{len(problems)} bad shape files:\n  " + "\n  ".join(problems))
    return sets


def load_bodies(directory=None, size: float = 1.0, density: float = 1600.0, *,
                sets=None) -> dict[str, list[Body]]:
    """Every shape of every set (or of the named `sets`) as a Body of size D."""
    available = shape_sets(directory)
    chosen = list(available) if sets is None else list(sets)
    unknown = [s for s in chosen if s not in available]
    if unknown:
        raise MeshError(f"shape sets {unknown} not found (available: {sorted(available)})")
    bodies = {}
    for name in chosen:
        bodies[name] = [body_from_mesh(check_mesh_file(p, self_intersection=False), size,
                                       density, name=p.stem, shape_set=name, source=str(p))
                        for p in available[name]]
    return bodies


# --------------------------------------------------------------------------
# self-intersection test

def _segment_hits(p0, p1, v0, v1, v2, tol=1e-9):
    """Vectorised segment/triangle crossing (Moller-Trumbore, strict)."""
    direction = p1 - p0
    e1, e2 = v1 - v0, v2 - v0
    h = np.cross(direction, e2)
    a = np.einsum("ij,ij->i", e1, h)
    scale = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) * np.linalg.norm(direction, axis=1)
    ok = np.abs(a) > 1e-12 * scale
    inv = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
    s = p0 - v0
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", direction, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return ok & (u > tol) & (v > tol) & (u + v < 1.0 - tol) & (t > tol) & (t < 1.0 - tol)


def self_intersections(mesh: trimesh.Trimesh, chunk: int = 200_000) -> int:
    """Number of facet pairs that cross each other (0 for an embedded mesh).

    Candidate pairs come from a k-d tree of facet centroids (bounding spheres
    that overlap); each pair is tested edge against triangle both ways, with
    the edges that end on a shared vertex left out (they touch, not cross).
    """
    vertices = np.asarray(mesh.vertices, dtype=float)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    tri = vertices[faces]
    centres = tri.mean(axis=1)
    radii = np.linalg.norm(tri - centres[:, None, :], axis=2).max(axis=1)
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2.0 * float(radii.max()) * (1.0 + 1e-9), output_type="ndarray")
    if len(pairs) == 0:
        return 0
    pairs = pairs[np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1)
                  <= (radii[pairs[:, 0]] + radii[pairs[:, 1]]) * (1.0 + 1e-9)]
    crossing = 0
    for start in range(0, len(pairs), chunk):
        block = pairs[start:start + chunk]
        hit = np.zeros(len(block), dtype=bool)
        for first, second in ((0, 1), (1, 0)):
            fa, fb = faces[block[:, first]], faces[block[:, second]]
            ta, tb = tri[block[:, first]], tri[block[:, second]]
            for k in range(3):
                a, b = fa[:, k], fa[:, (k + 1) % 3]
                free = ~((fb == a[:, None]).any(axis=1) | (fb == b[:, None]).any(axis=1))
                if not free.any():
                    continue
                idx = np.flatnonzero(free & ~hit)
                if len(idx) == 0:
                    continue
                hit[idx] |= _segment_hits(ta[idx, k], ta[idx, (k + 1) % 3],
                                          tb[idx, 0], tb[idx, 1], tb[idx, 2])
        crossing += int(hit.sum())
    return crossing


# --------------------------------------------------------------------------
# statistics

@dataclass(frozen=True)
class ShapeStatistics:
    facets: int
    volume: float            # in the file's units cubed
    b_over_a: float
    c_over_a: float
    convexity: float
    crease_index: float
    planar_fraction: float


def axis_ratios(mesh: trimesh.Trimesh) -> tuple[float, float]:
    """b/a, c/a of the equivalent ellipsoid (same volume, same second moments)."""
    props = trimesh.triangles.mass_properties(mesh.triangles, density=1.0)
    inertia = np.asarray(props["inertia"], dtype=float)
    moments = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    eigen = np.sort(np.linalg.eigvalsh(0.5 * (moments + moments.T)))[::-1]
    semi = np.sqrt(np.maximum(eigen, 0.0))
    return float(semi[1] / semi[0]), float(semi[2] / semi[0])


def convexity(mesh: trimesh.Trimesh) -> float:
    return float(mesh.volume / mesh.convex_hull.volume)


def crease_index(mesh: trimesh.Trimesh, angle_deg: float = CREASE_ANGLE_DEG) -> float:
    angles = np.asarray(mesh.face_adjacency_angles)
    edges = np.asarray(mesh.face_adjacency_edges)
    lengths = np.linalg.norm(mesh.vertices[edges[:, 0]] - mesh.vertices[edges[:, 1]], axis=1)
    sharp = angles > math.radians(angle_deg)
    return float(lengths[sharp].sum() / math.sqrt(mesh.area))


def planar_fraction(mesh: trimesh.Trimesh, radius: float = PLANAR_RADIUS,
                    angle_deg: float = PLANAR_ANGLE_DEG, share: float = PLANAR_SHARE) -> float:
    size = (6.0 * float(mesh.volume) / math.pi) ** (1.0 / 3.0)
    centres = np.asarray(mesh.triangles_center)
    normals = np.asarray(mesh.face_normals)
    areas = np.asarray(mesh.area_faces)
    pairs = cKDTree(centres).query_pairs(radius * size, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    close = np.einsum("ij,ij->i", normals[i], normals[j]) >= math.cos(math.radians(angle_deg))
    total = areas.copy()                   # each facet is its own neighbour
    np.add.at(total, i, areas[j])
    np.add.at(total, j, areas[i])
    aligned = areas.copy()
    np.add.at(aligned, i[close], areas[j[close]])
    np.add.at(aligned, j[close], areas[i[close]])
    planar = aligned >= share * total
    return float(areas[planar].sum() / areas.sum())


def shape_statistics(mesh: trimesh.Trimesh) -> ShapeStatistics:
    b, c = axis_ratios(mesh)
    return ShapeStatistics(
        facets=int(len(mesh.faces)), volume=float(mesh.volume), b_over_a=b, c_over_a=c,
        convexity=convexity(mesh), crease_index=crease_index(mesh),
        planar_fraction=planar_fraction(mesh))


def flow_directions(count: int = ASYMMETRY_DIRECTIONS) -> np.ndarray:
    from meteorot_ros.physics.drag import fibonacci_directions
    return fibonacci_directions(count)


def _mean_torque_ratios(body: Body, directions, shadowing: bool) -> dict[str, float]:
    """{interaction: mean |M| / (|F| D)} from one vectorised facet sum."""
    from meteorot_ros.physics.drag import INTERACTION_COLUMNS, tabulate
    if np.ndim(directions) == 0:
        directions = flow_directions(int(directions))
    directions = np.asarray(directions, dtype=float).reshape(-1, 3)
    rows = tabulate(body.at_unit_size(), directions, shadowing)
    out = {}
    for interaction, column in INTERACTION_COLUMNS.items():
        force = np.linalg.norm(rows[:, column:column + 3], axis=1)
        torque = np.linalg.norm(rows[:, column + 3:column + 6], axis=1)
        out[interaction] = float(np.mean(torque / force))
    return out


def asymmetry(body: Body, interaction: str, shadowing: bool = True,
              directions: int | np.ndarray = ASYMMETRY_DIRECTIONS) -> float:
    """Mean over flow directions of |M| / (|F| D), with the core's facet sum."""
    from meteorot_ros.physics.drag import check_interaction
    return _mean_torque_ratios(body, directions, shadowing)[check_interaction(interaction)]


def asymmetries(body: Body, directions: int | np.ndarray = ASYMMETRY_DIRECTIONS) -> dict:
    """The four asymmetries keyed like ASYMMETRY_KEYS (one vectorised facet sum
    per shadowing mode serves both interactions)."""
    out = {}
    for mode in ("shadowed", "unshadowed"):
        for interaction, value in _mean_torque_ratios(body, directions,
                                                      mode == "shadowed").items():
            out[f"{interaction}_{mode}"] = value
    return {key: out[key] for key in ASYMMETRY_KEYS}


# --------------------------------------------------------------------------
# the manifest

def file_sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _round(value: float, digits: int = 6) -> float:
    return float(f"{value:.{digits}g}")


def describe_shape(path, *, shape_set: str, directions: int = ASYMMETRY_DIRECTIONS,
                   root=None) -> dict:
    """The manifest record of one shape file (read back from disk)."""
    path = Path(path)
    mesh = check_mesh_file(path)
    stats = shape_statistics(mesh)
    body = body_from_mesh(mesh, 1.0, name=path.stem, shape_set=shape_set, source=str(path))
    asym = asymmetries(body, directions)
    windmill = {}
    for mode in ("shadowed", "unshadowed"):
        for interaction, value in windmill_asymmetries(body, mode == "shadowed").items():
            windmill[f"{interaction}_{mode}"] = value
    relative = path.relative_to(root).as_posix() if root is not None else path.name
    return {
        "name": path.stem,
        "set": shape_set,
        "file": relative,
        "facets": stats.facets,
        "volume_cm3": _round(stats.volume),
        "b_over_a": _round(stats.b_over_a, 4),
        "c_over_a": _round(stats.c_over_a, 4),
        "convexity": _round(stats.convexity, 4),
        "crease_index": _round(stats.crease_index, 4),
        "planar_fraction": _round(stats.planar_fraction, 4),
        "asymmetry": {k: _round(v, 4) for k, v in asym.items()},
        "windmill": {k: _round(windmill[k], 4) for k in ASYMMETRY_KEYS},
        "sha256": file_sha256(path),
    }


# declared character of each set: [min, max] of each statistic, checked by
# the tests and by `meteorot shapes check` against every shipped shape
SET_RANGES = {
    "fragments": {"convexity": [0.96, 1.0], "crease_index": [5.0, 10.0],
                  "planar_fraction": [0.4, 1.0]},
    "gravel": {"convexity": [0.955, 1.0], "crease_index": [0.3, 3.0],
               "planar_fraction": [0.0, 0.4]},
    "clay": {"convexity": [0.80, 0.945], "crease_index": [0.5, 10.0],
             "planar_fraction": [0.0, 0.3]},
}
COMMON_RANGES = {"facets": [3500, 35000], "b_over_a": [0.45, 0.95],
                 "c_over_a": [0.25, 0.85], "volume_cm3": [0.5, 17.0]}
ASYMMETRY_MIN = 0.01    # every shipped shape, every asymmetry (a sphere: ~1e-6)


def build_manifest(records, *, seed: int, directions: int, descriptions: dict) -> dict:
    sets = {}
    for name in dict.fromkeys(r["set"] for r in records):
        sets[name] = {"description": descriptions.get(name, ""),
                      "ranges": {**COMMON_RANGES, **SET_RANGES.get(name, {})},
                      "shapes": [r["name"] for r in records if r["set"] == name]}
    return {
        "format": 1,
        "generator": "meteorot_ros.shape_library.generator",
        "seed": int(seed),
        "units": "cm",
        "asymmetry": {"definition": "mean over flow directions of |M| / (|F| D)",
                      "directions": int(directions),
                      "direction_set": "Fibonacci sphere, body frame",
                      "minimum": ASYMMETRY_MIN},
        "windmill": {"definition": "RMS over the principal axes k of the mean axial torque "
                                   "/ I_k for flows perpendicular to axis k, in units of "
                                   "rho u^2 / (rho_m D^2) (shape_library/windmill.py)",
                     "azimuths": WINDMILL_AZIMUTHS},
        "standard_spin": {"definition": STANDARD_SPIN_DEFINITION},
        "statistics": {
            "b_over_a, c_over_a": "axis ratios of the equivalent (inertia) ellipsoid",
            "convexity": "volume / convex-hull volume",
            "crease_index": f"length of edges with dihedral > {CREASE_ANGLE_DEG:g} deg "
                            "/ sqrt(surface area)",
            "planar_fraction": f"area fraction of facets within {PLANAR_ANGLE_DEG:g} deg of "
                               f">= {PLANAR_SHARE:.0%} of their {PLANAR_RADIUS:g} D "
                               "neighbourhood",
        },
        "sets": sets,
        "shapes": list(records),
    }


@dataclass(frozen=True)
class ShapeRecord:
    name: str
    shape_set: str
    file: str
    facets: int
    volume_cm3: float
    b_over_a: float
    c_over_a: float
    convexity: float
    crease_index: float
    planar_fraction: float
    asymmetry: dict
    windmill: dict
    sha256: str               # of the file: the shape's content hash
    standard_spin: float | None = None   # [Hz] (standard_spin.py); library shapes only


@dataclass(frozen=True)
class Manifest:
    directory: Path
    seed: int
    directions: int
    sets: dict = field(default_factory=dict)      # name -> {"description", "ranges", "shapes"}
    shapes: tuple = ()                            # ShapeRecord, in file order

    def records(self, shape_set: str) -> list[ShapeRecord]:
        return [r for r in self.shapes if r.shape_set == shape_set]

    def path(self, record: ShapeRecord) -> Path:
        return self.directory / record.file


def read_manifest(directory=None) -> Manifest:
    root = Path(directory) if directory is not None else resources.shapes_directory()
    path = root / MANIFEST_NAME
    if not path.is_file():
        raise MeshError(f"shape directory {root}: no {MANIFEST_NAME}")
    try:
        data = json.loads(path.read_text())
        records = tuple(ShapeRecord(
            name=r["name"], shape_set=r["set"], file=r["file"], facets=int(r["facets"]),
            volume_cm3=float(r["volume_cm3"]), b_over_a=float(r["b_over_a"]),
            c_over_a=float(r["c_over_a"]), convexity=float(r["convexity"]),
            crease_index=float(r["crease_index"]), planar_fraction=float(r["planar_fraction"]),
            asymmetry={k: float(v) for k, v in r["asymmetry"].items()},
            windmill={k: float(v) for k, v in r["windmill"].items()},
            sha256=r["sha256"],
            standard_spin=(float(r["standard_spin"]) if "standard_spin" in r else None))
            for r in data["shapes"])
        return Manifest(directory=root, seed=int(data["seed"]),
                        directions=int(data["asymmetry"]["directions"]),
                        sets=dict(data["sets"]), shapes=records)
    except (KeyError, TypeError, ValueError) as exc:
        raise MeshError(f"manifest {path}: malformed ({exc!r})") from None


def range_violations(manifest: Manifest) -> list[str]:
    """Every statistic of every shape outside its set's declared range."""
    problems = []
    for record in manifest.shapes:
        ranges = manifest.sets[record.shape_set]["ranges"]
        for key, (lo, hi) in ranges.items():
            value = getattr(record, key)
            if not lo <= value <= hi:
                problems.append(f"{record.file}: {key} = {value} outside [{lo}, {hi}]")
        for key, value in record.asymmetry.items():
            if not value >= ASYMMETRY_MIN:
                problems.append(f"{record.file}: asymmetry {key} = {value} < {ASYMMETRY_MIN}")
    return problems


def manifest_mismatches(manifest: Manifest, *, recompute: bool = False,
                        directions: int | None = None) -> list[str]:
    """Differences between the manifest and the files on disk.

    Always: the listed files exist, their sha256 and facet count match, and no
    mesh on disk is missing from the manifest. With `recompute`, every
    statistic is recomputed from the file (slow: the asymmetries ray-cast).
    """
    problems = []
    listed = {r.file for r in manifest.shapes}
    for name, paths in shape_sets(manifest.directory).items():
        for p in paths:
            rel = p.relative_to(manifest.directory).as_posix()
            if rel not in listed:
                problems.append(f"{rel}: on disk but not in the manifest")
    for record in manifest.shapes:
        path = manifest.path(record)
        if not path.is_file():
            problems.append(f"{record.file}: in the manifest but missing")
            continue
        if file_sha256(path) != record.sha256:
            problems.append(f"{record.file}: sha256 differs from the manifest")
        if recompute:
            fresh = describe_shape(path, shape_set=record.shape_set,
                                   directions=directions or manifest.directions,
                                   root=manifest.directory)
            for key in ("facets", "volume_cm3", "b_over_a", "c_over_a", "convexity",
                        "crease_index", "planar_fraction"):
                if fresh[key] != getattr(record, key):
                    problems.append(f"{record.file}: {key} {fresh[key]} != manifest "
                                    f"{getattr(record, key)}")
            for measure in ("asymmetry", "windmill"):
                stored = getattr(record, measure)
                for key, value in fresh[measure].items():
                    if not math.isclose(value, stored[key], rel_tol=1e-3, abs_tol=1e-6):
                        problems.append(f"{record.file}: {measure} {key} {value} != manifest "
                                        f"{stored[key]}")
    return problems
