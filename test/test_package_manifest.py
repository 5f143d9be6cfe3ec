"""package.xml and setup.py as a ROS user installs them (issue 13, item 4).

`rosdep install` resolves every key of package.xml or fails, so each key must
exist in ros/rosdistro (rosdep/python.yaml, rosdep/base.yaml, or a released
Jazzy package): test/data/rosdep_keys.json records which keys do, read at a
named rosdistro commit by test/data/make_rosdep_keys.py. And `pip install .`
on an apt ROS install must not pull the ros-jazzy-* wheels (a second rclpy
and Fast DDS): they are the extra "ros", which the Makefile's venv installs.
"""

import json
import re
import runpy
import xml.etree.ElementTree as ET
from pathlib import Path
from unittest import mock

ROOT = Path(__file__).resolve().parent.parent
KEYS = json.loads((ROOT / "test" / "data" / "rosdep_keys.json").read_text())
DEPEND_TAGS = ("depend", "build_depend", "build_export_depend", "exec_depend",
               "test_depend", "buildtool_depend", "doc_depend")


def setup_arguments() -> dict:
    captured = {}
    with mock.patch("setuptools.setup", lambda **kw: captured.update(kw)):
        runpy.run_path(str(ROOT / "setup.py"), run_name="__main__")
    return captured


def package_keys() -> list[str]:
    root = ET.parse(ROOT / "package.xml").getroot()
    return [e.text.strip() for tag in DEPEND_TAGS for e in root.iter(tag)]


def test_every_package_xml_key_exists_in_rosdep():
    keys = package_keys()
    assert "rclpy" in keys and "python3-numpy" in keys
    unknown = [k for k in keys if k not in KEYS["present"]]
    assert not unknown, (f"package.xml keys not in rosdistro {KEYS['commit'][:12]} "
                         f"(test/data/rosdep_keys.json): {unknown}; known absent: "
                         f"{[k for k in unknown if k in KEYS['absent']]}")
    assert "python3-mcap-pip" in KEYS["absent"]          # the key that broke rosdep


def test_the_record_names_the_rosdistro_commit():
    assert re.fullmatch(r"[0-9a-f]{40}", KEYS["commit"])
    assert not set(KEYS["present"]) & set(KEYS["absent"])


def test_install_requires_has_no_ros_wheels():
    args = setup_arguments()
    requires = args["install_requires"]
    assert not [r for r in requires if r.lower().startswith(("ros-", "ros_"))], requires
    ros = args["extras_require"]["ros"]
    assert {"ros-jazzy-rclpy", "ros-jazzy-common-interfaces",
            "ros-jazzy-rmw-fastrtps-cpp"} <= set(ros)
    assert all(r.startswith("ros-jazzy-") for r in ros)


def test_makefile_installs_the_ros_and_test_extras():
    makefile = (ROOT / "Makefile").read_text()
    assert 'pip install --quiet -c constraints.txt ".[ros,test]"' in makefile
    # the pins name installable versions of packages setup.py declares
    pins = [line.split("==") for line in (ROOT / "constraints.txt").read_text().splitlines()
            if line.strip() and not line.startswith("#")]
    assert pins and all(len(pin) == 2 and pin[1] for pin in pins)
    declared = {r.split(">")[0].split("[")[0].lower() for r in setup_arguments()["install_requires"]}
    assert {name.lower() for name, _ in pins} - declared <= {"llvmlite"}   # numba's compiler
