"""Facet drag laws, self-shadowing and direction tables (physics spec section 5)."""

import math

import numpy as np
import pytest

from meteorot_ros.physics import drag
from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.shape_library.reference_bodies import (box_mesh, ellipsoid_mesh, notched_block_mesh,
                                                perturbed_icosphere_mesh, sphere_mesh)


def random_directions(count, seed=0):
    d = np.random.default_rng(seed).normal(size=(count, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def sphere():
    body = body_from_mesh(sphere_mesh(subdivisions=4), 0.01, name="sphere")
    assert body.facet_count >= 5000
    return body


@pytest.mark.parametrize("shadowing", [True, False])
def test_sphere_force_and_zero_torque(sphere, shadowing):
    area = math.pi * (sphere.size / 2) ** 2
    for d in random_directions(5):
        for interaction, factor in (("specular", 1.0), ("diffuse", 13.0 / 9.0)):
            force, torque = drag.facet_sum(sphere, d, interaction, shadowing)
            assert force @ d == pytest.approx(factor * area, rel=1e-3)
            # no side force, no torque
            assert np.linalg.norm(force - (force @ d) * d) < 1e-3 * factor * area
            # |M| / (|F| D) of an irregular rock is ~1e-2; the discretised terminator leaves ~1e-6
            assert np.linalg.norm(torque) < 1e-5 * factor * area * sphere.size


@pytest.mark.parametrize("extents", [(1.0, 1.0, 1.0), (1.0, 0.7, 0.4)], ids=["cube", "block"])
def test_centred_cube_and_block_feel_no_torque(extents):
    body = body_from_mesh(box_mesh(extents), 0.01)
    for d in random_directions(20, seed=2):
        for interaction in drag.INTERACTIONS:
            force, torque = drag.facet_sum(body, d, interaction, shadowing=True)
            assert np.linalg.norm(torque) < 1e-12 * np.linalg.norm(force) * body.size


def test_triaxial_ellipsoid_torque():
    """Zero torque along its symmetry axes; NOT zero for oblique flow.

    The spec lists the ellipsoid among the zero-torque checks, but in
    free-molecular flow a centred ellipsoid feels a (non-windmill, pitching)
    torque for oblique flow: in 2-D, for the ellipse (a cos t, b sin t) and
    specular reflection, M is proportional to (a^2 - b^2) times a positive
    integral. What must hold is that the torque vanishes along the principal
    axes, flips sign under mirroring the flow, and converges with the mesh.
    """
    fine = body_from_mesh(ellipsoid_mesh(subdivisions=5), 0.01)
    coarse = body_from_mesh(ellipsoid_mesh(subdivisions=4), 0.01)
    for axis in np.eye(3):
        for sign in (1.0, -1.0):
            for interaction in drag.INTERACTIONS:
                force, torque = drag.facet_sum(fine, sign * axis, interaction)
                assert np.linalg.norm(torque) < 1e-5 * np.linalg.norm(force) * fine.size
    d = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
    for interaction in drag.INTERACTIONS:
        f_fine, m_fine = drag.facet_sum(fine, d, interaction)
        _, m_coarse = drag.facet_sum(coarse, d, interaction)
        _, m_mirror = drag.facet_sum(fine, d * np.array([1.0, -1.0, 1.0]), interaction)
        # a pitching torque about z, well resolved by the mesh
        assert abs(m_fine[2]) > 1e-2 * np.linalg.norm(f_fine) * fine.size
        assert np.allclose(m_coarse, m_fine, rtol=0.01, atol=1e-4 * np.linalg.norm(m_fine))
        assert m_mirror[2] == pytest.approx(-m_fine[2], rel=1e-3)


def test_irregular_body_feels_torque():
    body = body_from_mesh(perturbed_icosphere_mesh(), 0.01)
    ratios = [np.linalg.norm(drag.facet_sum(body, d, "diffuse")[1])
              / (np.linalg.norm(drag.facet_sum(body, d, "diffuse")[0]) * body.size)
              for d in random_directions(10)]
    assert min(ratios) > 1e-4


def test_concave_body_hidden_facet_gets_no_gas():
    body = body_from_mesh(notched_block_mesh(), 1.0, name="notched")
    # gas moving along +x and slightly downward into the slot opening (+z face)
    e = np.array([1.0, 0.0, -0.3])
    e /= np.linalg.norm(e)
    lit_shadow = drag.lit_facets(body, e, shadowing=True)
    lit_plain = drag.lit_facets(body, e, shadowing=False)
    hidden = lit_plain & ~lit_shadow
    assert hidden.any(), "the slot's far wall must be hidden behind the near prong"
    # the hidden facets are the slot's far wall (normal -x) and its floor (+z)
    normals = body.normals[hidden]
    assert np.all((normals[:, 0] < -0.99) | (normals[:, 2] > 0.99))
    # nothing facing away from the flow is ever lit
    assert not np.any(lit_shadow & (body.normals @ e >= 0))
    # shadowing removes exactly those facets' contributions
    for interaction in drag.INTERACTIONS:
        f_plain, m_plain = drag.facet_sum(body, e, interaction, shadowing=False)
        f_shadow, m_shadow = drag.facet_sum(body, e, interaction, shadowing=True)
        n, a, r = body.normals[hidden], body.areas[hidden], body.centroids[hidden]
        c = n @ e
        if interaction == "specular":
            df = (-2 * c * c * a)[:, None] * n
        else:
            df = (-c * a)[:, None] * (e - 2.0 / 3.0 * n)
        assert np.allclose(f_plain - f_shadow, df.sum(axis=0), atol=1e-12)
        assert np.allclose(m_plain - m_shadow, np.cross(r, df).sum(axis=0), atol=1e-12)
        # the hidden wall was pushed along +x: shadowing lowers the x force
        assert f_shadow[0] < f_plain[0]


def test_straight_down_the_slot_nothing_is_hidden():
    body = body_from_mesh(notched_block_mesh(), 1.0)
    e = np.array([0.0, 0.0, -1.0])
    assert np.array_equal(drag.lit_facets(body, e, True), drag.lit_facets(body, e, False))


def test_direction_table_accuracy_and_disk_cache(tmp_path):
    body = body_from_mesh(perturbed_icosphere_mesh(), 0.01)
    table = drag.DirectionTable.for_body(body, shadowing=True, cache_dir=tmp_path)
    files = list(tmp_path.glob("*.npy"))
    assert len(files) == 1 and body.content_hash[:40] in files[0].name
    again = drag.DirectionTable.for_body(body, shadowing=True, cache_dir=tmp_path)
    assert np.array_equal(table.values, again.values)
    directions = random_directions(300, seed=5)
    errors = drag.table_errors(body, table, directions)
    assert set(errors) == set(drag.INTERACTIONS)
    for interaction in drag.INTERACTIONS:
        err = errors[interaction]
        assert err == drag.table_error(body, table, interaction, directions)
        assert err["torque_rms"] < 0.01 and err["force_rms"] < 0.002, err
    # evaluate() scales with the body's size as D^2 (force) and D^3 (torque)
    d = directions[0]
    f1, m1 = table.evaluate(d, "diffuse", 1.0)
    f2, m2 = table.evaluate(d, "diffuse", 0.01)
    assert np.allclose(f2, f1 * 1e-4) and np.allclose(m2, m1 * 1e-6)
    direct_f, _ = drag.facet_sum(body, d, "diffuse")
    assert np.allclose(f2, direct_f, rtol=5e-3)


def test_corrupt_cache_entry_is_rebuilt(tmp_path):
    body = body_from_mesh(box_mesh(), 0.01)
    table = drag.DirectionTable.for_body(body, shadowing=False, cache_dir=tmp_path, resolution=4)
    path = next(tmp_path.glob("*.npy"))
    path.write_bytes(b"garbage")
    rebuilt = drag.DirectionTable.for_body(body, shadowing=False, cache_dir=tmp_path, resolution=4)
    assert np.array_equal(table.values, rebuilt.values)


def test_unknown_interaction_refused():
    body = body_from_mesh(box_mesh(), 0.01)
    with pytest.raises(ValueError, match="'elastic'"):
        drag.facet_sum(body, (1, 0, 0), "elastic")


def test_grid_map_is_a_monotone_near_equiangular_bijection():
    t = np.linspace(-1.2, 1.2, 2001)
    s = drag.grid_coordinate(t)
    assert np.all(np.diff(s) > 0.0)
    assert drag.grid_coordinate(1.0) == pytest.approx(1.0, abs=1e-15)
    assert drag.grid_coordinate(0.0) == 0.0
    # within 0.8 % of the equi-angular coordinate (4/pi) atan(t) on the face
    inside = np.abs(t) <= 1.0
    equiangular = 4.0 / math.pi * np.arctan(t[inside])
    assert np.max(np.abs(s[inside] - equiangular)) < 0.008
    back = drag.grid_tangent(s)
    assert np.max(np.abs(back - t)) < 1e-14


def test_table_lookup_reproduces_node_values():
    """At a node direction the bicubic lookup returns that node's value exactly:
    the kernel's grid map and the builder's node placement agree."""
    n = 6
    nodes = drag.cube_map_directions(n)
    values = np.random.default_rng(3).normal(size=nodes.shape[:3] + (12,))
    out = np.empty(6)
    for face in range(6):
        for i in range(2, n + 1):             # nodes strictly inside the face (edge
            for j in range(2, n + 1):         # nodes belong to two faces)
                d = nodes[face, i, j]
                drag.table_coefficients(values, d[0], d[1], d[2], 6, out)
                assert np.allclose(out, values[face, i, j, 6:12], atol=1e-9), (face, i, j)
