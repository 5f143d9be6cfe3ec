"""The standard spin-up run (shape_library/standard_spin.py), recorded for every
library shape."""

from __future__ import annotations

import numpy as np
import pytest

from meteorot_ros.physics.body import body_from_mesh
from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh, sphere_mesh
from meteorot_ros.shape_library.standard_spin import (STANDARD_ATTITUDES, standard_attitudes,
                                                      standard_spin,
                                                      standard_spin_frequencies)


def test_standard_attitudes_are_fixed_unit_quaternions():
    a = standard_attitudes()
    assert a.shape == (STANDARD_ATTITUDES, 4)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0) and np.all(a[:, 3] >= 0.0)
    assert np.array_equal(a, standard_attitudes())
    assert np.array_equal(a[:8], standard_attitudes(8))        # a prefix, for short tests
    # uniform on SO(3): the rotation angle 2 acos(w) has mean pi/2 + 2/pi
    angle = 2.0 * np.arccos(np.clip(standard_attitudes(4000, 1)[:, 3], -1.0, 1.0))
    assert np.mean(angle) == pytest.approx(np.pi / 2 + 2 / np.pi, abs=0.03)
    with pytest.raises(ValueError, match="attitude count"):
        standard_attitudes(0)


def test_a_sphere_barely_spins_and_a_rock_does():
    attitudes = standard_attitudes(6)
    sphere = standard_spin_frequencies(body_from_mesh(sphere_mesh(4), 0.01), attitudes)
    rock = standard_spin_frequencies(body_from_mesh(perturbed_icosphere_mesh(seed=3), 0.01),
                                     attitudes)
    assert np.all(np.isfinite(sphere)) and np.all(np.isfinite(rock))
    # a 10 cm rock leaves at a few hundredths of a hertz; the faceted sphere
    # (1,280 facets) keeps a small discretisation torque and spins about
    # 300 times slower (measured: at most 9e-5 Hz against a median 0.025 Hz)
    assert 0.01 < np.median(rock) < 10.0
    assert np.max(sphere) < 1e-2 * np.median(rock)


def test_standard_spin_does_not_depend_on_the_size_given():
    mesh = perturbed_icosphere_mesh(seed=5)
    attitudes = standard_attitudes(4)
    small, large = body_from_mesh(mesh, 0.001), body_from_mesh(mesh, 1.0)
    assert standard_spin(small, attitudes) == standard_spin(large, attitudes)


def test_the_shipped_manifest_records_each_shapes_standard_spin():
    from meteorot_ros.shape_library import sets as shapes
    manifest = shapes.read_manifest()
    spins = [record.standard_spin for record in manifest.shapes]
    assert len(spins) == 36 and all(0.01 < s < 10.0 for s in spins)
