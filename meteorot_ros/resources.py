"""Where the package's data folders (config/, shapes/, tables/) are.

In a source checkout they sit beside the `meteorot_ros` package; in an
installed package (pip or colcon) they are under the ament share directory.
"""

from __future__ import annotations

from pathlib import Path

PACKAGE_NAME = "meteorot_ros"


def share_directory() -> Path:
    """The folder holding config/ and shapes/ (source tree first)."""
    source_root = Path(__file__).resolve().parent.parent
    if (source_root / "package.xml").is_file() and (source_root / "config").is_dir():
        return source_root
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(PACKAGE_NAME))
    except Exception as exc:  # PackageNotFoundError, or no AMENT_PREFIX_PATH
        raise FileNotFoundError(
            f"cannot find the {PACKAGE_NAME} share directory (no source checkout "
            f"and the ament index says: {exc}); set AMENT_PREFIX_PATH to the "
            f"install prefix") from None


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
