"""numba's on-disk cache of the compiled kernels, never stale.

numba keys a cached kernel by the content of the one file that defines it.
A kernel is compiled together with every jitted function it calls (inlined
or not, numba links the callee's code into the caller's), so a kernel of
`dynamics.py` keeps the old `drag.table_lookup` after `drag.py` is edited,
and would silently integrate with it. The cache is worth keeping: compiling
the kernels takes seconds of CPU in every process that flies (each campaign
worker, node and command), loading them from the cache a fraction of that.

So each cache folder that numba may use for the kernel files carries a stamp:
the digest of all kernel sources together (and of numba's version). When it
differs from today's sources, or is missing, the kernels' entries in that
folder are removed before any kernel is loaded, and numba compiles afresh.
`meteorot_ros/physics/__init__.py` calls `ensure_fresh()` once, before
`drag` and `dynamics` are imported; a lock makes processes that start
together (campaign workers, the two nodes) agree.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
# every file of this package that defines a cached kernel (a test checks it)
KERNEL_SOURCES = (HERE / "drag.py", HERE / "dynamics.py", HERE / "splitting.py",
                  HERE / "step_doubling.py", HERE / "rotation_averaging.py",
                  HERE / "torque_free.py")
STAMP_PREFIX = "meteorot-kernels-"
CACHE_SUFFIXES = (".nbi", ".nbc")


def sources_digest(sources: Sequence[Path]) -> str:
    """sha256 over numba's version and each source's name and bytes."""
    import numba
    digest = hashlib.sha256(numba.__version__.encode())
    for path in sorted(Path(p) for p in sources):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def cache_folders(source: Path) -> list[Path]:
    """The folders where numba may keep the cache of `source`'s kernels: the
    one named by NUMBA_CACHE_DIR, the __pycache__ beside it, the user-wide one."""
    from numba.core import config
    from numba.misc.appdirs import AppDirs
    parent = Path(source).resolve().parent
    subpath = "_".join([parent.name, hashlib.sha1(str(parent).encode()).hexdigest()])
    folders = [parent / "__pycache__",
               Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / subpath]
    if config.CACHE_DIR:
        folders.insert(0, Path(config.CACHE_DIR) / subpath)
    return folders


def _remove_stale(folder: Path, stems: set[str], digest: str) -> list[Path]:
    stamp = folder / (STAMP_PREFIX + "-".join(sorted(stems)) + ".sha256")
    with open(folder / ".meteorot-kernels.lock", "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if stamp.is_file() and stamp.read_text().strip() == digest:
            return []
        removed = []
        for entry in folder.iterdir():
            if entry.suffix in CACHE_SUFFIXES and entry.name.split(".", 1)[0] in stems:
                entry.unlink(missing_ok=True)
                removed.append(entry)
        partial = stamp.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(digest + "\n")
        os.replace(partial, stamp)
        return removed


def ensure_fresh(kernels: Sequence[Path] = KERNEL_SOURCES,
                 depends_on: Sequence[Path] = ()) -> list[Path]:
    """Remove the cache entries of the kernels defined in `kernels` wherever
    they were compiled from other sources than `kernels` + `depends_on` as
    they are now. Returns the removed files. The folder numba tries first is
    created and stamped before numba fills it; other folders that do not
    exist, and folders that cannot be written, are left alone (numba does not
    cache there either)."""
    digest = sources_digest([*kernels, *depends_on])
    by_folder: dict[Path, set[str]] = {}
    for source in kernels:
        for folder in cache_folders(source):
            by_folder.setdefault(folder, set()).add(Path(source).stem)
    removed = []
    for index, (folder, stems) in enumerate(by_folder.items()):
        try:
            if index == 0:      # the folder numba tries first: stamp it before it fills
                folder.mkdir(parents=True, exist_ok=True)
            elif not folder.is_dir():
                continue
            removed += _remove_stale(folder, stems, digest)
        except OSError:
            continue
    return removed
