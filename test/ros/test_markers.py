"""The viewers' markers (docs/reference/ros-interface.md, Marker), over real DDS.

On a real run of this module (`meteorot run`, the simulator and the
statistics node as separate processes, with a mesh_display_scale and a
comet radius of its own), read back from its bag with an independent reader
(mcap-ros2-support, which decodes with the bag's own message definitions):
each meteoroid's mesh is added once, in its own frame, frame-locked, at the
run's mesh_display_scale, and deleted at the end of its flight; the nucleus
is a sphere of the comet's radius in `comet`; every MarkerArray is the whole
scene in flight (what a late viewer or a seek gets). A run with `markers:
false` publishes none; a subscriber that joins after the run (transient
local, as rviz/meteorot.rviz subscribes) still gets the scenes. The shipped
RViz config and Foxglove layout name the topics and frames the run really
has.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from ros_helpers import HERE, ROOT, load_summary, meteorot_run, run_isolated
from meteorot_ros.bags.reader import bag_info
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import markers as mk
from meteorot_ros.ros import parameters
from meteorot_ros.ros.sim_time import SIM_EPOCH_NS
from meteorot_ros.ros.topics import resolve

ADD, DELETE = 0, 2                      # visualization_msgs/Marker actions
TRIANGLE_LIST, SPHERE = 11, 2
MARKER_TOPIC = resolve(conv.TOPIC_MARKER)


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def read_topics(bag: Path, topics) -> dict:
    """{topic: [decoded message, ...]} in log order, by mcap-ros2-support."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out = {t: [] for t in topics}
    for file in bag_info(bag).files:
        with open(file, "rb") as f:
            for _, channel, _, msg in make_reader(
                    f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                        topics=list(topics)):
                out[channel.topic].append(msg)
    return out


def simulator_params(out: Path) -> dict:
    files = yaml.safe_load((out / "params.yaml").read_text())
    section = next(v for k, v in files.items() if k.endswith("simulator"))
    return {**parameters.defaults("simulator"), **section["ros__parameters"]}


MARKER_RUN_COUNT = 3
MARKER_RUN_SETTINGS = ("--set=simulator.mesh_display_scale=1000.0",
                       "--set=simulator.comet_radius=3000.0")


@pytest.fixture(scope="module")
def marker_run(tmp_path_factory, ros_env, rock_mesh):
    """This module's run: the test population, meshes 1,000 times their size,
    a nucleus of 3 km (not the preset's)."""
    out = tmp_path_factory.mktemp("markers") / "run"
    meteorot_run(out, ros_env, rock_mesh, *MARKER_RUN_SETTINGS, count=MARKER_RUN_COUNT)
    return out


@pytest.fixture(scope="module")
def run_markers(marker_run):
    """(arrays, odometry stamps {id: [ns]}, final-state stamps {id: ns}, params)."""
    out = marker_run
    topics = read_topics(out / "bag", [MARKER_TOPIC, resolve(conv.TOPIC_ODOMETRY),
                                       resolve(conv.TOPIC_FINAL_STATE)])
    odometry = {}
    for o in topics[resolve(conv.TOPIC_ODOMETRY)]:
        odometry.setdefault(conv.meteoroid_id_from_frame(o.child_frame_id), []).append(
            _ns(o.header.stamp))
    ends = {conv.meteoroid_id_from_frame(m.status[0].name): _ns(m.header.stamp)
            for m in topics[resolve(conv.TOPIC_FINAL_STATE)]
            if m.status[0].name.startswith(conv.METEOROID_FRAME_PREFIX)}
    return topics[MARKER_TOPIC], odometry, ends, simulator_params(out)


def test_each_mesh_is_added_once_in_its_frame_and_deleted_after_its_flight(run_markers):
    from meteorot_ros.ros.population_member import integrate_member
    arrays, odometry, ends, params = run_markers
    scale = float(params["mesh_display_scale"])
    assert scale == 1000.0
    assert sorted(ends) == sorted(odometry) == list(range(MARKER_RUN_COUNT))
    for mid in sorted(ends):
        own = [(m.action, m) for a in arrays for m in a.markers
               if m.ns == "meteoroid" and m.id == mid]
        assert [action for action, _ in own] == [ADD, DELETE], mid
        (_, add), (_, delete) = own
        frame = f"meteoroid_{mid}"
        assert add.header.frame_id == delete.header.frame_id == frame
        assert add.type == TRIANGLE_LIST and add.frame_locked
        p, q = add.pose.position, add.pose.orientation
        assert (p.x, p.y, p.z, q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        # at its first sample, gone at its end (stamped at its last odometry)
        assert _ns(add.header.stamp) == odometry[mid][0]
        assert _ns(delete.header.stamp) == odometry[mid][-1] == ends[mid]
        # the points: the true-size decimated mesh (flown again here) times the scale
        vertices, faces = integrate_member(params, mid).mesh
        true = np.asarray(vertices)[np.asarray(faces).reshape(-1)]
        points = np.array([[v.x, v.y, v.z] for v in add.points])
        np.testing.assert_allclose(points, true * scale, rtol=1e-12, atol=0.0)
        assert add.text == f"mesh_display_scale={scale!r}"


def test_the_nucleus_is_a_sphere_of_the_comets_radius_in_comet(run_markers):
    arrays, _, _, params = run_markers
    radius = parameters.comet(params).radius
    assert radius == 3000.0
    first = arrays[0].markers[0]
    assert _ns(first.header.stamp) == SIM_EPOCH_NS  # with the first release
    for array in arrays:                            # in every scene, unchanged
        (nucleus,) = [m for m in array.markers if m.ns == "nucleus"]
        assert nucleus.type == SPHERE and nucleus.action == ADD and nucleus.id == 0
        assert nucleus.header.frame_id == "comet"
        assert (nucleus.scale.x, nucleus.scale.y, nucleus.scale.z) == (2 * radius,) * 3
        assert _ns(nucleus.header.stamp) == SIM_EPOCH_NS


def test_each_array_is_the_whole_scene_at_its_stamp(run_markers, marker_run):
    """What a viewer that joins late, or seeks in a bag, gets: the latest array
    holds every meteoroid in flight at its stamp; and every array published
    was recorded."""
    arrays, odometry, ends, _ = run_markers
    for array in arrays:
        stamp = max(_ns(m.header.stamp) for m in array.markers)
        added = {m.id for m in array.markers if m.ns == "meteoroid" and m.action == ADD}
        deleted = {m.id for m in array.markers if m.ns == "meteoroid" and m.action == DELETE}
        assert added == {i for i in ends if odometry[i][0] <= stamp < ends[i]}
        assert deleted == {i for i in ends if ends[i] == stamp}
    out = marker_run
    published = load_summary(out)["expected"]
    assert published[MARKER_TOPIC] == len(arrays) == bag_info(
        out / "bag").topics[MARKER_TOPIC].message_count


def test_markers_false_publishes_none(tmp_path, ros_env, rock_mesh):
    out = tmp_path / "run"
    meteorot_run(out, ros_env, rock_mesh, "--set=simulator.markers=false", count=1)
    info = bag_info(out / "bag")
    assert MARKER_TOPIC not in info.topics
    assert MARKER_TOPIC not in load_summary(out)["expected"]
    assert resolve(conv.TOPIC_ODOMETRY) in info.topics          # the run did fly


def test_a_late_transient_local_subscriber_gets_the_scenes(tmp_path, ros_env, rock_mesh):
    """A simulator that stays up after its population (exit_when_done false);
    a MarkerArray subscriber created only once the population is complete, with
    the durability rviz/meteorot.rviz asks for, gets every scene published,
    the nucleus first."""
    result = run_isolated([sys.executable, HERE / "scenario_markers.py", rock_mesh],
                          ros_env, timeout=150)
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["published"] == report["transient_local"] > 0
    assert report["first_nucleus_radius"] == parameters.comet(
        parameters.defaults("simulator")).radius
    assert report["meshes_added"] == report["meshes_deleted"] == 2


def test_scene_of_overlapping_flights_repeats_the_meshes_in_flight():
    """MarkerScene alone: with flights that overlap, each array holds every
    mesh still in flight (the cost of a seekable scene), each end one DELETE."""
    mesh = (np.eye(3), np.array([[0, 1, 2]]))
    scene = mk.MarkerScene(nucleus_radius=1000.0, display_scale=10.0)
    assert scene.pending()
    scene.add(1, mesh, 100)
    first = scene.array(100)
    assert [(m.ns, m.id, m.action) for m in first.markers] == [("nucleus", 0, ADD),
                                                                ("meteoroid", 1, ADD)]
    assert not scene.pending()
    scene.add(2, mesh, 200)
    second = scene.array(200)
    assert [(m.ns, m.id, m.action) for m in second.markers] == [
        ("nucleus", 0, ADD), ("meteoroid", 1, ADD), ("meteoroid", 2, ADD)]
    scene.end(1, 300)
    third = scene.array(300)
    assert [(m.ns, m.id, m.action) for m in third.markers] == [
        ("nucleus", 0, ADD), ("meteoroid", 2, ADD), ("meteoroid", 1, DELETE)]
    np.testing.assert_array_equal(mk.true_points(third.markers[1]), np.eye(3))
    assert third.markers[2].header.frame_id == "meteoroid_1"
    with pytest.raises(ValueError, match="mesh_display_scale"):
        mk.mesh_marker(mesh, 3, 0, display_scale=0.0)


def test_mesh_marker_is_the_decimated_mesh_in_its_own_frame():
    """markers.mesh_marker alone: the mesh decimated (5,120 facets to at most
    300), in the body frame, times the display scale; true_points undoes it."""
    import trimesh
    from meteorot_ros.shape_library.meshes import decimate_mesh
    sphere = trimesh.creation.icosphere(subdivisions=4)
    vertices, faces = decimate_mesh(sphere.vertices * 0.005, sphere.faces, 300)
    assert 4 <= len(faces) <= 300
    marker = mk.mesh_marker((vertices, faces), 3, 50 * 10**9, display_scale=1.0e4)
    assert (marker.type, marker.header.frame_id, marker.ns, marker.id) == (
        TRIANGLE_LIST, "meteoroid_3", "meteoroid", 3)
    assert marker.frame_locked and _ns(marker.header.stamp) == 50 * 10**9
    true = vertices[faces.reshape(-1)]
    np.testing.assert_allclose(mk.true_points(marker), true, rtol=1e-15)
    assert np.max(np.linalg.norm(mk.true_points(marker), axis=1)) < 0.0051
    assert mk.display_scale_of(marker) == 1.0e4


# --- the shipped viewer configurations --------------------------------------------------

def test_the_rviz_config_shows_the_runs_frames_and_markers(marker_run):
    out = marker_run
    recorded = bag_info(out / "bag").topics
    config = yaml.safe_load((ROOT / "rviz" / "meteorot.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == conv.COMET_FRAME
    displays = {d["Class"]: d for d in manager["Displays"]}
    marker = displays["rviz_default_plugins/MarkerArray"]
    assert marker["Topic"]["Value"] == MARKER_TOPIC and MARKER_TOPIC in recorded
    assert recorded[MARKER_TOPIC].msgtype == "visualization_msgs/msg/MarkerArray"
    assert marker["Topic"]["Durability Policy"] == "Transient Local"
    assert displays["rviz_default_plugins/TF"]["Enabled"] is True
    view = manager["Views"]["Current"]
    radius = parameters.comet(parameters.defaults("simulator")).radius   # the shipped comet
    # RViz 2 has no far-plane setting: Ogre's far plane lies 100 km (25 Rc of
    # this comet and more) from the camera; the orbit camera keeps the nucleus
    # and its focal point in the sunlit coma well inside it, and a near plane
    # of metres, not RViz's default centimetre, keeps depth precision at km
    assert 25 * radius <= 1.0e5
    focal = view["Focal Point"]
    assert view["Target Frame"] == "<Fixed Frame>"
    assert view["Distance"] + math.hypot(focal["X"], focal["Y"], focal["Z"]) <= 1.0e5
    assert 0 < focal["X"] <= 25 * radius                  # on the Sun's side (+x)
    assert 1.0 <= float(view["Near Clip Distance"]) <= 100.0


def test_the_foxglove_layout_shows_the_runs_topics(marker_run):
    out = marker_run
    recorded = bag_info(out / "bag").topics
    layout = json.loads((ROOT / "foxglove" / "meteorot_layout.json").read_text())
    panels = layout["configById"]
    (three_d,) = [v for k, v in panels.items() if k.startswith("3D!")]
    assert three_d["followTf"] == conv.COMET_FRAME
    assert three_d["scene"]["transforms"]["enablePreloading"] is True
    radius = parameters.comet(parameters.defaults("simulator")).radius   # the shipped comet
    assert three_d["cameraState"]["far"] > 25 * radius + three_d["cameraState"]["distance"]
    assert three_d["topics"][MARKER_TOPIC]["visible"] is True and MARKER_TOPIC in recorded
    (plot,) = [v for k, v in panels.items() if k.startswith("Plot!")]
    paths = [p["value"] for p in plot["paths"]]
    assert any(p.startswith(resolve(conv.TOPIC_FINAL_STATE)) and "spin_frequency" in p
               for p in paths)
    assert all(p["timestampMethod"] == "headerStamp" for p in plot["paths"])
    assert "spin_frequency" in conv._FIELD_TYPES
    summary_topics = [v.get("topicToRender") for k, v in panels.items()
                      if k.startswith("DiagnosticSummary!")]
    assert resolve(conv.TOPIC_SUMMARY) in summary_topics
    assert resolve(conv.TOPIC_SUMMARY) in recorded
    # every panel id in the layout tree has a configuration
    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(
            node["second"])
    assert set(leaves(layout["layout"])) == set(panels)
