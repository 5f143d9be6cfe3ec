"""Writes test/data/rosdep_keys.json: which rosdep keys exist in ros/rosdistro.

    python test/data/make_rosdep_keys.py ROSDISTRO_GIT_DIR [OUT]

ROSDISTRO_GIT_DIR is a clone (or bare mirror) of github.com/ros/rosdistro;
the keys are read at its HEAD with `git show`: the top-level keys of
rosdep/python.yaml and rosdep/base.yaml, and the released package names of
jazzy/distribution.yaml (ROS packages are rosdep keys too). Only the
CANDIDATES below are recorded, each as present (with the file that defines
it) or absent, together with the commit read. test/test_package_manifest.py
checks package.xml against the file; rerun this after adding a dependency.
"""

import json
import subprocess
import sys
from pathlib import Path

import yaml

# every key package.xml uses, or might (and the names that do not exist)
CANDIDATES = [
    # ROS packages
    "rclpy", "builtin_interfaces", "std_msgs", "geometry_msgs", "nav_msgs",
    "visualization_msgs", "diagnostic_msgs", "rosgraph_msgs", "rcl_interfaces",
    "ament_index_python", "launch", "launch_ros", "tf2_msgs", "rosbag2", "ros2bag",
    "launch_testing", "launch_testing_ros", "sensor_msgs", "std_srvs", "lifecycle_msgs",
    "ros2launch", "rviz2",
    # Python dependencies (setup.py install_requires and the test extra)
    "python3-numpy", "python3-scipy", "python3-numba", "python3-numba-pip",
    "python3-trimesh", "python3-trimesh-pip", "python3-embreex", "python3-embreex-pip",
    "embree", "python3-yaml", "python3-mcap", "python3-mcap-pip", "mcap",
    "python3-matplotlib", "python3-pandas", "python3-pyarrow", "python3-pyarrow-pip",
    "python3-dask", "python3-dask-pip", "python3-distributed", "python3-tqdm",
    "python3-pytest", "python3-rosbags", "python3-rosbags-pip", "mcap-ros2-support",
    "python3-mcap-ros2-support-pip", "python3-colcon-common-extensions",
]


def show(repo: Path, path: str) -> str:
    return subprocess.run(["git", "-C", str(repo), "show", f"HEAD:{path}"], check=True,
                          capture_output=True, text=True).stdout


def main():
    repo = Path(sys.argv[1])
    out = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(__file__).with_name("rosdep_keys.json")
    commit, date = subprocess.run(["git", "-C", str(repo), "log", "-1", "--format=%H %cI"],
                                  check=True, capture_output=True, text=True).stdout.split()
    sources = {}
    for path in ("rosdep/python.yaml", "rosdep/base.yaml"):
        for key in yaml.safe_load(show(repo, path)):
            sources.setdefault(key, path)
    distribution = yaml.safe_load(show(repo, "jazzy/distribution.yaml"))
    for name, entry in distribution["repositories"].items():
        release = entry.get("release")
        if release:
            for package in release.get("packages", [name]):
                sources.setdefault(package, "jazzy/distribution.yaml")
    data = {
        "source": "https://github.com/ros/rosdistro",
        "commit": commit,
        "commit_date": date,
        "read": ["rosdep/python.yaml", "rosdep/base.yaml", "jazzy/distribution.yaml"],
        "present": {key: sources[key] for key in CANDIDATES if key in sources},
        "absent": sorted(key for key in CANDIDATES if key not in sources),
    }
    out.write_text(json.dumps(data, indent=2) + "\n")
    print(f"{out}: {len(data['present'])} present, {len(data['absent'])} absent "
          f"(rosdistro {commit[:12]})")


if __name__ == "__main__":
    main()
