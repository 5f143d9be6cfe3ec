"""The layout is the architecture: each sub-package imports only the layers
below it, no module imports itself round a circle, and modules and
functions stay small enough to read (500 and 80 lines).

Imports are read from the source (every `import` statement, also those
inside functions), so a lazy import cannot hide a wrong dependency.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "meteorot_ros"

# what each sub-package (or top-level module) may import of meteorot_ros
ALLOWED = {
    "physics": set(),
    "bags": set(),
    "resources": set(),
    "shape_library": {"physics", "resources"},
    "population": {"physics", "shape_library", "resources"},
    "benchmark": {"physics", "shape_library"},
    "ros": {"physics", "shape_library", "population", "bags", "resources"},
    "testing": {"physics", "population", "bags", "ros"},
    "cli": {"physics", "shape_library", "population", "bags", "ros", "resources", "benchmark", "testing"},
}
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        yield name, path, path.name == "__init__.py"


def _imports(name, path, is_package):
    """Absolute names of the meteorot_ros modules that `path` imports."""
    tree = ast.parse(path.read_text())
    here = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            found |= {f"{module}.{alias.name}" for alias in node.names}
    known = {n for n, _, _ in _modules()}
    return {m for m in found if m in known and m != name}


def _graph():
    return {name: _imports(name, path, pkg) for name, path, pkg in _modules()}


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_top_level_room_has_rules():
    rooms = {_layer(name) for name, _, _ in _modules()} - {None}
    assert rooms == set(ALLOWED)


def test_each_layer_imports_only_the_layers_below_it():
    wrong = []
    for module, targets in _graph().items():
        layer = _layer(module)
        for target in targets:
            other = _layer(target)
            if other not in (None, layer) and other not in ALLOWED[layer]:
                wrong.append(f"{module} imports {target}")
    assert not wrong, "\n".join(sorted(wrong))


def test_no_import_circle():
    graph = _graph()
    state, circles = {}, []

    def visit(node, path):
        state[node] = "open"
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                circles.append(" -> ".join(path[path.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module, [module])
    # a package's modules importing the package's own __init__ is no circle of ideas
    circles = [c for c in circles if not all(
        a.startswith(b + ".") or b.startswith(a + ".") or a == b
        for a, b in zip(c.split(" -> "), c.split(" -> ")[1:]))]
    assert not circles, "\n".join(circles)


@pytest.mark.parametrize("name, path", [(n, p) for n, p, _ in _modules()],
                         ids=[n for n, _, _ in _modules()])
def test_modules_and_functions_are_small(name, path):
    text = path.read_text()
    assert text.count("\n") <= MAX_MODULE_LINES, f"{name}: {text.count(chr(10))} lines"
    long = [f"{node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for node in ast.walk(ast.parse(text))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert not long, f"{name}: " + ", ".join(long)
