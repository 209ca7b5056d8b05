"""The package's import graph has no circle, function-level imports included.

Every module of ``qdrl_torchrl`` is parsed with ``ast`` (nothing is imported, so an import
inside a function counts as much as one at the top: it is the same coupling, only deferred).
An edge ``a -> b`` is an ``import``/``from ... import`` in ``a`` that names the module ``b`` of
the package; ``from pkg import name`` is an edge to ``pkg.name`` where that is a module, else to
``pkg`` (its ``__init__``). The parent packages a dotted import runs first are not edges: every
submodule would otherwise be in a circle with an ``__init__`` that re-exports it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "qdrl_torchrl"


def package_modules(root: Path = PACKAGE) -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (its file, whether it is a package's ``__init__``)."""
    modules = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        modules[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return modules


def _target(name: str, modules) -> str | None:
    """The package module an imported dotted name is (its longest prefix that is one)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in modules:
            return ".".join(parts[:i])
    return None


def module_imports(name: str, path: Path, is_package: bool, modules) -> dict[str, int]:
    """Package module -> first line that imports it, for every import statement in the file (at
    module level, in a function, in a class: anywhere)."""
    here = name if is_package else name.rpartition(".")[0]
    top = name.partition(".")[0]
    found: dict[str, int] = {}
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from .x import y, from .. import z
                parts = here.split(".")[: len(here.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
        else:
            continue
        for imported in names:
            if imported.partition(".")[0] != top:
                continue
            target = _target(imported, modules)
            if target is not None and target != name:
                found.setdefault(target, node.lineno)
    return found


def import_graph(root: Path = PACKAGE) -> dict[str, dict[str, int]]:
    modules = package_modules(root)
    return {name: module_imports(name, path, is_package, modules) for name, (path, is_package) in modules.items()}


def find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One circle ``[a, b, ..., a]`` of the graph, or None (depth-first search, sorted order)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, {})):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def describe(cycle: list[str], graph) -> str:
    return " -> ".join(f"{a} (line {graph[a][b]})" for a, b in zip(cycle, cycle[1:])) + f" -> {cycle[-1]}"


def test_the_package_has_no_import_circle():
    graph = import_graph()
    assert len(graph) > 50 and sum(map(len, graph.values())) > 100  # the whole package was read
    cycle = find_cycle(graph)
    assert cycle is None, f"import circle: {describe(cycle, graph)}; expected none (move the shared part down)"


def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / "qdrl_torchrl" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root / "qdrl_torchrl"


def test_a_circle_through_a_function_level_import_is_found(tmp_path):
    """The check can fail: a circle hidden in a function body (``config`` -> ``plan`` in a function,
    ``plan`` -> ``config`` at the top, as on d745340) and a relative one are named."""
    root = _write(tmp_path, {
        "__init__.py": "",
        "config.py": "class ConfigError(Exception):\n    pass\n\n\ndef dry_run():\n"
                     "    from qdrl_torchrl.plan import make_plan\n    return make_plan\n",
        "plan.py": "from qdrl_torchrl.config import ConfigError\n",
    })
    graph = import_graph(root)
    assert find_cycle(graph) == ["qdrl_torchrl.config", "qdrl_torchrl.plan", "qdrl_torchrl.config"]
    assert graph["qdrl_torchrl.config"] == {"qdrl_torchrl.plan": 6}
    (root / "plan.py").write_text("def make_plan():\n    pass\n")
    assert find_cycle(import_graph(root)) is None
    _write(tmp_path, {"sub/__init__.py": "", "sub/a.py": "from . import b\n", "sub/b.py": "from .a import x\n"})
    assert find_cycle(import_graph(root)) == ["qdrl_torchrl.sub.a", "qdrl_torchrl.sub.b", "qdrl_torchrl.sub.a"]


@pytest.mark.parametrize("statement, target", [
    ("import qdrl_torchrl.sub.a", "qdrl_torchrl.sub.a"),
    ("from qdrl_torchrl.sub import a", "qdrl_torchrl.sub.a"),
    ("from qdrl_torchrl.sub import name", "qdrl_torchrl.sub"),
    ("from qdrl_torchrl import sub", "qdrl_torchrl.sub"),
    ("import qdrl_torchrl", "qdrl_torchrl"),
    ("from ..sub.a import name", "qdrl_torchrl.sub.a"),
])
def test_an_import_names_the_module_it_runs(tmp_path, statement, target):
    root = _write(tmp_path, {"__init__.py": "", "sub/__init__.py": "", "sub/a.py": "",
                             "other/__init__.py": "", "other/m.py": f"def f():\n    {statement}\n"})
    assert import_graph(root)["qdrl_torchrl.other.m"] == {target: 2}
