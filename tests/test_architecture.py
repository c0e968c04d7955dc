"""The package's shape, read from its source: imports at the top of each module, pointing one
way (report -> optimization -> analysis -> models -> design); the component systems know only
their own parameters; the built Diagram is reached through typed handles, never through
display names; no function longer than 100 lines."""

from __future__ import annotations

import ast
import importlib.resources
from pathlib import Path

import pytest

#: Layers, lowest first; a module may import its own layer and those below it.
LAYERS = ("design", "models", "analysis", "optimization", "report")
ROOT = Path(str(importlib.resources.files("ttdesign")))


def _modules() -> list[Path]:
    return sorted(p for p in ROOT.rglob("*.py") if "__pycache__" not in p.parts)


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if parts[0] != "ttdesign" or len(parts) < 2:
        return None
    return LAYERS.index(parts[1]) if parts[1] in LAYERS else None


def _imports(path: Path) -> list[str]:
    """Every ttdesign module ``path`` imports (top level or inside functions)."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ttdesign"):
            out.append(node.module)
            out += [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            out += [a.name for a in node.names if a.name.startswith("ttdesign")]
    return out


def _module_name(path: Path) -> str:
    return ".".join(("ttdesign", *path.relative_to(ROOT).with_suffix("").parts)).removesuffix(".__init__")


def _cli(module: str) -> bool:
    return module == "ttdesign.cli" or module.startswith("ttdesign.cli.")


def test_every_module_is_in_a_layer_or_the_cli():
    loose = [m for m in map(_module_name, _modules()) if _layer(m) is None and not _cli(m)]
    assert loose == ["ttdesign"]


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _module_name(p))
def test_imports_point_one_way(path):
    own = _layer(_module_name(path))
    if own is None:
        return  # the CLI sits on top of everything
    upward = [m for m in _imports(path) if (_layer(m) or 0) > own]
    assert not upward, f"{_module_name(path)} ({LAYERS[own]}) imports upward: {upward}"


def test_the_component_systems_know_only_their_own_parameters():
    systems = sorted((ROOT / "models" / "systems").glob("*.py"))
    assert len(systems) >= 10
    for path in systems:
        imported = [m for m in _imports(path) if not m.startswith("ttdesign.models.systems")]
        assert not imported, f"{path.name} imports {imported}"


def test_no_lookup_by_display_name():
    for path in _modules():
        assert "GetSubsystemByName" not in path.read_text(), _module_name(path)


#: Optional extras imported where they are used, so the package works without them.
OPTIONAL = ("distributed",)


def _functions(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            yield node


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _module_name(p))
def test_imports_are_at_the_top_of_the_module(path):
    inside = []
    for fn in _functions(path):
        for node in ast.walk(fn):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            inside += [f"{fn.name}: {n}" for n in names if n.split(".")[0] not in OPTIONAL]
    assert not inside, f"{_module_name(path)} imports inside functions: {inside}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _module_name(p))
def test_no_function_is_longer_than_100_lines(path):
    sizes = ((fn.name, fn.end_lineno - fn.lineno + 1) for fn in _functions(path))
    long = [f"{name} ({n} lines)" for name, n in sizes if n > 100]
    assert not long, f"{_module_name(path)}: {long}"


def _module_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports (a name imported from a package is its
    submodule where there is one; the packages' own ``__init__`` re-exports are left out)."""
    modules = {_module_name(p): p for p in _modules()}
    packages = {_module_name(p) for p in _modules() if p.name == "__init__.py"}
    graph = {}
    for name, path in modules.items():
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("ttdesign"):
                for alias in node.names:
                    sub = f"{node.module}.{alias.name}"
                    out.add(sub if sub in modules else node.module)
            elif isinstance(node, ast.Import):
                out |= {a.name for a in node.names}
        graph[name] = {m for m in out if m in modules and m not in packages and m != name}
    return graph


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while (w := stack.pop()) != v:
                group.append(w)
            if group:
                found.append(sorted([v, *group]))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_module_imports_itself_round_a_circle():
    graph = _module_graph()
    assert len(graph) > 80 and "ttdesign.report.summary" in graph["ttdesign.report.datasheet"]
    assert _circles(graph) == []


def test_the_circle_finder_finds_one():
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


#: The longest a module may be: past it, a module holds two things.
MAX_MODULE_LINES = 800


@pytest.mark.parametrize("path", _modules(), ids=lambda p: _module_name(p))
def test_no_module_is_longer_than_800_lines(path):
    assert len(path.read_text().splitlines()) <= MAX_MODULE_LINES
