"""The `meteorot` command for single ejections: output, determinism, bad input."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from meteorot_ros.physics.final_state import FinalState


def meteorot(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "meteorot_ros.cli", *args],
                          capture_output=True, text=True, timeout=timeout,
                          env={**os.environ})


def test_eject_prints_every_section7_field_and_is_reproducible():
    args = ("eject", "--size", "0.01", "--gas-model", "M2002-050", "--interaction", "diffuse",
            "--r-au", "1.0", "--seed", "7", "--json")
    first, second = meteorot(*args), meteorot(*args)
    assert first.returncode == 0, first.stderr
    a, b = json.loads(first.stdout), json.loads(second.stdout)
    assert set(a) == set(FinalState.field_names())
    assert a["outcome"] == "ejected" and a["spin_frequency"] > 0
    a.pop("wall_time"), b.pop("wall_time")
    assert a == b
    text = meteorot("eject", "--seed", "7", "--no-shadowing")
    assert text.returncode == 0
    for name in ("spin_frequency", "ejection_velocity", "tumbling_angle", "rotation_mode",
                 "l_flow_angle", "dynamic_inertia", "energy_ratio", "tensile_stress"):
        assert name in text.stdout
    assert "shadowing              False" in text.stdout


def test_estimate():
    out = meteorot("estimate", "--size", "0.01", "--v-ej", "30", "--xi", "5e-4", "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    # f = 5 xi v / (pi D) times the (small) gravity factor
    assert result["spin_frequency"] == pytest.approx(5 * 5e-4 * 30 / (np.pi * 0.01)
                                                     * result["gravity_factor"])
    assert 1.0 < result["gravity_factor"] < 1.01


@pytest.fixture(scope="module")
def open_mesh(tmp_path_factory):
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.update_faces(np.arange(len(mesh.faces)) > 2)
    path = tmp_path_factory.mktemp("meshes") / "broken_rock.stl"
    mesh.export(path)
    return str(path)


@pytest.mark.parametrize("args, named", [
    (("eject", "--size", "-0.01"), "-0.01"),
    (("eject", "--gas-model", "M2003-050"), "M2003-050"),
    (("eject", "--r-au", "3.0"), "r = 3.0 AU"),
    (("eject", "--r-au", "nan"), "nan"),
    (("eject", "--size", "nan"), "nan"),
    (("eject", "--interaction", "sticky"), "sticky"),
    (("eject", "--shape", "OPEN_MESH"), "broken_rock.stl: not closed"),
    (("eject", "--shape", "/no/such/rock.ply"), "/no/such/rock.ply"),
    (("estimate", "--size", "0.01", "--xi", "-1", "--v-ej", "3"), "-1"),
])
def test_bad_input_one_line_exit_2(args, named, open_mesh):
    args = tuple(open_mesh if a == "OPEN_MESH" else a for a in args)
    out = meteorot(*args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert named in lines[0] and "Traceback" not in out.stderr


def test_eject_a_library_shape_by_name(tmp_path):
    out = meteorot("eject", "--shape", "gravel_02", "--seed", "3", "--json")
    assert out.returncode == 0, out.stderr
    state = json.loads(out.stdout)
    assert (state["shape_set"], state["shape_name"]) == ("gravel", "gravel_02")
    # a user library: a folder of sets
    (tmp_path / "scans").mkdir()
    trimesh.creation.icosphere(subdivisions=3).export(tmp_path / "scans" / "pebble.stl")
    out = meteorot("eject", "--shapes", str(tmp_path), "--shape", "pebble", "--json")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["shape_set"] == "scans"
    missing = meteorot("eject", "--shapes", str(tmp_path), "--shape", "boulder")
    assert missing.returncode == 2 and "'boulder'" in missing.stderr
