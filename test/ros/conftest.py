"""Fixtures of the ROS tests: real processes, real DDS, kept on this host
(see ros_helpers.py for how every process is isolated)."""

from __future__ import annotations

import os

import pytest

from ros_helpers import HERE, ROOT, dds, meteorot_run


def pytest_collection_modifyitems(config, items):
    for item in items:
        if str(item.fspath).startswith(str(HERE)):
            item.add_marker(pytest.mark.ros)


@pytest.fixture(scope="session")
def domain_claim():
    claim = dds.claim_domain_id()
    yield claim
    claim.release()


@pytest.fixture(scope="session")
def ros_env(domain_claim):
    """Environment of every ROS process of the session."""
    env = dict(os.environ)
    paths = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *paths])
    env.pop("METEOROT_IN_NETNS", None)
    return dds.isolated_env(domain_claim.domain_id, base=env)


@pytest.fixture(scope="session")
def rock_mesh(tmp_path_factory):
    """A deterministic irregular rock (1,280 facets) as a mesh file."""
    from meteorot_ros.shape_library.reference_bodies import perturbed_icosphere_mesh
    path = tmp_path_factory.mktemp("shapes") / "rock.ply"
    perturbed_icosphere_mesh(seed=3, subdivisions=3).export(path)
    return path


@pytest.fixture(scope="session")
def pipeline_run(tmp_path_factory, ros_env, rock_mesh):
    """The two nodes as separate processes over DDS: the reference run."""
    out = tmp_path_factory.mktemp("pipeline") / "run"
    result = meteorot_run(out, ros_env, rock_mesh)
    return out, result
