"""Mesh building blocks of the shape generator, free of any randomness.

`geodesic_sphere` (the closed sphere the radial-function sets are sampled
on), `convex_mesh` (outward hull of a point set), `bisect_to` (longest-edge
refinement that keeps every vertex on its face plane), `vertex_normals` and
`ply_bytes` (the binary PLY the library is stored in), and `decimate_mesh`
(the coarse copy of a body that its visualisation Marker carries). The recipes that
draw random shapes with them are `generator`'s.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def geodesic_sphere(frequency: int):
    """Unit geodesic sphere: the icosahedron with each face cut into
    frequency^2 triangles, projected onto the sphere (20 f^2 facets).

    Vertices are keyed by their exact integer barycentric weights on the
    icosahedron's vertices, so shared edges are shared exactly.
    """
    ico = trimesh.creation.icosahedron()
    base = np.asarray(ico.vertices, dtype=float)
    index: dict[tuple, int] = {}
    points: list[np.ndarray] = []

    def vertex(weights):
        key = tuple(sorted((v, w) for v, w in weights if w > 0))
        found = index.get(key)
        if found is None:
            point = sum(w * base[v] for v, w in key)
            found = index[key] = len(points)
            points.append(point / np.linalg.norm(point))
        return found

    faces = []
    n = int(frequency)
    for a, b, c in np.asarray(ico.faces):
        grid = {}
        for i in range(n + 1):
            for j in range(n + 1 - i):
                grid[i, j] = vertex(((a, n - i - j), (b, i), (c, j)))
        for i in range(n):
            for j in range(n - i):
                faces.append((grid[i, j], grid[i + 1, j], grid[i, j + 1]))
                if i + j <= n - 2:
                    faces.append((grid[i + 1, j], grid[i + 1, j + 1], grid[i, j + 1]))
    return np.array(points), np.array(faces, dtype=np.int64)


def unit(vectors):
    vectors = np.asarray(vectors, dtype=float)
    return vectors / np.linalg.norm(vectors, axis=-1, keepdims=True)


def convex_mesh(points):
    hull = ConvexHull(points)
    faces = np.array(hull.simplices, dtype=np.int64)
    centre = points[hull.vertices].mean(axis=0)
    tri = points[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, tri[:, 0] - centre) < 0.0
    faces[flip] = faces[flip][:, ::-1]
    used, faces = np.unique(faces, return_inverse=True)
    return points[used].copy(), faces.reshape(-1, 3)


def bisect_to(vertices, faces, target_faces):
    """Split the longest edge of the mesh until it has `target_faces` facets.

    The globally longest edge is the longest edge of both its triangles
    (Rivara bisection): triangles keep bounded angles, each new vertex lies
    on its edge (so on the face planes), and the mesh stays conforming.
    """
    points = [np.asarray(v, dtype=float) for v in vertices]
    tris = [list(map(int, f)) for f in faces]
    edge_faces: dict[tuple, list] = {}
    heap = []

    def add_edge(a, b, face):
        key = (a, b) if a < b else (b, a)
        owners = edge_faces.setdefault(key, [])
        owners.append(face)
        if len(owners) == 1:
            length = float(np.sum((points[a] - points[b]) ** 2))
            heapq.heappush(heap, (-length, key))

    for f, (a, b, c) in enumerate(tris):
        add_edge(a, b, f)
        add_edge(b, c, f)
        add_edge(c, a, f)

    def drop_edge(a, b, face):
        key = (a, b) if a < b else (b, a)
        edge_faces[key].remove(face)

    while len(tris) < target_faces:
        _, key = heapq.heappop(heap)
        owners = edge_faces.get(key)
        if not owners:
            continue
        a, b = key
        m = len(points)
        points.append(0.5 * (points[a] + points[b]))
        del edge_faces[key]
        for face in list(owners):
            tri = tris[face]
            k = tri.index(a)
            if tri[(k + 1) % 3] == b:
                p, q, c = a, b, tri[(k + 2) % 3]
            else:
                p, q, c = b, a, tri[(k + 1) % 3]
            new = len(tris)
            drop_edge(q, c, face)
            tris[face] = [p, m, c]
            tris.append([m, q, c])
            add_edge(p, m, face)
            add_edge(m, c, face)
            add_edge(m, q, new)
            add_edge(q, c, new)
            add_edge(c, m, new)
    return np.array(points), np.array(tris, dtype=np.int64)


def vertex_normals(vertices, faces):
    tri = vertices[faces]
    weighted = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], weighted)
    return unit(normals)


def ply_bytes(vertices, faces, comment: str = "") -> bytes:
    """A binary little-endian PLY: float32 vertices, uchar/int32 faces."""
    vertices = np.ascontiguousarray(vertices, dtype="<f4")
    faces = np.asarray(faces)
    header = ["ply", "format binary_little_endian 1.0"]
    if comment:
        header.append(f"comment {comment}")
    header += [f"element vertex {len(vertices)}", "property float x",
               "property float y", "property float z",
               f"element face {len(faces)}",
               "property list uchar int vertex_indices", "end_header"]
    record = np.zeros(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    record["n"] = 3
    record["v"] = faces
    return ("\n".join(header) + "\n").encode("ascii") + vertices.tobytes() + record.tobytes()


def decimate_mesh(vertices, faces, max_triangles: int):
    """Vertex clustering down to at most `max_triangles` facets.

    Vertices are snapped to a grid, merged per cell (mean position) and
    facets that collapse are dropped; the grid is coarsened until the count
    fits. Orientation (outward winding) is kept. Good enough to see a body
    tumble; not for physics.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    if max_triangles <= 0 or len(faces) <= max_triangles:
        return vertices, faces
    extent = float(np.max(np.ptp(vertices, axis=0))) or 1.0
    cells = max(2, int(math.sqrt(max_triangles / 2.0)) + 2)
    best = None
    while cells >= 2:
        size = extent / cells
        keys = np.floor((vertices - vertices.min(axis=0)) / size).astype(np.int64)
        _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        cluster = cluster.reshape(-1)
        merged = np.zeros((counts.size, 3))
        np.add.at(merged, cluster, vertices)
        merged /= counts[:, None]
        new_faces = cluster[faces]
        keep = ((new_faces[:, 0] != new_faces[:, 1]) & (new_faces[:, 1] != new_faces[:, 2])
                & (new_faces[:, 0] != new_faces[:, 2]))
        new_faces = np.unique(new_faces[keep], axis=0)
        best = (merged, new_faces)
        if 4 <= len(new_faces) <= max_triangles:
            return best
        cells -= 1
    return best
