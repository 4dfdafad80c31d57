"""funnelkit's modules import each other without cycles, and each package only
the packages below it (docs: LAYOUT.md, README "Layout").

The graph is read from the source with :mod:`ast`, not by importing: an edge
``a -> b`` for every ``import`` or ``from ... import`` in module ``a`` that names
module ``b`` (or a name defined in ``b``), at the top level or inside a
function.  Importing a package's submodule runs the package's ``__init__``
first; that implicit edge is left out (funnelkit's ``__init__`` files import
nothing of funnelkit's that would close a loop, and the explicit edges from
them are in the graph).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "funnelkit"

#: funnelkit's layers, bottom first: a module may import its own layer and the
#: layers before it, never one after it (so ``online`` never imports
#: ``offline``, and nothing below ``api`` imports the CLI).
LAYERS = ("core", "models", "config", "library", "online", "offline", "plots", "api", "cli",
          "__main__")
#: ``funnelkit`` itself (``__version__`` and the lazy public names) may be imported by anyone.
ROOT = "funnelkit"


def module_names() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _is_type_checking(node) -> bool:
    test = node.test
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")
    )


def _imports(tree: ast.Module, top_level_only: bool):
    """The import statements that run: ``if TYPE_CHECKING:`` blocks never do,
    function bodies only when called (left out with ``top_level_only``)."""
    found = []

    def visit(node):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            found.append(node)
            return
        if isinstance(node, ast.If) and _is_type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if top_level_only and isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            return
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return found


def import_graph(top_level_only: bool = False) -> dict[str, set[str]]:
    modules = module_names()
    graph = {name: set() for name in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        tree = ast.parse(path.read_text(), str(path))
        for node in _imports(tree, top_level_only):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            else:
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                           for alias in node.names]
            for target in targets:
                while target and target not in modules:  # a name inside a module
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of modules (first repeated last), or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = "done"
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_graph_is_read_correctly():
    graph = import_graph()
    assert "funnelkit.core.errors" in graph["funnelkit.config.build"]
    assert "funnelkit.config.section" in graph["funnelkit.config.flight"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle_at_the_top_level():
    assert find_cycle(import_graph(top_level_only=True)) is None


def test_no_import_cycle_even_through_imports_inside_functions():
    assert find_cycle(import_graph()) is None


def test_the_two_cycles_layout_names_are_cut():
    graph = import_graph()
    assert "funnelkit.config.build" not in graph["funnelkit.config.flight"]
    assert "funnelkit.library.schema" not in graph["funnelkit.library.check"]
    assert "funnelkit.library.check" not in graph["funnelkit.library.schema"]


def layer_of(module: str) -> str:
    """The layer of a module: its first name under ``funnelkit`` (ROOT for the package)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ROOT


def layer_violations(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """Every edge ``a -> b`` whose ``b`` lies in a higher layer than ``a``."""
    rank = {layer: i for i, layer in enumerate(LAYERS)}
    bad = []
    for source, targets in sorted(graph.items()):
        for target in sorted(targets):
            if layer_of(target) == ROOT:
                continue
            if layer_of(source) != ROOT and rank[layer_of(target)] > rank[layer_of(source)]:
                bad.append((source, target))
            if layer_of(source) == ROOT and layer_of(target) != "core":
                bad.append((source, target))  # the package's own import stays light
    return bad


def test_every_module_lies_in_a_layer():
    outside = sorted(m for m in module_names() if layer_of(m) not in LAYERS + (ROOT,))
    assert outside == [], f"add these to LAYERS (or move them into a layer): {outside}"


def test_each_layer_imports_only_the_layers_below_it():
    assert layer_violations(import_graph()) == []


def test_the_layer_check_can_fail():
    graph = {"funnelkit.online.planning.x": {"funnelkit.offline.build", "funnelkit.core.arrays"},
             "funnelkit.core.arrays": {"funnelkit.library.io"},
             "funnelkit.offline.build": {"funnelkit.online.world.forest", "funnelkit"},
             "funnelkit": {"funnelkit.api"}}
    assert layer_violations(graph) == [
        ("funnelkit", "funnelkit.api"),
        ("funnelkit.core.arrays", "funnelkit.library.io"),
        ("funnelkit.online.planning.x", "funnelkit.offline.build"),
    ]


def test_online_never_imports_offline_even_indirectly():
    graph = import_graph()
    seen, todo = set(), [m for m in graph if layer_of(m) == "online"]
    while todo:
        module = todo.pop()
        if module not in seen:
            seen.add(module)
            todo.extend(graph[module])
    assert sorted(m for m in seen if layer_of(m) == "offline") == []
