"""Meshes the project generates itself: analytic check bodies and a default rock.

* `sphere_mesh`, `box_mesh`, `ellipsoid_mesh`: centred symmetric bodies whose
  gas torque must vanish (physics spec section 5 checks);
* `notched_block_mesh`: a concave body (a block with a deep notch) on which
  self-shadowing visibly matters;
* `perturbed_icosphere_mesh`: an irregular, star-shaped rock of several
  thousand facets, used by `meteorot eject` when no shape is given.
"""

from __future__ import annotations

import numpy as np
import trimesh


def sphere_mesh(subdivisions: int = 5, radius: float = 1.0) -> trimesh.Trimesh:
    """Icosphere; subdivisions 5 gives 20,480 facets."""
    return trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)


def box_mesh(extents=(1.0, 0.7, 0.4)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


def ellipsoid_mesh(axes=(1.0, 0.7, 0.45), subdivisions: int = 4) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    mesh.vertices = mesh.vertices * np.asarray(axes, dtype=float)
    return mesh


def notched_block_mesh() -> trimesh.Trimesh:
    """A unit block with a 0.4-wide, 0.6-deep slot cut from its +z face.

    A U-shaped prism (outline in the x-z plane, extruded along y). Facets on
    the slot's floor and walls are hidden from oblique flow directions by
    the slot's sides.
    """
    outline = np.array([[-0.5, -0.5], [-0.2, -0.5], [0.2, -0.5], [0.5, -0.5],
                        [0.5, 0.5], [0.2, 0.5], [0.2, -0.1], [-0.2, -0.1],
                        [-0.2, 0.5], [-0.5, 0.5]])            # (x, z), counter-clockwise
    cap = np.array([[0, 1, 7], [0, 7, 8], [0, 8, 9], [1, 2, 6], [1, 6, 7],
                    [3, 4, 5], [3, 5, 6], [3, 6, 2]])          # conforming triangulation
    m = len(outline)
    vertices = np.vstack([np.column_stack([outline[:, 0], np.full(m, y), outline[:, 1]])
                          for y in (-0.5, 0.5)])
    faces = [cap, cap[:, ::-1] + m]         # a CCW (x, z) triangle faces -y
    for i in range(m):
        j = (i + 1) % m
        faces.append(np.array([[i, i + m, j], [j, i + m, j + m]]))
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), process=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def perturbed_icosphere_mesh(seed: int = 1, subdivisions: int = 4,
                             axes=(1.0, 0.75, 0.55), roughness: float = 0.12) -> trimesh.Trimesh:
    """Irregular star-shaped rock: an icosphere with random smooth radial bumps.

    A radial function r(direction) > 0 on an icosphere is always a closed,
    self-intersection-free surface. Subdivisions 4 gives 5,120 facets.
    """
    rng = np.random.default_rng(seed)
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions)
    u = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    radius = np.ones(len(u))
    for scale, count in ((roughness, 12), (roughness / 3.0, 40)):
        centres = rng.normal(size=(count, 3))
        centres /= np.linalg.norm(centres, axis=1, keepdims=True)
        widths = rng.uniform(0.25, 0.6, count) * (1.0 if count == 12 else 0.4)
        amplitudes = rng.normal(scale=scale, size=count)
        cosines = u @ centres.T
        radius += (amplitudes * np.exp((cosines - 1.0) / widths ** 2)).sum(axis=1)
    radius = np.clip(radius, 0.3, None)
    return trimesh.Trimesh(u * radius[:, None] * np.asarray(axes), mesh.faces, process=False)
