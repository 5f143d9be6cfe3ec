"""meteorot_ros.bags.message_definitions: .msg text, dependencies, RIHS01 hashes."""

import json
import sys
from pathlib import Path

import pytest

from meteorot_ros.bags import message_definitions as md

SHARE = Path(sys.prefix) / "share"
SEP = "=" * 80


def msg_text(pkg, name):
    return (SHARE / pkg / "msg" / f"{name}.msg").read_text()


def installed_json_types():
    out = []
    for path in sorted(SHARE.glob("*/msg/*.json")):
        out.append(f"{path.parts[-3]}/msg/{path.stem}")
    return out


def test_normalize_and_short_names():
    assert md.normalize_msgtype("geometry_msgs/Pose") == "geometry_msgs/msg/Pose"
    assert md.normalize_msgtype("geometry_msgs/msg/Pose") == "geometry_msgs/msg/Pose"
    assert md.short_msgtype("geometry_msgs/msg/Pose") == "geometry_msgs/Pose"
    for bad in ("Pose", "geometry_msgs/srv/Pose", "a/b/c/d", "", "1pkg/Type"):
        with pytest.raises(md.MessageDefinitionError, match="message type"):
            md.normalize_msgtype(bad)


def test_pose_stamped_definition_is_text_then_dependencies_depth_first():
    expected = (
        msg_text("geometry_msgs", "PoseStamped")
        + f"\n{SEP}\nMSG: std_msgs/Header\n" + msg_text("std_msgs", "Header")
        + f"\n{SEP}\nMSG: builtin_interfaces/Time\n" + msg_text("builtin_interfaces", "Time")
        + f"\n{SEP}\nMSG: geometry_msgs/Pose\n" + msg_text("geometry_msgs", "Pose")
        + f"\n{SEP}\nMSG: geometry_msgs/Point\n" + msg_text("geometry_msgs", "Point")
        + f"\n{SEP}\nMSG: geometry_msgs/Quaternion\n" + msg_text("geometry_msgs", "Quaternion")
    )
    assert md.message_definition("geometry_msgs/msg/PoseStamped") == expected
    assert md.message_definition("geometry_msgs/PoseStamped") == expected


def test_marker_resolves_same_package_short_names_and_each_dependency_once():
    deps = md.dependencies("visualization_msgs/msg/Marker")
    assert len(deps) == len(set(deps))
    for needed in ("visualization_msgs/msg/UVCoordinate", "visualization_msgs/msg/MeshFile",
                   "sensor_msgs/msg/CompressedImage", "std_msgs/msg/ColorRGBA",
                   "builtin_interfaces/msg/Duration", "builtin_interfaces/msg/Time",
                   "geometry_msgs/msg/Point"):
        assert needed in deps
    text = md.message_definition("visualization_msgs/msg/Marker")
    assert text.count("MSG: builtin_interfaces/Time\n") == 1
    assert text.count(f"{SEP}\n") == len(deps)


def test_synthetic_package_parses_every_field_form(tmp_path):
    msg = tmp_path / "share" / "demo_msgs" / "msg"
    msg.mkdir(parents=True)
    (msg / "Inner.msg").write_text("float64 x\n")
    (msg / "Outer.msg").write_text(
        "# a comment line\n"
        "Header header  # the legacy short Header\n"
        "uint8 MODE_A=1\n"
        "string NAME = hello\n"
        "int32[] unbounded\n"
        "int32[3] fixed\n"
        "int32[<=4] bounded\n"
        "string<=10 short_text\n"
        "string<=5[<=2] short_texts\n"
        "Inner inner\n"
        "demo_msgs/Inner[2] inners\n"
        "float64 with_default 1.5\n"
        "char c\n"
        "byte b\n"
        "bool flag\n")
    std = tmp_path / "share" / "std_msgs" / "msg"
    std.mkdir(parents=True)
    (std / "Header.msg").write_text("builtin_interfaces/Time stamp\nstring frame_id\n")
    bi = tmp_path / "share" / "builtin_interfaces" / "msg"
    bi.mkdir(parents=True)
    (bi / "Time.msg").write_text("int32 sec\nuint32 nanosec\n")

    spec = md.load_spec("demo_msgs/Outer", prefixes=[tmp_path])
    assert [c[1] for c in spec.constants] == ["MODE_A", "NAME"]
    fields = {f.name: f for f in spec.fields}
    assert fields["header"].base == "std_msgs/msg/Header"
    assert fields["unbounded"].array == "" and fields["fixed"].array == "3"
    assert fields["bounded"].array == "<=4"
    assert fields["short_text"].string_bound == 10
    assert fields["short_texts"].string_bound == 5 and fields["short_texts"].array == "<=2"
    assert fields["inner"].base == "demo_msgs/msg/Inner"
    assert fields["inners"].base == "demo_msgs/msg/Inner" and fields["inners"].array == "2"
    assert md.dependencies("demo_msgs/Outer", prefixes=[tmp_path]) == (
        "std_msgs/msg/Header", "builtin_interfaces/msg/Time", "demo_msgs/msg/Inner")
    text = md.message_definition("demo_msgs/Outer", prefixes=[tmp_path])
    assert text.startswith((msg / "Outer.msg").read_text() + f"\n{SEP}\nMSG: std_msgs/Header\n")
    assert text.endswith(f"\n{SEP}\nMSG: demo_msgs/Inner\nfloat64 x\n")

    desc = md.type_description("demo_msgs/Outer", prefixes=[tmp_path])
    types = {f["name"]: f["type"] for f in desc["type_description"]["fields"]}
    assert types["unbounded"]["type_id"] == 6 + 144
    assert types["fixed"] == {"type_id": 6 + 48, "capacity": 3, "string_capacity": 0,
                              "nested_type_name": ""}
    assert types["bounded"]["type_id"] == 6 + 96 and types["bounded"]["capacity"] == 4
    assert types["short_text"] == {"type_id": 21, "capacity": 0, "string_capacity": 10,
                                   "nested_type_name": ""}
    assert types["short_texts"]["type_id"] == 21 + 96
    assert types["inners"]["nested_type_name"] == "demo_msgs/msg/Inner"
    assert types["c"]["type_id"] == 3 and types["b"]["type_id"] == 16
    assert [d["type_name"] for d in desc["referenced_type_descriptions"]] == sorted(
        ["std_msgs/msg/Header", "builtin_interfaces/msg/Time", "demo_msgs/msg/Inner"])
    # no installed .json here: the hash is computed, and is stable
    h = md.type_hash("demo_msgs/Outer", prefixes=[tmp_path])
    assert h.startswith("RIHS01_") and len(h) == 7 + 64
    assert h == md.compute_type_hash(desc)


def test_errors_name_the_type_and_the_line(tmp_path):
    with pytest.raises(md.MessageDefinitionError, match="nonexistent_msgs/msg/Nope"):
        md.message_definition("nonexistent_msgs/msg/Nope")
    msg = tmp_path / "share" / "bad_msgs" / "msg"
    msg.mkdir(parents=True)
    (msg / "Bad.msg").write_text("float64 ok\nint32[x] broken\n")
    with pytest.raises(md.MessageDefinitionError, match=r"bad_msgs/msg/Bad line 2"):
        md.load_spec("bad_msgs/Bad", prefixes=[tmp_path])
    (msg / "Dangling.msg").write_text("Missing thing\n")
    with pytest.raises(md.MessageDefinitionError, match="bad_msgs/msg/Missing"):
        md.message_definition("bad_msgs/Dangling", prefixes=[tmp_path])


def test_ament_prefix_path_is_searched(tmp_path, monkeypatch):
    msg = tmp_path / "share" / "only_here_msgs" / "msg"
    msg.mkdir(parents=True)
    (msg / "Thing.msg").write_text("uint8 v\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    assert md.ament_prefixes() == (tmp_path, Path(sys.prefix))
    assert md.message_definition("only_here_msgs/Thing") == "uint8 v\n"
    # sys.prefix is searched last even when AMENT_PREFIX_PATH omits it
    assert md.message_definition("std_msgs/msg/Empty") == msg_text("std_msgs", "Empty")
    with pytest.raises(md.MessageDefinitionError, match="only_here_msgs"):
        md.message_definition("only_here_msgs/Thing", prefixes=[sys.prefix])
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert md.ament_prefixes() == (Path(sys.prefix),)


def test_computed_hashes_equal_every_installed_type_description():
    types = installed_json_types()
    assert len(types) > 100            # common_interfaces is installed
    for msgtype in types:
        pkg, _, name = msgtype.split("/")
        data = json.loads((SHARE / pkg / "msg" / f"{name}.json").read_text())
        want = next(e["hash_string"] for e in data["type_hashes"]
                    if e["type_name"] == msgtype)
        assert md.compute_type_hash(md.type_description(msgtype)) == want, msgtype
        assert md.type_hash(msgtype) == want, msgtype


def test_known_hash_of_pose_stamped():
    # the hash rosidl generated for Jazzy (share/geometry_msgs/msg/PoseStamped.json)
    assert md.type_hash("geometry_msgs/msg/PoseStamped") == (
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")
