"""The package's structure: layers that import only downwards, no import cycle, no private names
reached across modules. Read from the source with ``ast``, counting module-level, function-level and
``TYPE_CHECKING`` imports alike."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import agrikb

PACKAGE = Path(agrikb.__file__).parent
# Lowest first: a module may import from its own layer and the ones before it.
LAYERS = [("agrikb.errors", "agrikb.output", "agrikb.resources", "agrikb.version"), ("agrikb.kb",), ("agrikb.skills",),
          ("agrikb.decision",), ("agrikb.sim",), ("agrikb.views",), ("agrikb.cli",), ("agrikb", "agrikb.__main__")]


def modules() -> dict[str, Path]:
    out = {}
    for f in PACKAGE.rglob("*.py"):
        parts = ["agrikb", *f.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = f
    return out


MODULES = modules()


def imports(name: str) -> set[str]:
    """The agrikb modules ``name`` imports, anywhere in its text."""
    path = MODULES[name]
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            if not (target == "agrikb" or target.startswith("agrikb.")):
                continue
            for alias in node.names:
                full = f"{target}.{alias.name}"
                found.add(full if full in MODULES else target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in MODULES)
    return found - {name}


def layer(name: str) -> int:
    for i, roots in enumerate(LAYERS):
        if any(name == r or name.startswith(r + ".") for r in roots if r != "agrikb") or name in roots:
            return i
    raise AssertionError(f"{name} belongs to no layer; add it to LAYERS")


def test_every_module_belongs_to_a_layer() -> None:
    for name in MODULES:
        layer(name)


def upward(name: str) -> list[str]:
    """The modules of higher layers that ``name`` imports."""
    return sorted(t for t in imports(name) if layer(t) > layer(name))


@pytest.mark.parametrize("name", sorted(MODULES))
def test_imports_point_down(name: str) -> None:
    assert not upward(name), f"{name} imports from a higher layer: {upward(name)}"


def test_the_import_graph_has_no_cycle() -> None:
    graph = {name: imports(name) for name in MODULES}
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt):] + [nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if not state.get(nxt):
                visit(nxt, [*path, nxt])
        state[node] = 2

    for name in sorted(graph):
        if not state.get(name):
            visit(name, [name])


def private_uses(name: str | Path) -> list[str]:
    """Private names of other modules that the module ``name`` (or the file) imports or reaches for
    (``module._x``, ``obj._x`` on anything but ``self``, ``cls`` and ``super()``)."""
    path = name if isinstance(name, Path) else MODULES[name]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("agrikb")):
            out += [f"imports {a.name}" for a in node.names if a.name.startswith("_") and not a.name.startswith("__")]
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            if isinstance(base, ast.Name) and base.id in ("self", "cls"):
                continue
            if isinstance(base, ast.Call) and isinstance(base.func, ast.Name) and base.func.id == "super":
                continue
            out.append(f"line {node.lineno}: {ast.unparse(node)}")
    return out


@pytest.mark.parametrize("name", sorted(MODULES))
def test_no_module_reaches_into_private_names(name: str) -> None:
    assert not private_uses(name), f"{name}: {private_uses(name)}"


TESTS = Path(__file__).parent
SOURCES = sorted([*TESTS.rglob("*.py"), *(TESTS.parent / "bench").rglob("*.py")])


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(TESTS.parent)) for p in SOURCES])
def test_tests_and_benchmarks_use_public_hooks(path: Path) -> None:
    assert not private_uses(path), f"{path}: {private_uses(path)}"


def test_the_checks_find_what_they_look_for(tmp_path: Path) -> None:
    """The checks above can fail: a module of the knowledge base that imports a view and reaches
    into private names is caught by each."""
    fake = tmp_path / "fake.py"
    fake.write_text("from agrikb.kb.world import WorldModel\nfrom .terms import _uri\nfrom ..views import trace\n\n"
                    "def f(w: WorldModel) -> None:\n    w._stale = True\n", encoding="utf-8")
    saved = dict(MODULES)
    try:
        MODULES["agrikb.kb.fake"] = fake
        assert imports("agrikb.kb.fake") == {"agrikb.kb.world", "agrikb.kb.terms", "agrikb.views.trace"}
        assert private_uses("agrikb.kb.fake") == ["imports _uri", "line 6: w._stale"]
        assert upward("agrikb.kb.fake") == ["agrikb.views.trace"]
    finally:
        MODULES.clear()
        MODULES.update(saved)
