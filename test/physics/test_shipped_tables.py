"""The direction tables shipped in tables/.

They are package data found before the cache, so they must be exactly what
a fresh build by the current code gives: `meteorot tables build` writes them,
and a table's file name holds its whole key (mesh hash, resolution, shadowing,
TABLE_VERSION, the digest of the table-building code). One table serves every
size: it is built from the body at D = 1 m. The code digest is taken from the
code's syntax (physics/table_digest.py): on a copy of the physics package, a
change of comments, docstrings, formatting or error messages keeps every
shipped table's name, and a change of what computes the values renames them
all, so the shipped files are no longer found.
"""

import ast
import shutil
import hashlib
import io
import json
from pathlib import Path

import numpy as np
import pytest

from meteorot_ros.physics import drag, table_digest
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
    assert MANIFEST["table_name_digest"] == table_digest.table_name_digest()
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
    other = _edited_copy(tmp_path / "other", "drag.py", "SHADOW_RAY_OFFSET = 1e-5",
                         "SHADOW_RAY_OFFSET = 2e-5")            # a constant of the build
    monkeypatch.setattr(drag, "table_name_digest",
                        lambda: table_digest.table_name_digest(other))
    assert drag.DirectionTable.find(body, False, tmp_path, 4) is None
    # and a v3 file (no digest in its name) is not looked at
    old = tmp_path / f"{body.content_hash[:40]}_n4_noshadow_v3.npy"
    np.save(old, np.zeros((6, 7, 7, 12)))
    monkeypatch.undo()
    found = drag.DirectionTable.find(body, False, tmp_path, 4)
    assert found is not None and found[0] != old and found[1].any()


# -- the code digest, on copies of the physics package ---------------------------------

PHYSICS = Path(drag.__file__).resolve().parent


def _copy(folder: Path) -> Path:
    shutil.copytree(PHYSICS, folder, ignore=shutil.ignore_patterns("__pycache__"))
    return folder


def _edited_copy(folder: Path, module: str, old: str, new: str) -> Path:
    """A copy of meteorot_ros/physics with `old` replaced by `new` once in `module`."""
    _copy(folder)
    text = (folder / module).read_text()
    assert text.count(old) >= 1, (module, old)
    (folder / module).write_text(text.replace(old, new, 1))
    return folder


class _NoValueChange(ast.NodeTransformer):
    """Every docstring and every raise/assert message replaced by other text."""

    def _docstring(self, node):
        self.generic_visit(node)
        body = node.body
        if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
            body[0] = ast.Expr(ast.Constant("Another docstring, with 'quotes'."))
        else:
            body.insert(0, ast.Expr(ast.Constant("A docstring added.")))
        return node

    visit_Module = visit_FunctionDef = visit_ClassDef = _docstring

    def visit_Raise(self, node):
        if isinstance(node.exc, ast.Call):
            node.exc.args = [ast.Constant("a better message")]
            node.exc.keywords = []
        return node

    def visit_Assert(self, node):
        node.msg = ast.Constant("an assert message")
        return node


def _rewritten(text: str) -> str:
    """The module with new docstrings and messages, written out by ast.unparse:
    no comment left, every line broken, indented and quoted anew."""
    tree = ast.fix_missing_locations(_NoValueChange().visit(ast.parse(text)))
    return "# a comment on top\n" + ast.unparse(tree) + "\n\n# and one at the end\n"


def test_comments_docstrings_formatting_and_messages_keep_every_shipped_table(tmp_path):
    copy = _copy(tmp_path / "physics")
    for module in table_digest.FOLLOWED_MODULES:
        before = (copy / module).read_text()
        after = _rewritten(before)
        assert after != before and "# a comment on top" in after
        (copy / module).write_text(after)
    assert table_digest.table_build_digest(copy) == drag.table_build_digest()
    assert table_digest.table_name_digest(copy) == MANIFEST["table_name_digest"]
    assert all(e["file"].endswith(f"_{MANIFEST['table_name_digest']}.npy")
               for e in MANIFEST["tables"])
    # so is a change of code that does not build tables (a drag.py function outside it)
    outside = _edited_copy(tmp_path / "outside", "drag.py",
                           "return out[:3] * size ** 2, out[3:] * size ** 3",
                           "return out[:3] * size * size, out[3:] * size ** 3")
    assert table_digest.table_build_digest(outside) == drag.table_build_digest()


@pytest.mark.parametrize("module, old, new", [
    ("drag.py", "(2.0 / 3.0) * fixed_order.weighted_sums(normals, w).T",
     "(2.0 / 3.0) * fixed_order.weighted_sums(normals, cw).T"),          # tabulate
    ("drag.py", "PADE_SCALE = 24.0 / 19.0", "PADE_SCALE = 24.0 / 19.5"),   # a constant
    ("drag.py", "RAY_BATCH = 400_000", "RAY_BATCH = 400_001"),
    ("fixed_order.py", "for k in range(1, a.shape[1]):\n        out = out + ",
     "for k in range(1, a.shape[1]):\n        out = out - "),             # matmul
    ("body.py", "target_volume = math.pi / 6.0", "target_volume = math.pi / 6.5"),
    ("body.py", "return self.at_size(1.0)", "return self.at_size(2.0)"),  # at_unit_size
], ids=["tabulate", "pade_scale", "ray_batch", "fixed_order_matmul", "body_volume",
        "at_unit_size"])
def test_a_change_of_the_values_renames_every_table(tmp_path, monkeypatch, module, old, new):
    copy = _edited_copy(tmp_path / "physics", module, old, new)
    assert table_digest.table_build_digest(copy) != drag.table_build_digest()
    name_digest = table_digest.table_name_digest(copy)
    assert name_digest != MANIFEST["table_name_digest"]
    # the tables that this code would look for are not the shipped ones
    monkeypatch.setattr(drag, "table_name_digest", lambda: name_digest)
    body = load_body(shapes_directory() / BY_COST[0]["shape"], 0.01)
    assert drag.DirectionTable.find(body, True, tmp_path / "cache", search=(TABLES,)) is None
