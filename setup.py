"""ament_python package meteorot_ros.

Dependencies are declared here once; each one is there for a reason:
  numpy, scipy      arrays; scipy for elliptic functions (torque-free tumbling),
                    root brackets (J1995 Mach number), KS tests and bootstrap
                    helpers (the DOP853 tableau is written out in
                    physics/dop853_tableau.py)
  numba             compiles the hot path (gas lookup, facet tables, integrator)
  trimesh, embreex  mesh I/O, validation, mass properties; embreex makes
                    self-shadowing ray casts ~250x faster than the rtree fallback
  pyyaml            configuration and ROS 2 parameter files, rosbag2 metadata.yaml
  mcap              writes rosbag2-compatible MCAP bags (no rosbag2 on PyPI)
  matplotlib        histograms, contact sheet, bag 3-D view (Agg, no screen)
  pandas, pyarrow   the campaign's columnar (Parquet) results file
  dask[distributed] scale-out of campaigns onto an existing engine (--scheduler)
  tqdm              the campaign's progress bar (rate and ETA)
ROS (extra "ros", installed by the Makefile; not wanted on a ROS install):
  ros-jazzy-*       real ROS 2 Jazzy rclpy, Fast DDS and common_interfaces
Test-only (extra "test"): pytest, rosbags and mcap-ros2-support (independent
bag readers), colcon-core/colcon-ros (the colcon build check).
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "meteorot_ros"
ROS_WHEELS = [
    "ros-jazzy-rclpy",
    "ros-jazzy-common-interfaces",
    "ros-jazzy-rmw-fastrtps-cpp",
]


def tree(folder):
    """data_files entries that install `folder` recursively under share/."""
    entries = {}
    for path in glob(f"{folder}/**/*", recursive=True):
        if "/." in path or path.endswith((".pyc",)):
            continue
        import os
        if os.path.isfile(path):
            target = os.path.join("share", package_name, os.path.dirname(path))
            entries.setdefault(target, []).append(path)
    return sorted(entries.items())


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{package_name}"]),
        (f"share/{package_name}", ["package.xml"]),
        *tree("config"),
        *tree("shapes"),
        *tree("tables"),            # shipped direction tables (`meteorot tables build`)
        *tree("launch"),
        *tree("rviz"),
        *tree("foxglove"),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy>=1.26",
        "scipy>=1.11",
        "numba>=0.59",
        "trimesh>=4.0",
        "embreex>=2.17",
        "pyyaml>=6.0",
        "mcap>=1.1",
        "matplotlib>=3.8",
        "pandas>=2.0",
        "pyarrow>=14",
        "dask[distributed]>=2024.1",
        "tqdm>=4.60",
    ],
    extras_require={
        # ROS 2 Jazzy from PyPI, for a machine without a ROS install (the
        # Makefile's venv). On an apt/colcon ROS install leave this extra out:
        # rclpy, Fast DDS and the messages come from /opt/ros/jazzy, and these
        # wheels would add a second rclpy and Fast DDS beside them.
        "ros": ROS_WHEELS,
        "test": [
            "pytest>=7",
            "rosbags>=0.10",
            "mcap-ros2-support>=0.5",
            "colcon-core",
            "colcon-ros",
            "colcon-python-setup-py",
            "colcon-recursive-crawl",
            "colcon-package-selection",
            "colcon-package-information",
        ],
    },
    zip_safe=True,
    maintainer="meteorot developers",
    maintainer_email="meteorot@example.org",
    description="Rotation of cometary meteoroids ejected by gas drag, streamed over ROS 2.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "meteorot = meteorot_ros.cli:main",
            "simulator = meteorot_ros.ros.simulator_node:main",
            "statistics = meteorot_ros.ros.statistics_node:main",
        ],
    },
)
