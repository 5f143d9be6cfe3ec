"""Mesh validation, equal-volume rescaling and the principal-axis frame."""

import math

import numpy as np
import pytest
import trimesh

from meteorot_ros.physics.body import MeshError, body_from_mesh, load_body
from meteorot_ros.shape_library.reference_bodies import box_mesh, perturbed_icosphere_mesh


def test_rescaled_to_equal_volume_and_principal_frame():
    mesh = perturbed_icosphere_mesh(seed=3)
    # move and rotate it arbitrarily: the body frame must not depend on that
    mesh.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(1).random(3)))
    mesh.apply_translation((5.0, -2.0, 1.0))
    body = body_from_mesh(mesh, 0.02, 2000.0, name="rock")
    volume = trimesh.Trimesh(body.vertices, body.faces).volume
    assert volume == pytest.approx(math.pi * 0.02 ** 3 / 6, rel=1e-10)
    assert body.mass == pytest.approx(2000.0 * volume, rel=1e-12)
    props = trimesh.Trimesh(body.vertices, body.faces).mass_properties
    assert np.allclose(props.center_mass, 0.0, atol=1e-12)
    tensor = props.inertia * body.density
    assert np.allclose(tensor, np.diag(body.inertia), atol=1e-9 * body.inertia[2])
    assert body.inertia[0] <= body.inertia[1] <= body.inertia[2]
    # right-handed: the facet normals still point outwards
    assert np.all(np.einsum("ij,ij->i", body.normals, body.centroids) > 0)
    assert body.areas.sum() == pytest.approx(trimesh.Trimesh(body.vertices, body.faces).area)


def test_content_hash_is_independent_of_size_only():
    mesh = perturbed_icosphere_mesh(seed=3)
    a = body_from_mesh(mesh, 0.01)
    assert body_from_mesh(mesh, 0.1).content_hash == a.content_hash
    moved = mesh.copy()
    moved.apply_translation((1.0, 2.0, 3.0))
    assert body_from_mesh(moved, 0.01).content_hash != a.content_hash
    assert body_from_mesh(perturbed_icosphere_mesh(seed=4), 0.01).content_hash != a.content_hash


def test_open_mesh_refused_naming_file_and_defect(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.update_faces(np.arange(len(mesh.faces)) != 0)
    path = tmp_path / "holey.stl"
    mesh.export(path)
    with pytest.raises(MeshError, match=r"holey\.stl.*not closed"):
        load_body(path, 0.01)


def test_inward_mesh_refused(tmp_path):
    mesh = box_mesh()
    mesh.invert()
    path = tmp_path / "inside_out.ply"
    mesh.export(path)
    with pytest.raises(MeshError, match=r"inside_out\.ply.*inward"):
        load_body(path, 0.01)


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(MeshError, match=r"rock\.xyz.*unsupported format"):
        load_body(tmp_path / "rock.xyz", 0.01)
    with pytest.raises(MeshError, match=r"missing\.stl.*no such file"):
        load_body(tmp_path / "missing.stl", 0.01)


@pytest.mark.parametrize("size", [-0.01, 0.0, float("nan"), float("inf")])
def test_bad_size_refused(size):
    with pytest.raises(ValueError, match="size"):
        body_from_mesh(box_mesh(), size)


def test_formats_round_trip(tmp_path):
    mesh = perturbed_icosphere_mesh(seed=5, subdivisions=3)
    reference = body_from_mesh(mesh, 0.01)
    for suffix in (".stl", ".obj", ".ply"):
        path = tmp_path / f"rock{suffix}"
        mesh.export(path)
        body = load_body(path, 0.01)
        assert body.facet_count == reference.facet_count
        assert np.allclose(body.inertia, reference.inertia, rtol=1e-6)


def test_at_size_rescales_from_the_unit_geometry():
    body = body_from_mesh(perturbed_icosphere_mesh(seed=2), 0.02, 2000.0)
    big = body.at_size(0.5)
    assert big.size == 0.5 and big.density == 2000.0 and big.content_hash == body.content_hash
    assert np.array_equal(big.at_unit_size().vertices, body.at_unit_size().vertices)
    assert big.mass == pytest.approx(body.mass * 25.0 ** 3, rel=1e-12)
    assert big.inertia == pytest.approx(body.inertia * 25.0 ** 5, rel=1e-12)
    assert body.at_size(0.02, 1000.0).mass == pytest.approx(body.mass / 2.0, rel=1e-12)
    assert np.array_equal(body.at_size(0.02).vertices, body.vertices)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="size"):
            body.at_size(bad)
    with pytest.raises(ValueError, match="density"):
        body.at_size(0.1, 0.0)
