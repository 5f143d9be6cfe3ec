"""The shape library: shipped meshes, manifest, generator, statistics, CLI."""

from __future__ import annotations

import argparse
import json
import struct

import numpy as np
import pytest
import trimesh

from meteorot_ros import resources
from meteorot_ros.cli import shapes as shapes_cli
from meteorot_ros.shape_library import generator as gen
from meteorot_ros.shape_library import library
from meteorot_ros.shape_library import sets as shapes
from meteorot_ros.physics.body import MeshError, body_from_mesh, load_body, read_mesh, validate_mesh

LIBRARY = resources.shapes_directory()


@pytest.fixture(scope="module")
def manifest():
    return shapes.read_manifest()


@pytest.fixture(scope="module")
def meshes():
    return {path: read_mesh(path) for paths in shapes.shape_sets().values() for path in paths}


def run_cli(*argv):
    parser = argparse.ArgumentParser(prog="meteorot")
    shapes_cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(list(argv))
    return args.func(args)


# -- the shipped library ----------------------------------------------------

def test_library_has_three_sets_of_twelve_compact_meshes():
    sets = shapes.shape_sets()
    assert list(sets) == ["fragments", "gravel", "clay"]
    for name, paths in sets.items():
        assert len(paths) == 12
        assert all(p.suffix == ".ply" and p.parent.name == name for p in paths)
        for p in paths:
            assert p.read_bytes().startswith(b"ply\nformat binary_little_endian 1.0\n")
            assert p.stat().st_size < 200_000


def test_every_shipped_mesh_is_a_valid_closed_embedded_body(meshes):
    for path, mesh in meshes.items():
        validate_mesh(mesh, str(path))
        assert mesh.is_volume, path
        assert 3500 <= len(mesh.faces) <= 35000, path
        assert shapes.self_intersections(mesh) == 0, path
        body = load_body(path, 0.01)
        assert body.facet_count == len(mesh.faces)
        assert body.shape_set == path.parent.name
        assert np.isclose(body.trimesh().volume, np.pi * 0.01 ** 3 / 6.0, rtol=1e-9)


def test_manifest_lists_exactly_the_files_with_matching_hashes(manifest, meshes):
    assert shapes.manifest_mismatches(manifest) == []
    assert {manifest.path(r) for r in manifest.shapes} == set(meshes)
    assert manifest.seed == gen.DEFAULT_SEED and manifest.directions == 300
    for record in manifest.shapes:
        mesh = meshes[manifest.path(record)]
        stats = shapes.shape_statistics(mesh)
        assert record.facets == stats.facets
        assert record.volume_cm3 == pytest.approx(stats.volume, rel=1e-5)
        assert record.b_over_a == pytest.approx(stats.b_over_a, abs=1e-4)
        assert record.c_over_a == pytest.approx(stats.c_over_a, abs=1e-4)
        assert record.convexity == pytest.approx(stats.convexity, abs=1e-4)
        assert record.crease_index == pytest.approx(stats.crease_index, rel=1e-3, abs=1e-4)
        assert record.planar_fraction == pytest.approx(stats.planar_fraction, abs=1e-4)
        assert record.sha256 == shapes.file_sha256(manifest.path(record))


def test_manifest_asymmetries_recompute_from_the_files(manifest):
    # one shape per set, all four asymmetries, with the core's facet sum
    for name in ("fragments", "gravel", "clay"):
        record = manifest.records(name)[0]
        fresh = shapes.describe_shape(manifest.path(record), shape_set=name,
                                      root=manifest.directory)
        for key, value in fresh["asymmetry"].items():
            assert value == pytest.approx(record.asymmetry[key], rel=1e-3), (record.file, key)
        for key, value in fresh["windmill"].items():
            assert value == pytest.approx(record.windmill[key], rel=1e-3), (record.file, key)


def test_manifest_mismatch_is_detected(tmp_path, manifest):
    copy = tmp_path / "lib"
    (copy / "gravel").mkdir(parents=True)
    data = json.loads((LIBRARY / shapes.MANIFEST_NAME).read_text())
    data["shapes"] = [r for r in data["shapes"] if r["set"] == "gravel"]
    data["sets"] = {"gravel": data["sets"]["gravel"]}
    for r in data["shapes"]:
        (copy / r["file"]).write_bytes((LIBRARY / r["file"]).read_bytes())
    (copy / shapes.MANIFEST_NAME).write_text(json.dumps(data))
    assert shapes.manifest_mismatches(shapes.read_manifest(copy)) == []
    # tamper with one file, add an unlisted one, remove a listed one
    target = copy / "gravel" / "gravel_03.ply"
    raw = bytearray(target.read_bytes())
    raw[-20] ^= 0x01
    target.write_bytes(bytes(raw))
    (copy / "gravel" / "extra.ply").write_bytes((LIBRARY / "gravel" / "gravel_01.ply").read_bytes())
    (copy / "gravel" / "gravel_05.ply").unlink()
    problems = shapes.manifest_mismatches(shapes.read_manifest(copy))
    assert any("gravel_03.ply: sha256 differs" in p for p in problems)
    assert any("extra.ply: on disk but not in the manifest" in p for p in problems)
    assert any("gravel_05.ply: in the manifest but missing" in p for p in problems)


# -- the generator -----------------------------------------------------------

def test_generator_reproduces_the_committed_files_byte_for_byte(manifest):
    raw = json.loads((LIBRARY / shapes.MANIFEST_NAME).read_text())
    irregularity = raw["irregularity"]["value"]
    candidates = {r["name"]: r["candidate"] for r in raw["shapes"]}
    for name, index in (("fragments", 3), ("gravel", 7), ("clay", 10)):
        candidate = candidates[f"{name}_{index + 1:02d}"]
        shape = gen.generate_shape(name, index, manifest.seed, irregularity, candidate)
        again = gen.generate_shape(name, index, manifest.seed, irregularity, candidate)
        path = LIBRARY / name / f"{shape.name}.ply"
        comment = library.shape_comment(shape, manifest.seed, irregularity, candidate)
        data = gen.ply_bytes(shape.vertices, shape.faces, comment)
        assert data == gen.ply_bytes(again.vertices, again.faces, comment)
        assert data == path.read_bytes(), path
        # the selection's measure of the kept candidate is the manifest's
        record = next(r for r in raw["shapes"] if r["name"] == shape.name)
        if candidate < library.CANDIDATES:     # W was measured on it (gravel_08 is candidate 6)
            assert library.selection_windmill(shape) == pytest.approx(
                record["selection_windmill"], rel=1e-5)
        else:
            assert name in library.RUN_MATCHED and "selection_windmill" not in record
        if name == "gravel":
            # and its standard spin (one shape: a standard run is 96 flights, ~4 s)
            assert library.shape_standard_spin(shape) == pytest.approx(
                record["standard_spin"], rel=1e-5)
    other = gen.generate_shape("gravel", 7, manifest.seed + 1)
    assert not np.array_equal(other.vertices, gen.generate_shape("gravel", 7, manifest.seed).vertices)
    assert not np.array_equal(gen.generate_shape("gravel", 7, manifest.seed, candidate=1).vertices,
                              gen.generate_shape("gravel", 7, manifest.seed).vertices)


@pytest.mark.slow
def test_whole_library_regenerates_byte_for_byte(tmp_path, manifest):
    raw = json.loads((LIBRARY / shapes.MANIFEST_NAME).read_text())
    out = library.write_library(tmp_path, manifest.seed,
                                irregularity=raw["irregularity"]["value"],
                                candidate_runs=LIBRARY / "candidate_runs.jsonl")
    assert out.read_bytes() == (LIBRARY / shapes.MANIFEST_NAME).read_bytes()
    for record in manifest.shapes:
        assert (tmp_path / record.file).read_bytes() == manifest.path(record).read_bytes()


def test_generator_refuses_bad_arguments():
    with pytest.raises(ValueError, match="unknown shape set"):
        gen.generate_shape("basalt", 0)
    with pytest.raises(ValueError, match="irregularity must be in"):
        gen.generate_shape("gravel", 0, irregularity=-0.5)
    with pytest.raises(ValueError, match="candidate must be"):
        gen.generate_shape("gravel", 0, candidate=-1)
    with pytest.raises(ValueError, match="shape index"):
        gen.generate_shape("gravel", 12)
    with pytest.raises(ValueError, match="seed"):
        gen.generate_shape("gravel", 0, -1)


def test_geodesic_sphere_is_a_closed_outward_sphere():
    vertices, faces = gen.geodesic_sphere(5)
    assert len(faces) == 20 * 25 and len(vertices) == 10 * 25 + 2
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert np.allclose(np.linalg.norm(vertices, axis=1), 1.0)


def test_bisection_keeps_a_polytope_exact_and_conforming():
    box = trimesh.creation.box([2.0, 1.0, 0.5])
    vertices, faces = gen.bisect_to(np.asarray(box.vertices), np.asarray(box.faces), 1000)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert len(faces) == 1000
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(1.0, rel=1e-12)
    # every facet still lies on one of the six face planes
    normals = np.round(mesh.face_normals, 12)
    assert len(np.unique(normals, axis=0)) == 6
    assert len(mesh.vertices) == len(np.unique(np.round(vertices, 12), axis=0))


# -- each set's character ------------------------------------------------------

def test_every_shape_lies_in_its_sets_declared_ranges(manifest):
    assert shapes.range_violations(manifest) == []


def test_declared_ranges_express_each_sets_character(manifest):
    ranges = {name: manifest.sets[name]["ranges"] for name in ("fragments", "gravel", "clay")}
    assert ranges["gravel"]["convexity"][0] >= 0.955
    # clay is clearly less convex than any gravel or fragment
    assert ranges["clay"]["convexity"][1] < min(ranges["gravel"]["convexity"][0],
                                                ranges["fragments"]["convexity"][0])
    # fragments: sharp edges (gravel has only the rims of its flat spots) between
    # planar faces (gravel has a few flat spots, clay fewer)
    assert ranges["fragments"]["crease_index"][0] > 1.5 * ranges["gravel"]["crease_index"][1]
    assert ranges["fragments"]["planar_fraction"][0] >= ranges["gravel"]["planar_fraction"][1]
    assert ranges["fragments"]["planar_fraction"][0] > ranges["clay"]["planar_fraction"][1]
    # measured, not only declared
    records = {name: manifest.records(name) for name in ranges}
    assert max(r.convexity for r in records["clay"]) < min(r.convexity for r in records["fragments"])
    assert min(r.convexity for r in records["fragments"]) < 0.975  # some are non-convex chips
    b = [r.b_over_a for r in manifest.shapes]
    c = [r.c_over_a for r in manifest.shapes]
    assert min(b) < 0.55 and max(b) > 0.85
    assert min(c) < 0.35 and max(c) > 0.75


def test_statistics_of_reference_solids():
    cube = trimesh.creation.box([1.0, 1.0, 1.0]).subdivide().subdivide()
    assert shapes.convexity(cube) == pytest.approx(1.0)
    assert shapes.crease_index(cube) == pytest.approx(12.0 / np.sqrt(6.0))
    assert shapes.planar_fraction(cube) > 0.5
    vertices, faces = gen.geodesic_sphere(12)
    ellipsoid = trimesh.Trimesh(vertices * [1.0, 0.6, 0.3], faces, process=False)
    b, c = shapes.axis_ratios(ellipsoid)
    assert b == pytest.approx(0.6, abs=0.01) and c == pytest.approx(0.3, abs=0.01)
    assert shapes.crease_index(trimesh.Trimesh(vertices, faces)) == 0.0
    assert shapes.planar_fraction(trimesh.Trimesh(vertices, faces)) == 0.0


# -- asymmetry -----------------------------------------------------------------

def test_asymmetry_clearly_nonzero_for_every_shape(manifest):
    for record in manifest.shapes:
        assert set(record.asymmetry) == set(shapes.ASYMMETRY_KEYS)
        assert min(record.asymmetry.values()) >= shapes.ASYMMETRY_MIN >= 0.01, record.file


def test_asymmetry_near_zero_for_centred_symmetric_controls():
    vertices, faces = gen.geodesic_sphere(16)
    sphere = body_from_mesh(trimesh.Trimesh(vertices, faces), 1.0)
    block = body_from_mesh(trimesh.creation.box([2.0, 1.4, 0.8]).subdivide().subdivide(), 1.0)
    for body in (sphere, block):
        values = shapes.asymmetries(body, directions=60)
        assert max(values.values()) < 1e-4, values
    # and a shipped shape, same directions: clearly larger
    clay = load_body(LIBRARY / "clay" / "clay_01.ply", 1.0)
    assert shapes.asymmetry(clay, "diffuse", True, directions=60) > 0.01


# -- self-intersection and user folders ---------------------------------------

def _overlapping_spheres():
    a = trimesh.creation.icosphere(subdivisions=2)
    b = trimesh.creation.icosphere(subdivisions=2)
    # a generic offset and rotation: no edge passes exactly through another
    b.apply_transform(trimesh.transformations.rotation_matrix(0.4, [0.3, 0.5, 0.8]))
    b.apply_translation([0.8, 0.13, 0.07])
    return trimesh.util.concatenate([a, b])


def test_self_intersection_detector():
    crossed = _overlapping_spheres()
    assert crossed.is_watertight and crossed.is_winding_consistent and crossed.volume > 0
    assert shapes.self_intersections(crossed) > 0
    apart = _overlapping_spheres()
    apart.vertices[len(apart.vertices) // 2:] += [3.0, 0.0, 0.0]
    assert shapes.self_intersections(apart) == 0
    # a dent pushed through the far side of a sphere
    poked = trimesh.creation.icosphere(subdivisions=3)
    top = int(np.argmax(poked.vertices[:, 2]))
    poked.vertices[top] = [0.05, 0.07, -1.3]
    assert shapes.self_intersections(poked) > 0


def _write_binary_stl(path, triangles):
    with open(path, "wb") as handle:
        handle.write(b"\0" * 80 + struct.pack("<I", len(triangles)))
        for tri in triangles:
            handle.write(struct.pack("<12fH", 0, 0, 0, *np.ravel(tri), 0))


def _user_folder(tmp_path):
    root = tmp_path / "scans"
    (root / "basalt").mkdir(parents=True)
    (root / "pumice").mkdir()
    good = read_mesh(LIBRARY / "fragments" / "fragments_02.ply")
    good.export(root / "basalt" / "good.stl")
    trimesh.creation.icosphere(subdivisions=3).export(root / "pumice" / "round.obj")
    (root / "basalt" / "notes.txt").write_text("not a mesh, ignored")
    return root, good


def test_user_folder_of_good_meshes_is_accepted(tmp_path):
    root, _ = _user_folder(tmp_path)
    sets = shapes.validate_shape_sets(root)
    assert {k: [p.name for p in v] for k, v in sets.items()} == {
        "basalt": ["good.stl"], "pumice": ["round.obj"]}
    bodies = shapes.load_bodies(root, 0.01, sets=["pumice"])
    assert bodies["pumice"][0].shape_set == "pumice"


def test_user_folder_bad_files_refused_naming_file_and_defect(tmp_path):
    root, good = _user_folder(tmp_path)
    open_mesh = good.copy()
    open_mesh.update_faces(np.arange(len(open_mesh.faces)) != 0)
    _write_binary_stl(root / "basalt" / "open.stl", open_mesh.triangles)
    inverted = good.copy()
    inverted.invert()
    _write_binary_stl(root / "basalt" / "inverted.stl", inverted.triangles)
    _write_binary_stl(root / "basalt" / "crossed.stl", _overlapping_spheres().triangles)
    (root / "pumice" / "garbage.ply").write_bytes(b"ply\nthis is not a mesh\n")
    with pytest.raises(MeshError) as error:
        shapes.validate_shape_sets(root)
    message = str(error.value)
    assert "4 bad shape files" in message
    assert "open.stl: not closed" in message
    assert "inverted.stl: facets point inward" in message
    assert "crossed.stl: self-intersecting" in message
    assert "garbage.ply: cannot be read" in message
    assert "good.stl" not in message and "round.obj" not in message
    with pytest.raises(MeshError, match="crossed.stl: self-intersecting"):
        shapes.check_mesh_file(root / "basalt" / "crossed.stl")


def test_empty_or_missing_folder_refused(tmp_path):
    with pytest.raises(MeshError, match="no such directory"):
        shapes.shape_sets(tmp_path / "nowhere")
    (tmp_path / "set").mkdir()
    (tmp_path / "set" / "readme.md").write_text("x")
    with pytest.raises(MeshError, match="no subfolder holds a mesh"):
        shapes.shape_sets(tmp_path)


# -- command line and contact sheet ---------------------------------------------

def test_cli_check_and_render_on_a_user_folder(tmp_path, capsys):
    root, _ = _user_folder(tmp_path)
    assert run_cli("shapes", "check", "--shapes", str(root)) == 0
    assert "good.stl" in capsys.readouterr().out
    out = tmp_path / "sheet.png"
    assert run_cli("shapes", "render", "--shapes", str(root), "--out", str(out)) == 0
    assert out.read_bytes().startswith(b"\x89PNG\r\n\x1a\n")
    _write_binary_stl(root / "pumice" / "crossed.stl", _overlapping_spheres().triangles)
    with pytest.raises(MeshError, match="crossed.stl: self-intersecting"):
        run_cli("shapes", "check", "--shapes", str(root))


def test_cli_is_registered_and_shapes_option_is_shared():
    from meteorot_ros import cli
    assert "shapes" in cli.SUBCOMMAND_MODULES
    parser = argparse.ArgumentParser()
    shapes_cli.add_shapes_argument(parser)
    assert shapes_cli.shapes_argument(parser.parse_args([])) == LIBRARY
    assert str(shapes_cli.shapes_argument(parser.parse_args(["--shapes", "x"]))) == "x"


def test_contact_sheet_is_committed_and_documented():
    sheet = LIBRARY / shapes.CONTACT_SHEET_NAME
    data = sheet.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n")
    width, height = struct.unpack(">II", data[16:24])
    assert width > 1200 and height > 400 and width > 2.5 * height  # 3 rows of 12
    readme = (LIBRARY / "README.md").read_text()
    assert "contact_sheet.png" in readme
    for name in ("fragments", "gravel", "clay"):
        assert name in readme and manifest_description(name) != ""


def manifest_description(name):
    return json.loads((LIBRARY / shapes.MANIFEST_NAME).read_text())["sets"][name]["description"]
