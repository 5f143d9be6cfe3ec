"""The package builds with colcon as an ament_python package, as on a ROS install."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
COLCON = Path(sys.executable).with_name("colcon")


def tracked_files():
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                         capture_output=True, text=True, check=True)
    return [line for line in out.stdout.splitlines() if (ROOT / line).is_file()]


@pytest.mark.skipif(not COLCON.exists(), reason="colcon is installed by the test extras")
def test_colcon_build_installs_an_ament_package(tmp_path):
    source = tmp_path / "src" / "meteorot_ros"
    for name in tracked_files():
        target = source / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / name, target)
    env = {**os.environ, "AMENT_PREFIX_PATH": sys.prefix}
    build = subprocess.run([str(COLCON), "build", "--packages-select", "meteorot_ros"],
                           cwd=tmp_path, capture_output=True, text=True, env=env, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix = tmp_path / "install" / "meteorot_ros"
    share = prefix / "share" / "meteorot_ros"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages"
            / "meteorot_ros").is_file()
    assert (share / "package.xml").is_file()
    assert (share / "config").is_dir()
    for script in ("meteorot", "simulator", "statistics"):       # `ros2 run` looks here
        assert (prefix / "lib" / "meteorot_ros" / script).is_file()
    # the installed package finds its share directory through the ament index
    site = next((prefix / "lib").glob("python3*/site-packages"))
    probe = subprocess.run(
        [sys.executable, "-c",
         "from ament_index_python.packages import get_package_share_directory as g;"
         "import meteorot_ros, sys; print(g('meteorot_ros')); print(meteorot_ros.__file__)"],
        cwd=tmp_path, capture_output=True, text=True,
        env={**env, "AMENT_PREFIX_PATH": f"{prefix}:{sys.prefix}", "PYTHONPATH": str(site)})
    assert probe.returncode == 0, probe.stderr
    share_dir, module = probe.stdout.split()
    assert Path(share_dir) == share and Path(module).is_relative_to(site)
