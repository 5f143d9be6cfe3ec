"""Deterministic synthetic meteoroid shapes: fragments, gravel and clay.

The reference study (Capek 2014) used 36 laser-scanned terrestrial rocks,
12 per set. We cannot scan rocks, so this module builds the closest
synthetic equivalent from a seed, with numpy Generators only (no global
state), so the same seed reproduces every file byte for byte:

fragments  a block cut by successive random planes (a convex polytope with
           planar faces and sharp edges), refined by longest-edge bisection
           so that every facet stays on its face plane, a few with
           conchoidal "chip" scars (spherical scoops: non-convex), then a
           fine roughness displaced along the vertex normals.
gravel     a worn pebble as a 0.5 mm laser scan sees it: a rounded core (the
           p-norm gauge of random half-spaces: a polytope with every edge
           rounded off) with a low-frequency radial perturbation, 3-6
           abraded flat spots (plane cuts: exactly planar patches with a
           rim), grain-scale bumps and 2-4 shallow conchoidal chips;
           convexity above 0.955.
clay       a lumpy block (gauge with a large p) with multi-scale radial
           noise, Gaussian pits and narrow open cracks (radial grooves).

Gravel and clay are radial-function surfaces r(u) > 0 on a geodesic sphere:
each triangle projects centrally onto its own spherical triangle, and those
tile the sphere, so the surface is closed and free of self-intersections by
construction. Fragments start from a convex polytope, which is embedded, and
the chip scoops move vertices along rays from a centre outside the body
onto a sphere lying inside it. The final linear map (principal axes and
target axis ratios) has a positive determinant, so it keeps all of that.
`meteorot_ros.shape_library.sets.self_intersections` checks every output anyway.

Coordinates are written in centimetres (volumes 0.5-17 cm^3 like the scans);
`body.load_body` rescales every shape to its equal-volume diameter D anyway.
The deterministic mesh operations (geodesic sphere, hull, bisection, PLY)
are in `meteorot_ros.shape_library.meshes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import HalfspaceIntersection

from meteorot_ros.physics.body import orient_axes

from . import sets as _shapes
from .meshes import bisect_to, convex_mesh, geodesic_sphere, ply_bytes, unit, vertex_normals

SET_NAMES = _shapes.LIBRARY_SETS  # fragments, gravel, clay
SHAPES_PER_SET = 12
DEFAULT_SEED = 2014
GENERATOR_VERSION = 2
GRAVEL_FREQUENCY = 18          # geodesic sphere: 20 f^2 facets (6,480)
CLAY_FREQUENCY = 20            # 8,000 facets
IRREGULARITY_MAX = 3.0
# The library's overall irregularity, the one number calibrated on the paper
# (on its M2002-050 diffuse row only; docs/reference/shape_library.md). Two knobs:
# LIBRARY_IRREGULARITY scales every departure from the rounded core (fragment
# cut depths, chips and roughness; gravel core spread, flat spots, bumps and
# chips; clay core spread, bumps, pits and cracks), and WINDMILL_LEVEL scales
# the windmill asymmetry the library's candidates are chosen at (library.py).
# Measured: doubling the irregularity raises the library's mean log W by only
# 0.07, so the level of W, which sets the spin rates, is WINDMILL_LEVEL's.
LIBRARY_IRREGULARITY = 1.0
WINDMILL_LEVEL = 1.0
IRREGULARITY_CALIBRATION = (
    "M2002-050 diffuse, release in true anomaly, 120 meteoroids per size (seed 20140101): "
    "median f / paper 0.73 +- 0.08 (1 mm), 1.00 +- 0.10 (1 cm), 0.99 +- 0.07 (10 cm); "
    "error-weighted geometric mean 0.925 +- 0.046, within 1.7 sigma of 1, so the design "
    "values (irregularity 1, windmill level 1) are kept")
VOLUME_RANGE_CM3 = (0.5, 17.0)
B_OVER_A_RANGE = (0.5, 0.9)
C_OVER_A_RANGE = (0.3, 0.8)
_SET_INDEX = {name: k for k, name in enumerate(SET_NAMES)}
_MAX_ATTEMPTS = 20

# how each set is made, for the manifest and the README
SET_DESCRIPTIONS = {
    "fragments": (
        "A random block cut by 7-14 successive random planes (each at 1 - "
        "irregularity x U(0.15, 0.55) of the current support distance; convex "
        "polytope from scipy HalfspaceIntersection + ConvexHull), refined by "
        "longest-edge bisection to ~5,000-7,000 facets that stay on their "
        "face planes; 4 of 12 carry 1-2 conchoidal chip scars (spherical "
        "scoops, non-convex); a fine roughness (~0.1 % of the size) along "
        "the vertex normals keeps the faces nearly coplanar and the edges "
        "sharp."),
    "gravel": (
        "A worn pebble: the p-norm (p = 2.5-4.5) gauge of 6-12 random "
        "half-spaces at distances 1 - irregularity x U(0, 0.35) (a polytope "
        "with all edges rounded off), times a low-frequency radial perturbation "
        "of ~3 %; 3-6 abraded flat spots (caps cut off at 5-12 % of the "
        "support distance: planar patches with a rim), grain-scale bumps "
        "(three octaves, ~1 %) and 2-4 shallow spherical-cap chips (3-6 % "
        "deep); on a geodesic sphere of 6,480 facets; convexity above 0.955."),
    "clay": (
        "A lumpy block (gauge of 6-10 half-spaces at distances 1 - "
        "irregularity x U(0, 0.3), p = 5-9) with multi-scale radial noise "
        "(five octaves), 4-8 Gaussian pits (holes) and 1-2 narrow open cracks "
        "(radial grooves along great-circle arcs), sampled on a geodesic "
        "sphere of 8,000 facets; clearly non-convex."),
}


@dataclass(frozen=True)
class GeneratedShape:
    """One generated mesh (centimetres), before it is written."""

    shape_set: str
    name: str
    vertices: np.ndarray  # (V, 3) float
    faces: np.ndarray     # (F, 3) int, outward

    def trimesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)


# --------------------------------------------------------------------------
# building blocks

def _random_directions(rng, count):
    return unit(rng.standard_normal((count, 3)))


class _Waves:
    """A random smooth field: sum of plane waves with random directions and
    phases, unit variance, evaluated at points (on the unit sphere, or in
    space)."""

    def __init__(self, rng, frequency, count=24):
        self.wavevectors = _random_directions(rng, count) * frequency
        self.phases = rng.uniform(0.0, 2.0 * np.pi, count)
        self.scale = math.sqrt(2.0 / count)

    def __call__(self, points):
        return self.scale * np.cos(points @ self.wavevectors.T + self.phases).sum(axis=1)


def _fractal(rng, points, base_frequency, octaves, exponent):
    """Multi-scale noise: octaves of doubling frequency, amplitude ~ f^-exponent."""
    total = np.zeros(len(points))
    for octave in range(octaves):
        factor = 2.0 ** octave
        total += factor ** (-exponent) * _Waves(rng, base_frequency * factor)(points)
    return total


def _spanning_normals(rng, count, directions):
    """Random unit normals whose half-spaces bound the origin on every side."""
    while True:
        normals = _random_directions(rng, count)
        if np.min(np.max(directions @ normals.T, axis=1)) > 0.3:
            return normals


def _gauge_radius(directions, normals, distances, power):
    """Radial function of {x: (sum max(0, n.x / d)^p)^(1/p) <= 1}.

    The gauge is convex and positively homogeneous, so the body is convex and
    r(u) = 1 / gauge(u); the larger p, the sharper the rounded edges.
    """
    support = np.maximum(directions @ normals.T / distances, 0.0)
    peak = support.max(axis=1, keepdims=True)
    gauge = peak[:, 0] * ((support / peak) ** power).sum(axis=1) ** (1.0 / power)
    return 1.0 / gauge


def _second_moments(vertices, faces):
    """Volume, centroid and central second-moment tensor of a closed mesh."""
    props = trimesh.triangles.mass_properties(vertices[faces], density=1.0)
    inertia = np.asarray(props["inertia"], dtype=float)
    moments = 0.5 * np.trace(inertia) * np.eye(3) - inertia
    return float(props["volume"]), np.asarray(props["center_mass"], dtype=float), moments


def _fit_to_target(vertices, faces, b_over_a, c_over_a, volume_cm3):
    """Move to the centroid and principal axes, then scale each axis so that
    the equivalent (inertia) ellipsoid has exactly the target axis ratios, and
    the whole to the target volume. The map has a positive determinant."""
    volume, centre, moments = _second_moments(vertices, faces)
    eigenvalues, axes = np.linalg.eigh(0.5 * (moments + moments.T))
    order = np.argsort(eigenvalues)[::-1]  # x: largest second moment (long axis)
    eigenvalues, axes = eigenvalues[order], orient_axes(axes[:, order])
    semi = np.sqrt(eigenvalues)
    target = np.array([1.0, b_over_a, c_over_a])
    local = (vertices - centre) @ axes
    local = local * (target / semi)
    scaled_volume = volume * float(np.prod(target / semi))
    local *= (volume_cm3 / scaled_volume) ** (1.0 / 3.0)
    return local


# --------------------------------------------------------------------------
# gravel and clay: radial functions on a geodesic sphere

_SPHERES: dict[int, tuple] = {}


def _sphere(frequency):
    if frequency not in _SPHERES:
        _SPHERES[frequency] = geodesic_sphere(frequency)
    return _SPHERES[frequency]


def _gravel_radius(rng, directions, irregularity):
    """A worn pebble as a 0.5 mm scan sees it: a rounded convex core, abraded
    flat spots (plane cuts: exactly planar patches with a rim), grain-scale
    bumps and a few conchoidal chips (shallow spherical-cap scoops)."""
    normals = _spanning_normals(rng, int(rng.integers(6, 13)), directions)
    distances = np.maximum(0.3, 1.0 - irregularity * rng.uniform(0.0, 0.35, len(normals)))
    radius = _gauge_radius(directions, normals, distances, rng.uniform(2.5, 4.5))
    wobble = _fractal(rng, directions, rng.uniform(1.5, 2.5), 2, 1.5)
    radius = radius * np.exp(rng.uniform(0.02, 0.035) * wobble)
    # flat spots: cut a cap off along random normals (the body stays convex)
    for normal in _random_directions(rng, int(rng.integers(3, 7))):
        cosine = directions @ normal
        support = float(np.max(radius * cosine))
        depth = irregularity * rng.uniform(0.05, 0.12)
        plane = support * (1.0 - depth)
        cut = np.where(cosine > 1e-9, plane / np.maximum(cosine, 1e-9), np.inf)
        radius = np.minimum(radius, cut)
    # grain-scale bumps (a few % of the size, three octaves)
    bumps = _fractal(rng, directions, rng.uniform(6.0, 9.0), 3, 1.0)
    radius = radius * np.exp(irregularity * rng.uniform(0.008, 0.014) * bumps)
    # chips: spherical-cap scoops, deepest at their centre
    for centre in _random_directions(rng, int(rng.integers(2, 5))):
        width = rng.uniform(0.2, 0.35)
        depth = irregularity * rng.uniform(0.03, 0.06)
        angle = np.arccos(np.clip(directions @ centre, -1.0, 1.0))
        cap = np.sqrt(np.clip(1.0 - (angle / width) ** 2, 0.0, 1.0))
        radius = radius * (1.0 - depth * cap)
    return radius


def _arc_distance(directions, start, tangent, length):
    """Angular distance from each direction to a great-circle arc, and the
    position along it in [0, 1] (clipped)."""
    normal = unit(np.cross(start, tangent))
    tangent = np.cross(normal, start)
    out_of_plane = np.arcsin(np.clip(directions @ normal, -1.0, 1.0))
    angle = np.arctan2(directions @ tangent, directions @ start)
    along = np.clip(angle / length, 0.0, 1.0)
    ends = np.cos(along * length)[:, None] * start + np.sin(along * length)[:, None] * tangent
    distance = np.arccos(np.clip(np.sum(directions * ends, axis=1), -1.0, 1.0))
    inside = (angle >= 0.0) & (angle <= length)
    distance = np.where(inside, np.abs(out_of_plane), distance)
    return distance, angle / length


def _clay_radius(rng, directions, irregularity):
    normals = _spanning_normals(rng, int(rng.integers(6, 11)), directions)
    distances = np.maximum(0.3, 1.0 - irregularity * rng.uniform(0.0, 0.3, len(normals)))
    radius = _gauge_radius(directions, normals, distances, rng.uniform(5.0, 9.0))
    # multi-scale bumps: five octaves from lumps to grains
    bumps = _fractal(rng, directions, rng.uniform(2.0, 3.0), 5, 1.0)
    radius = radius * np.exp(irregularity * rng.uniform(0.06, 0.08) * bumps)
    # pits: Gaussian depressions
    for centre in _random_directions(rng, int(rng.integers(4, 9))):
        width = rng.uniform(0.10, 0.22)
        depth = min(0.6, irregularity * rng.uniform(0.08, 0.18))
        angle = np.arccos(np.clip(directions @ centre, -1.0, 1.0))
        radius = radius * (1.0 - depth * np.exp(-0.5 * (angle / width) ** 2))
    # open cracks: narrow grooves along great-circle arcs, deepest mid-way
    for _ in range(int(rng.integers(1, 3))):
        start = _random_directions(rng, 1)[0]
        tangent = unit(np.cross(start, _random_directions(rng, 1)[0]))
        length = rng.uniform(0.8, 1.6)
        distance, along = _arc_distance(directions, start, tangent, length)
        profile = np.sin(np.pi * np.clip(along, 0.0, 1.0)) ** 0.5
        width = rng.uniform(0.045, 0.065)
        depth = min(0.6, irregularity * rng.uniform(0.18, 0.30))
        radius = radius * (1.0 - depth * profile * np.exp(-0.5 * (distance / width) ** 2))
    return radius


# --------------------------------------------------------------------------
# fragments: plane cuts of a block, refined without leaving the faces

def _cut_block(rng, irregularity):
    """Vertices of a block cut by successive random planes."""
    half = np.array([1.0, rng.uniform(0.7, 1.0), rng.uniform(0.5, 0.9)])
    normals = [np.array(v, dtype=float) for v in np.vstack([np.eye(3), -np.eye(3)])]
    offsets = [half[k % 3] for k in range(6)]
    points = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                       for sz in (-1, 1)]) * half
    for _ in range(int(rng.integers(7, 15))):
        normal = _random_directions(rng, 1)[0]
        support = float(np.max(points @ normal))
        normals.append(normal)
        offsets.append(max(0.2, 1.0 - irregularity * rng.uniform(0.15, 0.55)) * support)
        halfspaces = np.hstack([np.array(normals), -np.array(offsets)[:, None]])
        points = HalfspaceIntersection(halfspaces, np.zeros(3)).intersections
        points = _merge_close(points, 0.03)
    return points


def _merge_close(points, tolerance):
    """Greedy merge of points closer than `tolerance` (keeps the first)."""
    kept = []
    for p in points:
        if all(np.linalg.norm(p - q) >= tolerance for q in kept):
            kept.append(p)
    return np.array(kept)


def _chip(rng, vertices, faces, irregularity):
    """Carve a conchoidal scar: push the vertices inside a sphere whose centre
    lies outside the body along rays from that centre onto the sphere.

    Refused (returns None) unless every moved vertex faces the centre, so the
    rays run inward and the scoop stays inside the body (no overlap)."""
    size = float(np.ptp(vertices, axis=0).max())
    direction = _random_directions(rng, 1)[0]
    radius = rng.uniform(0.35, 0.7) * size
    depth = irregularity * rng.uniform(0.06, 0.12) * size
    support = float(np.max(vertices @ direction))
    centre = direction * (support + radius - depth)
    offset = vertices - centre
    distance = np.linalg.norm(offset, axis=1)
    inside = distance < radius
    if inside.sum() < 30:
        return None
    normals = vertex_normals(vertices, faces)
    if np.any(np.einsum("ij,ij->i", normals[inside], offset[inside])
              > -0.2 * distance[inside]):
        return None
    moved = vertices.copy()
    moved[inside] = centre + offset[inside] * (radius / distance[inside])[:, None]
    return moved


def _fragment_mesh(rng, index, irregularity):
    points = _cut_block(rng, irregularity)
    vertices, faces = convex_mesh(points)
    target = 2 * int(rng.integers(2500, 3500))
    vertices, faces = bisect_to(vertices, faces, target)
    chips = 0 if index % 3 else int(rng.integers(1, 3))  # 4 of 12 are chips
    made = 0
    for _ in range(500):
        if made == chips:
            break
        carved = _chip(rng, vertices, faces, irregularity)
        if carved is not None:
            vertices = carved
            made += 1
    if made < chips:
        return None  # no admissible scar: the caller tries its next attempt
    return vertices, faces


def _roughen(rng, vertices, faces, amplitude, wavelength):
    """Fine roughness along the vertex normals (two octaves)."""
    size = float(np.ptp(vertices, axis=0).max())
    normals = vertex_normals(vertices, faces)
    points = vertices / size
    field = (_Waves(rng, 2 * np.pi / wavelength)(points)
             + 0.5 * _Waves(rng, np.pi / wavelength)(points))
    return vertices + (amplitude * size * field)[:, None] * normals


# --------------------------------------------------------------------------
# the library

def _targets(rng):
    """Per set: 12 (b/a, c/a) pairs, each ratio stratified over its range and
    paired at random (with c/a < b/a - 0.03), and log-uniform volumes."""
    n = SHAPES_PER_SET
    b_lo, b_hi = B_OVER_A_RANGE
    c_lo, c_hi = C_OVER_A_RANGE
    b = b_lo + (b_hi - b_lo) * (np.arange(n) + rng.uniform(0.0, 1.0, n)) / n
    c = c_lo + (c_hi - c_lo) * (np.arange(n) + rng.uniform(0.0, 1.0, n)) / n
    for _ in range(10_000):
        order = rng.permutation(n)
        if np.all(c[order] < b - 0.03):
            break
    else:  # the sorted pairing always satisfies it
        order = np.arange(n)
    volume = np.exp(rng.uniform(np.log(0.55), np.log(16.5), n))  # inside 0.5-17
    return b, c[order], volume


def check_irregularity(irregularity) -> float:
    if not (isinstance(irregularity, (int, float, np.floating))
            and not isinstance(irregularity, bool)
            and math.isfinite(irregularity) and 0.0 < irregularity <= IRREGULARITY_MAX):
        raise ValueError(f"irregularity must be in (0, {IRREGULARITY_MAX:g}], got {irregularity!r}")
    return float(irregularity)


def generate_shape(shape_set: str, index: int, seed: int = DEFAULT_SEED,
                   irregularity: float = LIBRARY_IRREGULARITY,
                   candidate: int = 0) -> GeneratedShape:
    """Candidate `candidate` of shape `index` (0-11) of `shape_set`, from its own
    seed sequence, with every departure from the rounded core scaled by
    `irregularity`. (Which candidate the library keeps: `library.plan`.)"""
    irregularity = check_irregularity(irregularity)
    if not (isinstance(candidate, (int, np.integer)) and candidate >= 0):
        raise ValueError(f"candidate must be a non-negative integer, got {candidate!r}")
    if shape_set not in _SET_INDEX:
        raise ValueError(f"unknown shape set {shape_set!r} (expected one of {SET_NAMES})")
    if not 0 <= index < SHAPES_PER_SET:
        raise ValueError(f"shape index must be in 0..{SHAPES_PER_SET - 1}, got {index}")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    b, c, volume = _targets(np.random.default_rng([seed, _SET_INDEX[shape_set], 1000]))
    for attempt in range(_MAX_ATTEMPTS):
        rng = np.random.default_rng([seed, _SET_INDEX[shape_set], index, candidate, attempt])
        if shape_set == "fragments":
            fragment = _fragment_mesh(rng, index, irregularity)
            if fragment is None:
                continue
            vertices, faces = fragment
        else:
            frequency = GRAVEL_FREQUENCY if shape_set == "gravel" else CLAY_FREQUENCY
            directions, faces = _sphere(frequency)
            radius = (_gravel_radius if shape_set == "gravel" else _clay_radius)(
                rng, directions, irregularity)
            vertices = directions * radius[:, None]
        vertices = _fit_to_target(vertices, faces, b[index], c[index], volume[index])
        if shape_set == "fragments":
            vertices = _roughen(rng, vertices, faces, 0.0006 * irregularity, 0.06)
        # what will be stored: float32 coordinates
        vertices = vertices.astype(np.float32).astype(float)
        mesh = trimesh.Trimesh(vertices, faces, process=False)
        if (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
                and np.all(mesh.area_faces > 0) and _shapes.self_intersections(mesh) == 0):
            return GeneratedShape(shape_set, f"{shape_set}_{index + 1:02d}", vertices, faces)
    raise RuntimeError(f"{shape_set} shape {index}: no valid mesh in {_MAX_ATTEMPTS} attempts")


def shape_comment(shape: GeneratedShape, seed: int, irregularity: float,
                  candidate: int) -> str:
    """The comment line of a library PLY file (part of its bytes)."""
    return (f"meteorot synthetic {shape.shape_set} shape {shape.name} "
            f"(generator {GENERATOR_VERSION}, seed {seed}, irregularity "
            f"{irregularity:g}, candidate {candidate}, units cm)")
