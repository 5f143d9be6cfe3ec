"""A pip install works outside the checkout, without AMENT_PREFIX_PATH.

The package (setup.py, its data files) is copied out of the checkout and
pip-installed with --no-deps into a fresh venv; the venv sees the project
venv's site-packages through a .pth file, which puts them after its own, so
the installed copy of meteorot_ros is the one imported and no dependency is
downloaded. Then the venv's `meteorot` script runs a small campaign from a
folder that is neither the checkout nor the venv, with AMENT_PREFIX_PATH
and PYTHONPATH unset: it reads the shipped shapes and direction tables from
the venv's share/meteorot_ros.
"""

import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
# what setup.py builds from: the package, its data_files and its metadata
PACKAGE_SOURCES = ("setup.py", "setup.cfg", "package.xml", "resource", "meteorot_ros",
                   "config", "shapes", "tables", "launch", "rviz", "foxglove")


def tracked_files():
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", *PACKAGE_SOURCES],
                         cwd=ROOT, capture_output=True, text=True, check=True)
    return [line for line in out.stdout.splitlines() if (ROOT / line).is_file()]


def _builds_wheels_here() -> bool:
    """Whether this interpreter's setuptools makes wheels by itself (bdist_wheel
    is built in from setuptools 70.1, before that it needs the wheel package)."""
    import setuptools
    major, minor = (int(p) for p in setuptools.__version__.split(".")[:2])
    return (major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None


@pytest.fixture(scope="module")
def installed_venv(tmp_path_factory):
    """A fresh venv with this package pip-installed into it (no dependencies)."""
    base = tmp_path_factory.mktemp("pip")
    source = base / "src"
    for name in tracked_files():
        target = source / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = Path(subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True).stdout.strip())
    deps = site / "project_dependencies.pth"
    own_build = _builds_wheels_here()
    if own_build:           # the build imports setuptools from the project venv: no download
        deps.write_text(sysconfig.get_paths()["purelib"] + "\n")
    # else pip's isolated build fetches setuptools from the configured index
    isolation = ["--no-build-isolation"] if own_build else []
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "PIP_REQUIRE_VIRTUALENV")}
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
         "--quiet", *isolation, str(source)],
        cwd=base, capture_output=True, text=True, env=env, timeout=600)
    assert install.returncode == 0, install.stdout + install.stderr
    deps.write_text(sysconfig.get_paths()["purelib"] + "\n")
    return venv, env


def test_the_installed_package_finds_its_share_directory_without_ament(installed_venv,
                                                                       tmp_path):
    venv, env = installed_venv
    probe = subprocess.run(
        [str(venv / "bin" / "python"), "-c",
         "import meteorot_ros, meteorot_ros.resources as r;"
         "print(meteorot_ros.__file__); print(r.share_directory())"],
        cwd=tmp_path, capture_output=True, text=True, env=env, timeout=120)
    assert probe.returncode == 0, probe.stderr
    module, share = probe.stdout.split()
    assert Path(module).is_relative_to(venv) and not Path(module).is_relative_to(ROOT)
    assert Path(share) == venv / "share" / "meteorot_ros"
    assert sorted(p.name for p in Path(share).glob("tables/*.npy")) == sorted(
        p.name for p in (ROOT / "tables").glob("*.npy"))


def test_a_campaign_runs_from_another_folder(installed_venv, tmp_path):
    venv, env = installed_venv
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "small.yaml").write_text(yaml.safe_dump({
        "name": "outside", "seed": 3, "per_config": 1, "gas_models": ["M2002-050"],
        "interactions": ["diffuse"], "sizes": [0.1], "shapes": {"sets": ["clay"]},
        # DOP853 all the way: the fewest kernels for the fresh install to compile
        "integrator": {"outer_radius": 3.0, "method": "dop853"},
        "statistics": {"bootstrap": 10}}))
    cache = tmp_path / "cache"
    cache.mkdir()
    run = subprocess.run(
        [str(venv / "bin" / "meteorot"), "campaign", "small.yaml", "--no-progress",
         "--no-report", "--out", "result"],
        cwd=elsewhere, capture_output=True, text=True, timeout=600,
        env={**env, "METEOROT_CACHE": str(cache)})
    assert run.returncode == 0, run.stdout + run.stderr
    assert "campaign outside: 1/1 meteoroids in result" in run.stdout
    assert len(list((elsewhere / "result" / "results.parquet").glob("part-*.parquet"))) >= 1
    # the flights used the shipped tables in the venv's share/: none was built
    assert not list(cache.rglob("*.npy"))
