"""A seeded meteoroid is the same on every x86-64 CPU (physics/fixed_order.py).

OpenBLAS picks its kernels for the CPU at run time; OPENBLAS_CORETYPE makes
it use another CPU's. Two subprocesses that differ only in that setting must
give the same bits for everything from a mesh and a seed to a final state:
release attitudes, a shipped shape's principal frame and inertia, a direction
table, and one full ejection. Each subprocess reports the OpenBLAS core it
runs on (read from the library itself), so the test knows that the two ran
different kernels; a control computed the usual numpy way (np.linalg.norm,
eigh, a matrix product through BLAS) must then differ, which shows that the
comparison can see a kernel's bits. The test is skipped only where its
premise cannot hold: numpy without OpenBLAS, or a CPU that cannot run the
Haswell (AVX2) kernel; there it names what is missing.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import hashlib, json, sys
import numpy as np
from meteorot_ros.physics.body import body_from_mesh, read_mesh
from meteorot_ros.physics.comet import ENCKE
from meteorot_ros.physics.drag import DirectionTable
from meteorot_ros.physics.ejection import Release, eject
from meteorot_ros.physics.gas import gas_model
from meteorot_ros import resources
from meteorot_ros.shape_library.standard_spin import standard_attitudes

def h(a):
    return hashlib.sha256(np.ascontiguousarray(a, dtype=float).tobytes()).hexdigest()

def openblas_core():
    # the OpenBLAS core this process runs on (None: numpy is not on OpenBLAS)
    import ctypes
    libraries = sorted({line.split()[-1] for line in open("/proc/self/maps")
                        if "openblas" in line.lower() and ".so" in line})
    for path in libraries:
        library = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                     "openblas_get_corename64_", "openblas_get_corename"):
            function = getattr(library, name, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return None

# a shipped shape: the input bits come from a file, not from arithmetic
mesh = read_mesh(resources.shapes_directory() / "fragments" / "fragments_02.ply")
vertices = np.asarray(mesh.vertices, dtype=float)
draws = np.random.default_rng(5).standard_normal((64, 4))
product = np.random.default_rng(6).standard_normal((96, 96))
control = h(np.array([q / np.linalg.norm(q) for q in draws])) + h(
    vertices @ np.linalg.eigh(np.cov(vertices.T))[1]) + h(product @ product)
attitudes = standard_attitudes(8)
body = body_from_mesh(mesh, 0.1)
table = DirectionTable.build(body, shadowing=False, resolution=8)
state = eject(body, ENCKE, gas_model("M2002-050"), "diffuse", Release(0.365), attitudes[0],
              shadowing=False, table=table)
print(json.dumps({
    "core": openblas_core(),
    "control": control,
    "attitudes": h(attitudes),
    "frame": h(body.unit_vertices) + h(body.inertia) + h(body.normals) + h(body.areas),
    "table": h(table.values),
    "flight": h([state.spin_frequency, state.ejection_velocity, state.flight_time,
                 state.tumbling_angle, state.l_flow_angle, state.steps]),
}))
"""


def _probe(core_type: str) -> dict:
    env = {**os.environ, "OPENBLAS_CORETYPE": core_type, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", PROBE], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _has_avx2() -> bool:
    try:
        return " avx2" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


def test_a_seeded_flight_does_not_depend_on_the_blas_kernel():
    if platform.machine() not in ("x86_64", "AMD64") or not _has_avx2():
        pytest.skip(f"needs an x86-64 CPU with AVX2 for the Haswell kernel "
                    f"(this is {platform.machine()})")
    # Prescott (SSE3) and Haswell (AVX2) kernels run on every AVX2 x86-64 machine
    old, new = _probe("Prescott"), _probe("Haswell")
    if old["core"] is None:
        pytest.skip("numpy here is not built on OpenBLAS: no OPENBLAS_CORETYPE to set")
    assert old["core"] != new["core"], ("OPENBLAS_CORETYPE had no effect", old["core"])
    assert old["control"] != new["control"], (
        f"the {old['core']} and {new['core']} kernels gave the same control bits: the "
        f"comparison could not see a kernel's difference")
    for key in ("attitudes", "frame", "table", "flight"):
        assert old[key] == new[key], key
