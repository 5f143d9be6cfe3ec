"""Gas-surface interaction in free-molecular flow (physics spec section 5).

Facet laws, per unit rho_gas u^2, for a unit flow direction e in the body
frame and a facet of outward normal n, area dS and centroid r:

    specular:  df = -2 (n.e)^2 n dS
    diffuse:   df = -(n.e) (e - (2/3) n) dS

summed over the facets that face the flow (n.e < 0) and, with
self-shadowing, whose upstream ray (from the centroid towards -e) leaves the
body without hitting it again. Torque M = sum r x df about the centre of mass.

Because rho u^2 factors out, force and torque depend on the attitude only
through e in the body frame. `DirectionTable` tabulates both interactions'
coefficients on a nearly equi-angular cube map of body-frame directions
(per unit size: force scales as D^2, torque as D^3), and interpolates them
bicubically by a compiled kernel (`table_lookup`) inlined into the integrator.

A table is a function of everything that builds it: the mesh (its content
hash), shadowing, resolution, and the code that computes it
(`table_digest.table_build_digest`: the syntax of the building functions,
their constants and body.py, without comments, docstrings or error
messages). It does not depend on the size D of the body it is asked for: it
is always built from the same body at D = 1 m (`Body.at_unit_size`, scaled
from the unit-size vertices that every size is scaled from), so one table
serves every size, bit for bit. All of these are in its file name
(`table_file_name`), so a table found on disk -- shipped with the package
(tables/, `meteorot tables build`) or cached by an earlier run -- is always the
one a fresh build would give, bit for bit.
"""

from __future__ import annotations

import math
import os
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from . import fixed_order
from .body import Body
from .errors import PhysicsInputError
from .table_digest import table_build_digest, table_name_digest  # noqa: F401 (re-export)

INTERACTIONS = ("specular", "diffuse")
# the layout and meaning of a table file's values (the Pade-mapped cube map,
# built at D = 1 m); in its file name and in a campaign's fingerprint
TABLE_VERSION = 5
DEFAULT_TABLE_RESOLUTION = 24     # cells per cube-face edge
RAY_BATCH = 400_000               # rays per embree call while tabulating
SHADOW_RAY_OFFSET = 1e-5          # ray start offset off the facet, in units of D
# column blocks of a table row: specular force, torque, diffuse force, torque
INTERACTION_COLUMNS = {"specular": 0, "diffuse": 6}

_intersectors: "weakref.WeakKeyDictionary[Body, object]" = weakref.WeakKeyDictionary()


def check_interaction(interaction: str) -> str:
    if interaction not in INTERACTIONS:
        raise PhysicsInputError(f"unknown interaction {interaction!r} "
                                f"(choose from {', '.join(INTERACTIONS)})")
    return interaction


def _unit(direction) -> np.ndarray:
    d = np.asarray(direction, dtype=float).reshape(3)
    norm = fixed_order.norm(d)
    if not (math.isfinite(norm) and norm > 0.0):
        raise PhysicsInputError(f"flow direction must be a finite non-zero 3-vector, got "
                                f"{direction!r}")
    return d / norm


def _intersector(body: Body):
    ray = _intersectors.get(body)
    if ray is None:
        ray = body.trimesh().ray
        _intersectors[body] = ray
    return ray


def _shadowed_rays(body: Body, facets: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """True where the upstream ray of facet facets[i] against directions[i] hits the body.

    Rays start slightly off the facet, along its normal and upstream: embree
    works in single precision, and a ray starting exactly on the surface at a
    grazing angle would otherwise "hit" its own facet or a neighbour.
    """
    if len(facets) == 0:
        return np.zeros(0, dtype=bool)
    upstream = -np.asarray(directions, dtype=float)
    offset = SHADOW_RAY_OFFSET * body.size
    origins = body.centroids[facets] + offset * (body.normals[facets] + upstream)
    return np.asarray(_intersector(body).intersects_any(origins, upstream), dtype=bool)


def lit_facets(body: Body, direction, shadowing: bool = True) -> np.ndarray:
    """Boolean mask of the facets that receive gas from body-frame direction e."""
    return _lit_masks(body, _unit(direction)[None, :], shadowing)[:, 0]


def facet_sum(body: Body, direction, interaction: str, shadowing: bool = True):
    """Direct facet sum: (force, torque) per unit rho u^2, body frame, SI at the body's D."""
    column = INTERACTION_COLUMNS[check_interaction(interaction)]
    row = tabulate(body, _unit(direction)[None, :], shadowing)[0]
    size = body.size
    return row[column:column + 3] * size ** 2, row[column + 3:column + 6] * size ** 3


# -- cube map -------------------------------------------------------------
# face k: major axis AXES[k][0] with sign SIGNS[k]; (a, b) along AXES[k][1:]
_FACE_AXES = np.array([[0, 1, 2], [0, 1, 2], [1, 2, 0], [1, 2, 0], [2, 0, 1], [2, 0, 1]])
_FACE_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


# The grid coordinate of a face is g = (n/2) (1 + phi(t)) for t = (minor
# component / major component) in [-1, 1], where phi is the [3/2] Pade
# approximant of (4/pi) atan(t), rescaled so that phi(1) = 1:
#     phi(t) = (24/19) t (15 + 4 t^2) / (15 + 9 t^2)
# phi is odd and strictly increasing (phi' > 0 everywhere) and stays within
# 0.8 % of (4/pi) atan(t), so cells subtend nearly equal angles (as on an
# equi-angular cube map) while the lookup costs two divisions, not two atans.
PADE_SCALE = 24.0 / 19.0


def grid_coordinate(t):
    """phi(t) on [-1, 1] for |t| <= 1 (numpy or float); the lookup's map.

    `table_lookup` evaluates the same formula inline with t^2 formed first; the
    two differ in the last bit, and the tables on disk were built with this one.
    """
    t = np.asarray(t, dtype=float)
    return PADE_SCALE * t * (15.0 + 4.0 * t * t) / (15.0 + 9.0 * t * t)


def grid_tangent(s):
    """The inverse of `grid_coordinate`: t with phi(t) = s (Newton, to 1 ulp)."""
    s = np.asarray(s, dtype=float)
    t = np.tan(s * math.pi / 4.0)                      # within 1 % of the root
    for _ in range(50):
        t2 = t * t
        step = ((grid_coordinate(t) - s) * (15.0 + 9.0 * t2) ** 2
                / (PADE_SCALE * (225.0 + 45.0 * t2 + 36.0 * t2 * t2)))
        t = t - step
        if np.all(np.abs(step) <= 1e-16 * np.maximum(1.0, np.abs(t))):
            break
    return t


def cube_map_directions(resolution: int) -> np.ndarray:
    """Unit node directions, shape (6, n+3, n+3, 3).

    Each face has n cells between grid coordinates -1 and +1 (nearly equal
    angles, see `grid_coordinate`), plus one ring of nodes beyond its edges
    so that the bicubic stencil never leaves the face.
    """
    n = int(resolution)
    t = grid_tangent(-1.0 + (2.0 / n) * (np.arange(n + 3) - 1.0))
    a, b = np.meshgrid(t, t, indexing="ij")
    out = np.empty((6, n + 3, n + 3, 3))
    for face in range(6):
        k, i, j = _FACE_AXES[face]
        out[face, :, :, k] = _FACE_SIGNS[face]
        out[face, :, :, i] = a
        out[face, :, :, j] = b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


@njit(cache=True, inline="always", error_model="numpy")
def _catmull_rom(t):
    """The four Catmull-Rom weights at t in [0, 1] (a tuple: no allocation)."""
    t2 = t * t
    t3 = t2 * t
    return (0.5 * (-t3 + 2.0 * t2 - t), 0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
            0.5 * (-3.0 * t3 + 4.0 * t2 + t), 0.5 * (t3 - t2))


@njit(cache=True, inline="always", error_model="numpy")
def table_lookup(table, d0, d1, d2, column):
    """Bicubic (Catmull-Rom) cube-map lookup: (Fx, Fy, Fz, Mx, My, Mz).

    Per unit rho u^2 at D = 1 m, for the body-frame flow direction d (unit
    length not required). `table` has shape (6, n+3, n+3, C) with one padding
    ring per face; columns column..column+5 are read. The interpolant is C1
    inside each face, so the integrator's error control is not disturbed by
    kinks at every cell edge. Inlined into the integrator's right-hand side.
    """
    n = table.shape[1] - 3
    a0 = abs(d0)
    a1 = abs(d1)
    a2 = abs(d2)
    if a0 >= a1 and a0 >= a2:
        face = 0 if d0 > 0.0 else 1
        major, ca, cb = a0, d1, d2
    elif a1 >= a2:
        face = 2 if d1 > 0.0 else 3
        major, ca, cb = a1, d2, d0
    else:
        face = 4 if d2 > 0.0 else 5
        major, ca, cb = a2, d0, d1
    inverse = 1.0 / major
    ta = ca * inverse
    tb = cb * inverse
    ta2 = ta * ta
    tb2 = tb * tb
    half = 0.5 * n
    ga = half * (1.0 + PADE_SCALE * ta * (15.0 + 4.0 * ta2) / (15.0 + 9.0 * ta2))
    gb = half * (1.0 + PADE_SCALE * tb * (15.0 + 4.0 * tb2) / (15.0 + 9.0 * tb2))
    ia = min(max(int(ga), 0), n - 1)
    ib = min(max(int(gb), 0), n - 1)
    wa = _catmull_rom(ga - ia)
    wb = _catmull_rom(gb - ib)
    c0 = c1 = c2 = c3 = c4 = c5 = 0.0
    for p in range(4):
        r0 = r1 = r2 = r3 = r4 = r5 = 0.0
        for q in range(4):
            w = wb[q]
            k = column
            r0 += w * table[face, ia + p, ib + q, k]
            r1 += w * table[face, ia + p, ib + q, k + 1]
            r2 += w * table[face, ia + p, ib + q, k + 2]
            r3 += w * table[face, ia + p, ib + q, k + 3]
            r4 += w * table[face, ia + p, ib + q, k + 4]
            r5 += w * table[face, ia + p, ib + q, k + 5]
        w = wa[p]
        c0 += w * r0
        c1 += w * r1
        c2 += w * r2
        c3 += w * r3
        c4 += w * r4
        c5 += w * r5
    return c0, c1, c2, c3, c4, c5


@njit(cache=True, error_model="numpy")
def table_coefficients(table, d0, d1, d2, column, out):
    """`table_lookup` into out[0:6] (force, torque), for callers outside the kernel."""
    c = table_lookup(table, d0, d1, d2, column)
    for k in range(6):
        out[k] = c[k]


def default_cache_directory() -> Path:
    root = os.environ.get("METEOROT_CACHE")
    if root:
        return Path(root)
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "meteorot_ros"


def _unit_facets(body: Body):
    s = body.size
    return body.normals, body.areas / (s * s), body.centroids / s


def _lit_masks(body: Body, directions: np.ndarray, shadowing: bool) -> np.ndarray:
    """(F, K) boolean: facet f receives gas from direction k."""
    masks = fixed_order.matmul(body.normals, directions.T) < 0.0
    if shadowing:
        facet_idx, dir_idx = np.nonzero(masks)
        hit = _shadowed_rays(body, facet_idx, directions[dir_idx])
        masks[facet_idx[hit], dir_idx[hit]] = False
    return masks


def tabulate(body: Body, directions: np.ndarray, shadowing: bool) -> np.ndarray:
    """Direct facet sums of the unit-size body for many directions: (N, 12).

    Vectorised over directions: with c = n.e and w = lit * c * dS,
    specular F = -2 N^T (c w), M = -2 (r x n)^T (c w);
    diffuse F = -(sum w) e + (2/3) N^T w, M = -(R^T w) x e + (2/3) (r x n)^T w.
    """
    normals, areas, centroids = _unit_facets(body)
    moment_arms = np.cross(centroids, normals)
    directions = np.asarray(directions, dtype=float).reshape(-1, 3)
    out = np.empty((len(directions), 12))
    batch = max(1, RAY_BATCH // max(1, body.facet_count // 2))
    for start in range(0, len(directions), batch):
        d = directions[start:start + batch]
        lit = _lit_masks(body, d, shadowing)
        cos = fixed_order.matmul(normals, d.T)                 # (F, K)
        w = np.where(lit, cos, 0.0) * areas[:, None]
        cw = cos * w
        sl = slice(start, start + len(d))
        # fixed-order sums, not BLAS: a table must not depend on the CPU
        out[sl, 0:3] = -2.0 * fixed_order.weighted_sums(normals, cw).T
        out[sl, 3:6] = -2.0 * fixed_order.weighted_sums(moment_arms, cw).T
        out[sl, 6:9] = (-np.add.reduce(w, axis=0)[:, None] * d
                        + (2.0 / 3.0) * fixed_order.weighted_sums(normals, w).T)
        out[sl, 9:12] = (-np.cross(fixed_order.weighted_sums(centroids, w).T, d)
                         + (2.0 / 3.0) * fixed_order.weighted_sums(moment_arms, w).T)
    return out


# -- table files --------------------------------------------------------------

def table_file_name(content_hash: str, shadowing: bool,
                    resolution: int = DEFAULT_TABLE_RESOLUTION) -> str:
    """The file name of a table: mesh hash, resolution, shadowing, version, and
    the digest of the code that computes it (`table_digest.table_name_digest`)."""
    return (f"{content_hash[:40]}_n{int(resolution)}_"
            f"{'shadow' if shadowing else 'noshadow'}_v{TABLE_VERSION}_"
            f"{table_name_digest()}.npy")


def _load_table(path: Path, resolution: int):
    """The values in `path`, or None if it is missing, unreadable or of the wrong shape."""
    if not path.is_file():
        return None
    try:
        values = np.load(path, allow_pickle=False)
    except (OSError, ValueError):
        return None                            # corrupt cache entry: rebuild it
    if values.shape != (6, resolution + 3, resolution + 3, 12) or values.dtype != np.float64:
        return None
    return np.ascontiguousarray(values)


def save_table(values: np.ndarray, path: Path) -> Path:
    """Write a table atomically (concurrent workers never see half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.save(handle, values, allow_pickle=False)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


@dataclass(frozen=True, eq=False)
class DirectionTable:
    """Force and torque coefficients of one shape over body-frame flow directions."""

    content_hash: str
    shadowing: bool
    resolution: int
    values: np.ndarray          # (6, n+3, n+3, 12), unit size (D = 1 m)

    @classmethod
    def build(cls, body: Body, shadowing: bool = True,
              resolution: int = DEFAULT_TABLE_RESOLUTION) -> "DirectionTable":
        nodes = cube_map_directions(resolution)
        values = tabulate(body.at_unit_size(), nodes.reshape(-1, 3), shadowing).reshape(
            nodes.shape[:3] + (12,))
        return cls(body.content_hash, bool(shadowing), int(resolution),
                   np.ascontiguousarray(values))

    @classmethod
    def for_body(cls, body: Body, shadowing: bool = True, cache_dir=None,
                 resolution: int = DEFAULT_TABLE_RESOLUTION, search=()) -> "DirectionTable":
        """The body's table: from the read-only folders `search` (the package's
        shipped tables), else the disk cache, else built and stored in the cache.
        Files are found by `table_file_name` alone, so a table built by other
        code or at another resolution is never used; every size shares one."""
        found = cls.find(body, shadowing, cache_dir, resolution, search)
        if found is not None:
            return cls(body.content_hash, bool(shadowing), int(resolution), found[1])
        table = cls.build(body, shadowing, resolution)
        cache = Path(cache_dir) if cache_dir is not None else default_cache_directory()
        save_table(table.values, cache / table_file_name(body.content_hash,
                                                         shadowing, resolution))
        return table

    @staticmethod
    def find(body: Body, shadowing: bool = True, cache_dir=None,
             resolution: int = DEFAULT_TABLE_RESOLUTION, search=()):
        """(path, values) of the body's table in `search` or the cache; None if none."""
        cache = Path(cache_dir) if cache_dir is not None else default_cache_directory()
        name = table_file_name(body.content_hash, shadowing, resolution)
        for folder in (*[Path(f) for f in search], cache):
            values = _load_table(folder / name, resolution)
            if values is not None:
                return folder / name, values
        return None

    def evaluate(self, direction, interaction: str, size: float = 1.0):
        """Interpolated (force, torque) per unit rho u^2 for a body of diameter `size`."""
        column = INTERACTION_COLUMNS[check_interaction(interaction)]
        d = _unit(direction)
        out = np.empty(6)
        table_coefficients(self.values, d[0], d[1], d[2], column, out)
        return out[:3] * size ** 2, out[3:] * size ** 3


def table_errors(body: Body, table: DirectionTable, directions) -> dict:
    """RMS and max error of the table against the direct facet sum, per interaction.

    Errors are |M_table - M_direct| (and likewise for F) over the given
    directions, relative to the RMS of |M_direct| (|F_direct|). One direct
    sum (the ray casting) serves both interactions.
    """
    directions = np.asarray(directions, dtype=float).reshape(-1, 3)
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    direct = tabulate(body, directions, table.shadowing)
    out = np.empty(6)
    errors = {}
    for interaction in INTERACTIONS:
        column = INTERACTION_COLUMNS[interaction]
        approx = np.empty((len(directions), 6))
        for k, d in enumerate(directions):
            table_coefficients(table.values, d[0], d[1], d[2], column, out)
            approx[k] = out
        exact = direct[:, column:column + 6]
        result = {}
        for label, sl in (("force", slice(0, 3)), ("torque", slice(3, 6))):
            err = np.linalg.norm(approx[:, sl] - exact[:, sl], axis=1)
            scale = math.sqrt(float(np.mean(np.sum(exact[:, sl] ** 2, axis=1))))
            result[f"{label}_rms"] = math.sqrt(float(np.mean(err ** 2))) / scale
            result[f"{label}_max"] = float(err.max()) / scale
        errors[interaction] = result
    return errors


def table_error(body: Body, table: DirectionTable, interaction: str, directions) -> dict:
    """`table_errors` of one interaction."""
    check_interaction(interaction)
    return table_errors(body, table, directions)[interaction]


def fibonacci_directions(count: int) -> np.ndarray:
    """Quasi-uniform unit vectors on the sphere (golden-angle spiral)."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    rho = np.sqrt(1.0 - z * z)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
