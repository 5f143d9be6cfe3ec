"""numba's on-disk cache never serves a kernel compiled from old sources.

The end-to-end test builds a tiny package whose cached kernel calls a jitted
function of another file, edits that file, and shows both sides: numba alone
keeps returning the old value, and with `kernel_cache.ensure_fresh` in front
the kernel is recompiled from today's sources.
"""

import os
import re
import subprocess
import sys
from pathlib import Path

from meteorot_ros.physics import kernel_cache

PACKAGE = Path(kernel_cache.__file__).resolve().parent

HELPER = """
from numba import njit

@njit(inline="always")
def value():
    return {value}
"""

KERNEL = """
from numba import njit
from .helper import value

@njit(cache=True)
def kernel():
    return value() + 0.0
"""

RUN = """
import sys
sys.path.insert(0, {root!r})
from pathlib import Path
from meteorot_ros.physics import kernel_cache
if {guard}:
    folder = Path({pkg!r})
    kernel_cache.ensure_fresh([folder / "kernel.py"], [folder / "helper.py"])
from kpkg.kernel import kernel
print("value", kernel())
"""


def _run(tmp_path, guard):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    code = RUN.format(root=str(tmp_path), pkg=str(tmp_path / "kpkg"), guard=guard)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, cwd=str(PACKAGE.parent.parent))
    assert out.returncode == 0, out.stderr
    return float(re.search(r"value (\S+)", out.stdout).group(1))


def test_edit_of_a_called_file_recompiles_the_kernel(tmp_path):
    pkg = tmp_path / "kpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "kernel.py").write_text(KERNEL)
    (pkg / "helper.py").write_text(HELPER.format(value="1.0"))
    assert _run(tmp_path, guard=True) == 1.0
    assert list((pkg / "__pycache__").glob("kernel.kernel-*.nbi")), "numba cached the kernel"
    assert list((pkg / "__pycache__").glob(kernel_cache.STAMP_PREFIX + "kernel.sha256"))
    assert _run(tmp_path, guard=True) == 1.0          # fresh stamp: cache kept

    (pkg / "helper.py").write_text(HELPER.format(value="2.0"))
    # Python's own cache of helper.py goes by its mtime in whole seconds and its
    # size, which this edit keeps when it comes within the second of the first
    # write (a fast machine, bytecode written): drop it, so that only numba's
    # cache can serve old code
    for pyc in (pkg / "__pycache__").glob("helper.*.pyc"):
        pyc.unlink()
    # numba on its own: the kernel's file did not change, the stale code is served
    assert _run(tmp_path, guard=False) == 1.0
    # with the guard: the digest of kernel + helper changed, the entry is removed
    assert _run(tmp_path, guard=True) == 2.0
    assert _run(tmp_path, guard=True) == 2.0


def test_kernel_sources_are_every_file_with_a_cached_kernel():
    defining = {path.name for path in PACKAGE.glob("*.py")
                if re.search(r"njit\([^)]*cache=True", path.read_text())}
    assert defining == {path.name for path in kernel_cache.KERNEL_SOURCES}


def test_the_package_stamps_its_cache_on_import(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    code = "import meteorot_ros.physics.dynamics"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, timeout=120, cwd=str(PACKAGE.parent.parent))
    assert out.returncode == 0, out.stderr
    stems = "-".join(sorted(path.stem for path in kernel_cache.KERNEL_SOURCES))
    stamps = list(tmp_path.glob(f"*/{kernel_cache.STAMP_PREFIX}{stems}.sha256"))
    assert len(stamps) == 1
    assert stamps[0].read_text().strip() == kernel_cache.sources_digest(kernel_cache.KERNEL_SOURCES)
