"""The windmill asymmetry (shape_library/windmill.py) and the library's
selection of candidates by it (shape_library/library.py)."""

from __future__ import annotations

import numpy as np
import pytest

from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.shape_library import library
from meteorot_ros.shape_library import sets as shapes
from meteorot_ros.shape_library.reference_bodies import (box_mesh, ellipsoid_mesh,
                                                         perturbed_icosphere_mesh, sphere_mesh)
from meteorot_ros.shape_library.windmill import (axial_accelerations, circle_directions,
                                                 windmill_asymmetries)


@pytest.mark.parametrize("mesh", [sphere_mesh(4), box_mesh(), ellipsoid_mesh()],
                         ids=["sphere", "box", "ellipsoid"])
def test_symmetric_bodies_have_no_windmill(mesh):
    body = body_from_mesh(mesh, 0.01)
    for interaction, value in windmill_asymmetries(body, shadowing=False).items():
        assert value < 1e-6, (interaction, value)


def test_a_chiral_rock_has_a_windmill_and_its_mirror_image_the_same():
    mesh = perturbed_icosphere_mesh(seed=3)
    mirrored = mesh.copy()
    mirrored.vertices[:, 0] *= -1.0
    mirrored.faces = mirrored.faces[:, ::-1]           # keep the normals outward
    body, image = body_from_mesh(mesh, 0.01), body_from_mesh(mirrored, 0.01)
    a, b = axial_accelerations(body, False), axial_accelerations(image, False)
    for interaction in a:
        assert windmill_asymmetries(body, False)[interaction] > 1e-3
        # a reflection keeps every |alpha_k| (the sense of a turn depends on the
        # handedness fix of the principal axes, body.orient_axes)
        assert np.allclose(np.abs(a[interaction]), np.abs(b[interaction]), rtol=1e-6)


def test_windmill_does_not_depend_on_size_and_matches_a_slow_sum():
    mesh = perturbed_icosphere_mesh(seed=5)
    small, large = body_from_mesh(mesh, 0.001), body_from_mesh(mesh, 0.1)
    assert windmill_asymmetries(small, True) == windmill_asymmetries(large, True)
    # alpha_1 by an independent loop over single directions (drag.facet_sum at D)
    from meteorot_ros.physics.drag import facet_sum
    torques = [facet_sum(large, d, "diffuse", True)[1][0] for d in circle_directions(0, 72)]
    inertia = large.inertia[0] / (large.density * large.size ** 5)
    expected = np.mean(torques) / large.size ** 3 / inertia
    assert axial_accelerations(large, True)["diffuse"][0] == pytest.approx(expected, rel=1e-9)


def test_circle_directions_are_unit_and_perpendicular():
    for axis in range(3):
        d = circle_directions(axis, 16)
        assert np.allclose(np.linalg.norm(d, axis=1), 1.0) and np.allclose(d[:, axis], 0.0)
    with pytest.raises(ValueError, match="axis"):
        circle_directions(3)
    with pytest.raises(ValueError, match="azimuths"):
        circle_directions(0, 2)


def test_selection_gives_sets_the_same_distribution_of_w():
    rng = np.random.default_rng(0)
    # three sets whose candidates are log-normal around different levels
    windmills = {name: np.exp(rng.normal(level, 0.8, (12, 4)))
                 for name, level in (("a", -3.3), ("b", -4.2), ("c", -3.7))}
    chosen = library.select(windmills)
    medians = {name: np.median([windmills[name][i, c] for i, c in enumerate(chosen[name])])
               for name in windmills}
    raw = {name: np.median(windmills[name][:, 0]) for name in windmills}
    spread = max(medians.values()) / min(medians.values())
    assert spread < 1.3 < max(raw.values()) / min(raw.values())
    assert library.select(windmills) == chosen                 # deterministic
    assert all(0 <= c < 4 for cs in chosen.values() for c in cs)


def test_the_shipped_manifest_carries_each_shapes_windmill_and_choice():
    manifest = shapes.read_manifest()
    for record in manifest.shapes:
        assert set(record.windmill) == set(shapes.ASYMMETRY_KEYS)
        assert all(v > 0 for v in record.windmill.values())
    import json
    raw = json.loads((manifest.directory / shapes.MANIFEST_NAME).read_text())
    assert raw["selection"]["candidates"] == library.CANDIDATES
    assert all(0 <= r["candidate"] < library.RUN_MATCHED.get(r["set"], library.CANDIDATES)
               for r in raw["shapes"])
