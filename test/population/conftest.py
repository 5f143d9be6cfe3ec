"""Fixtures shared by the population tests."""

from pathlib import Path

import pytest


def _write_library(root: Path, seeds_per_set) -> Path:
    """A small shape library under root: one folder per set (clay, fragments, gravel),
    one perturbed icosphere (subdivisions 2, 320 facets) per seed in seeds_per_set[k]."""
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    for name, seeds in zip(("clay", "fragments", "gravel"), seeds_per_set):
        (root / name).mkdir()
        for j, seed in enumerate(seeds):
            perturbed_icosphere_mesh(seed=seed, subdivisions=2).export(
                root / name / f"{name}{j}.stl")
    return root


@pytest.fixture(scope="session")
def library(tmp_path_factory):
    """Two shapes per set (the campaign tests)."""
    return _write_library(tmp_path_factory.mktemp("shapes"),
                         [(10 * k, 10 * k + 1) for k in range(3)])


@pytest.fixture(scope="session")
def write_library():
    """The writer of these libraries, for tests that need a library of their own."""
    return _write_library
