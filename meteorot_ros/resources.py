"""Where the package's data folders (config/, shapes/, tables/) are.

In a source checkout they sit beside the `meteorot_ros` package. An
installed package (pip, colcon) has them in `<prefix>/share/meteorot_ros`
(setup.py's data_files), where <prefix> is the installation's own prefix:
the venv or interpreter prefix of a pip install (`sys.prefix`, or the
user base of `pip install --user`), `install/meteorot_ros` of a colcon
build. That folder is found from where the package itself was imported, so
a pip install works without AMENT_PREFIX_PATH; the ament index (which a
sourced ROS workspace sets up) is asked only when no such folder is there.
"""

from __future__ import annotations

import site
import sys
import sysconfig
from pathlib import Path

PACKAGE_NAME = "meteorot_ros"
# the file that marks a share folder as this package's (setup.py installs it)
SHARE_MARKER = "package.xml"


class ShareDirectoryNotFound(FileNotFoundError):
    """No folder holding the package's config/, shapes/ and tables/: neither a
    source checkout nor an installation's share/meteorot_ros nor the ament
    index has it. str() is one line naming where it looked."""


def _source_root() -> Path | None:
    root = Path(__file__).resolve().parent.parent
    if (root / "package.xml").is_file() and (root / "config").is_dir():
        return root
    return None


def installed_share_candidates() -> list[Path]:
    """The share/meteorot_ros folders an installation of this package may
    have, in order: under each folder above the imported package (a venv,
    a `--prefix` or `--user` install, a colcon install space), then under the
    interpreter's data prefixes."""
    package = Path(__file__).resolve().parent
    prefixes = list(package.parents)
    prefixes += [Path(sysconfig.get_paths()["data"]), Path(sys.prefix)]
    user_base = getattr(site, "USER_BASE", None)
    if user_base:
        prefixes.append(Path(user_base))
    out = []
    for prefix in prefixes:
        folder = prefix / "share" / PACKAGE_NAME
        if folder not in out:
            out.append(folder)
    return out


def _ament_share() -> tuple[Path | None, str]:
    """(the ament index's share folder of the package or None, why not)."""
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE_NAME)), ""
    except Exception as exc:  # PackageNotFoundError, no AMENT_PREFIX_PATH, no ament_index
        return None, str(exc) or type(exc).__name__


def share_directory() -> Path:
    """The folder holding config/, shapes/ and tables/ (source tree first)."""
    source = _source_root()
    if source is not None:
        return source
    candidates = installed_share_candidates()
    for folder in candidates:
        if (folder / SHARE_MARKER).is_file():
            return folder
    ament, why = _ament_share()
    if ament is not None:
        return ament
    raise ShareDirectoryNotFound(
        f"cannot find the {PACKAGE_NAME} share directory: no source checkout, no "
        f"share/{PACKAGE_NAME}/{SHARE_MARKER} in any folder above "
        f"{Path(__file__).resolve().parent} nor in {sys.prefix}, and the ament index "
        f"says: {why}")


def config_directory() -> Path:
    return share_directory() / "config"


def shapes_directory() -> Path:
    return share_directory() / "shapes"


def tables_directory() -> Path:
    """The shipped direction tables (`meteorot tables build`; physics/drag.py)."""
    return share_directory() / "tables"


def table_search_folders() -> tuple[Path, ...]:
    """Read-only folders searched for direction tables before the cache."""
    try:
        return (tables_directory(),)
    except FileNotFoundError:
        return ()
