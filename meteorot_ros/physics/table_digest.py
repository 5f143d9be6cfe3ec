"""The code digest in a direction table's file name: what computes its values.

A table file is found by its name alone (`drag.table_file_name`), so the
name must change whenever the code that computes the values changes, and
should not change otherwise. `table_build_digest` is the sha256 of that
code's syntax: the definitions of drag.py that DirectionTable.build reaches
(functions, methods, classes and module constants, followed through every
name they use), the definitions of fixed_order.py that these reach, and the
whole of body.py (the facet geometry and the unit-size body), each as a
canonical text (`canonical_syntax`) that leaves out what cannot alter a
value:

- comments, blank lines, line breaks, indentation, spacing, quote styles;
- statements that are a bare constant (docstrings);
- the message of a raise or an assert statement (the exception's type stays).

Everything else -- an operator, a number, a call, a default, an import, a
decorator's options -- is in the text, so a change there gives other file
names. The text is written node by node from the syntax tree, leaving out
fields that are empty or absent, so Python versions that add such fields
(3.12's type_params) give the same digest.

A table's file name holds the first 16 hex digits of the digest
(`table_name_digest`), or, for code listed in TABLE_NAME_DIGESTS, the name
digest recorded there.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
# where the table-building code starts (module file, definition)
TABLE_BUILD_ROOT = ("drag.py", "DirectionTable.build")
# the modules whose definitions the digest follows; body.py is taken whole
FOLLOWED_MODULES = ("drag.py", "fixed_order.py", "body.py")
WHOLE_MODULES = ("body.py",)

# The name digest of the tables of code whose table_build_digest is the key,
# where it is not the digest's own first 16 hex digits: the files in tables/
# carry a digest of this code's source text, made before the digest was
# taken from its syntax. The code is the same, so the files are the tables
# it builds (test_shipped_tables rebuilds the cheapest ones byte for byte).
TABLE_NAME_DIGESTS = {
    "ab2ab8f62e032de5e6a7c9e862aa69eacc6f27fecfbdc6fa62e63a9b5ded1b69": "14b9343fcb063442",
}


def _is_bare_constant(statement) -> bool:
    return isinstance(statement, ast.Expr) and isinstance(statement.value, ast.Constant)


def canonical_syntax(node) -> str:
    """A canonical text of a syntax tree (see the module docstring)."""
    if isinstance(node, list):
        return "[" + ",".join(canonical_syntax(n) for n in node
                              if not _is_bare_constant(n)) + "]"
    if not isinstance(node, ast.AST):
        return repr(node)
    if isinstance(node, ast.Raise):
        exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
        return f"Raise({canonical_syntax(exc) if exc is not None else ''})"
    if isinstance(node, ast.Assert):
        return f"Assert({canonical_syntax(node.test)})"
    fields = []
    for name in node._fields:
        value = getattr(node, name, None)
        if name in ("type_comment", "kind") or value is None or value == []:
            continue
        fields.append(f"{name}={canonical_syntax(value)}")
    return f"{type(node).__name__}({','.join(fields)})"


def _definitions(tree: ast.Module) -> dict:
    """{name: node} of a module's top-level functions, classes and assignments,
    and {Class.method: node} of its classes' methods."""
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out[node.name] = node
            if isinstance(node, ast.ClassDef):
                for item in node.body:
                    if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        out[f"{node.name}.{item.name}"] = item
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                for name in ast.walk(target):
                    if isinstance(name, ast.Name):
                        out[name.id] = node
    return out


def _imports(tree: ast.Module) -> tuple[dict, dict]:
    """({alias: module file} of `from . import m`, {name: (module file, name)}
    of `from .m import name`), for the followed modules."""
    modules, names = {}, {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            for alias in node.names:
                if node.module is None and f"{alias.name}.py" in FOLLOWED_MODULES:
                    modules[alias.asname or alias.name] = f"{alias.name}.py"
                elif f"{node.module}.py" in FOLLOWED_MODULES:
                    names[alias.asname or alias.name] = (f"{node.module}.py", alias.name)
    return modules, names


def _references(node, module: str, trees: dict) -> set:
    """(module file, definition) pairs of the followed modules that `node` uses."""
    definitions = _definitions(trees[module])
    modules, names = _imports(trees[module])
    out = set()
    for sub in ast.walk(node):
        if isinstance(sub, ast.Name):
            if sub.id in definitions:
                out.add((module, sub.id))
            elif sub.id in names:
                out.add(names[sub.id])
        elif (isinstance(sub, ast.Attribute) and isinstance(sub.value, ast.Name)
              and sub.value.id in modules):
            out.add((modules[sub.value.id], sub.attr))
    return {(m, d) for m, d in out if d in _definitions(trees[m])}


def table_code(folder: Path = HERE) -> dict:
    """{(module file, definition): syntax node} of the table-building code in
    `folder` (a copy of meteorot_ros/physics), body.py's as ("body.py", "")."""
    trees = {name: ast.parse((Path(folder) / name).read_text(), name)
             for name in FOLLOWED_MODULES}
    found = {(m, ""): trees[m] for m in WHOLE_MODULES}
    pending = [TABLE_BUILD_ROOT, *found]
    while pending:
        module, name = pending.pop()
        node = trees[module] if name == "" else _definitions(trees[module])[name]
        found[(module, name)] = node
        for ref in sorted(_references(node, module, trees)):
            if ref not in found and ref not in pending and ref[0] not in WHOLE_MODULES:
                pending.append(ref)
    return found


def _digest(folder: Path) -> str:
    digest = hashlib.sha256(b"direction table code\0")
    for (module, name), node in sorted(table_code(folder).items()):
        digest.update(f"{module}:{name}={canonical_syntax(node)}\0".encode())
    return digest.hexdigest()


@functools.lru_cache(maxsize=None)
def _installed_digest() -> str:
    return _digest(HERE)


def table_build_digest(folder: Path | None = None) -> str:
    """sha256 of the table-building code's syntax (this package's, or that of
    the copy of meteorot_ros/physics in `folder`)."""
    return _installed_digest() if folder is None else _digest(Path(folder))


def table_name_digest(folder: Path | None = None) -> str:
    """The 16 hex digits of the code digest in a table's file name."""
    code = table_build_digest(folder)
    return TABLE_NAME_DIGESTS.get(code, code[:16])
