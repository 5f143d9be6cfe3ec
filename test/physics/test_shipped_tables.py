"""The direction tables shipped in tables/ (issue 13, item 8).

They are package data found before the cache, so they must be exactly what
a fresh build by the current code gives: `meteorot tables build` writes them,
and a table's file name holds its whole key (mesh hash, resolution, shadowing,
TABLE_VERSION, digest of the table-building code). One table serves every
size: it is built from the body at D = 1 m.
"""

import hashlib
import io
import json

import numpy as np
import pytest

from meteorot_ros.physics import drag
from meteorot_ros.physics.body import body_from_mesh, load_body
from meteorot_ros.resources import shapes_directory, tables_directory
from meteorot_ros.shape_library.reference_bodies import box_mesh

TABLES = tables_directory()
MANIFEST = json.loads((TABLES / "manifest.json").read_text())
# the cheapest shapes first (fewest facets, then name)
BY_COST = sorted(MANIFEST["tables"], key=lambda e: (e["facets"], e["shape"]))


def fresh_bytes(entry) -> bytes:
    body = load_body(shapes_directory() / entry["shape"], 0.01)
    table = drag.DirectionTable.build(body, entry["shadowing"], entry["resolution"])
    buffer = io.BytesIO()
    np.save(buffer, table.values, allow_pickle=False)
    return buffer.getvalue()


def test_every_library_shape_has_a_current_shipped_table():
    assert MANIFEST["table_build_digest"] == drag.table_build_digest(), (
        "the table-building code changed: run `meteorot tables build`")
    assert MANIFEST["table_version"] == drag.TABLE_VERSION
    shapes = sorted(p.relative_to(shapes_directory()).as_posix()
                    for p in shapes_directory().glob("*/*.ply"))
    assert sorted(e["shape"] for e in MANIFEST["tables"]) == shapes and len(shapes) == 36
    for entry in MANIFEST["tables"]:
        body = load_body(shapes_directory() / entry["shape"], 0.01)
        name = drag.table_file_name(body.content_hash, True, drag.DEFAULT_TABLE_RESOLUTION)
        assert entry["file"] == name
        assert hashlib.sha256((TABLES / name).read_bytes()).hexdigest() == entry["sha256"]
    assert sorted(p.name for p in TABLES.glob("*.npy")) == sorted(
        e["file"] for e in MANIFEST["tables"])


@pytest.mark.parametrize("entry", BY_COST[:2], ids=lambda e: e["shape"])
def test_a_fresh_build_equals_the_shipped_bytes(entry):
    assert fresh_bytes(entry) == (TABLES / entry["file"]).read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("entry", BY_COST[2:], ids=lambda e: e["shape"])
def test_a_fresh_build_equals_the_shipped_bytes_all(entry):
    assert fresh_bytes(entry) == (TABLES / entry["file"]).read_bytes()


def test_the_shipped_table_is_found_before_building(tmp_path):
    entry = BY_COST[0]
    for size in (0.001, 0.01, 0.1):                 # one table serves every size
        body = load_body(shapes_directory() / entry["shape"], size)
        path, values = drag.DirectionTable.find(body, True, tmp_path, search=(TABLES,))
        assert path == TABLES / entry["file"]
        table = drag.DirectionTable.for_body(body, True, tmp_path, search=(TABLES,))
        assert np.array_equal(table.values, values) and not list(tmp_path.iterdir())


def test_a_table_is_the_same_bit_for_bit_whatever_the_size():
    path = shapes_directory() / BY_COST[0]["shape"]
    tables = [drag.DirectionTable.build(load_body(path, size), True, 5).values
              for size in (0.001, 0.01, 0.1, 1.0)]
    assert all(t.tobytes() == tables[0].tobytes() for t in tables[1:])
    # while a body scaled at another size is not bit-identical (what v4 tabulated)
    small, large = load_body(path, 0.001), load_body(path, 0.1)
    assert not np.array_equal(small.centroids / small.size, large.centroids / large.size)


def test_a_table_of_other_code_is_never_found(tmp_path, monkeypatch):
    body = body_from_mesh(box_mesh(), 0.01)
    drag.DirectionTable.for_body(body, shadowing=False, cache_dir=tmp_path, resolution=4)
    assert drag.DirectionTable.find(body, False, tmp_path, 4) is not None
    digest = drag.table_build_digest()
    drag.table_build_digest.cache_clear()
    monkeypatch.setattr(drag, "SHADOW_RAY_OFFSET", 2e-5)        # a constant of the build
    try:
        assert drag.table_build_digest() != digest
        assert drag.DirectionTable.find(body, False, tmp_path, 4) is None
    finally:
        drag.table_build_digest.cache_clear()
    # and a v3 file (no digest in its name) is not looked at
    old = tmp_path / f"{body.content_hash[:40]}_n4_noshadow_v3.npy"
    np.save(old, np.zeros((6, 7, 7, 12)))
    monkeypatch.undo()
    found = drag.DirectionTable.find(body, False, tmp_path, 4)
    assert found is not None and found[0] != old and found[1].any()
