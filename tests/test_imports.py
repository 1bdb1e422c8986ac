"""The package's import graph, read from the source with `ast` (imports inside functions included):
no circle anywhere, no import from a lower layer to a higher one, and the gravity dispatcher is the
only module that knows both self-gravity solvers."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "warp_sph"
ROOT = "warp_sph"

# Lower numbers are lower layers; a module may import only from its own layer or below. Prefixes
# are matched longest first ("warp_sph.physics.gravity" before "warp_sph.physics").
LAYERS = {
    # foundation: no solver, no config assembly
    "warp_sph.schema": 0, "warp_sph.precision": 0, "warp_sph.initial_conditions": 0, "warp_sph.schedules": 0,
    "warp_sph.analysis": 0, "warp_sph.io": 0, "warp_sph.progress": 0, "warp_sph.interrupts": 0,
    # numerical building blocks
    "warp_sph.space": 1, "warp_sph.smoothing": 1, "warp_sph.neighbors": 1, "warp_sph.physics.terms": 1,
    "warp_sph.state": 1,  # the state layer: Field declarations and the arrays they lay out
    "warp_sph.analysis.render": 1,  # SPH interpolation onto pixels uses the smoothing kernels
    "warp_sph.input_checks": 1,  # degenerate input: the particles against the smoothing kernel
    # terms: each owns its config table, parameters, fields and wp.funcs
    "warp_sph.physics.eos": 2, "warp_sph.physics.viscosity": 2, "warp_sph.physics.conductivity": 2,
    "warp_sph.physics.smoothing_length": 2, "warp_sph.physics.gravity": 2,
    # the engine: state, the translation, the sweeps, the integrator
    "warp_sph.physics": 3, "warp_sph.parallel": 3, "warp_sph.integrators": 3, "warp_sph.diagnostics": 3,
    "warp_sph.budget": 3,
    "warp_sph.engine": 4, "warp_sph.devices": 4,
    # scenes make particles (they may evaluate the engine, never the reverse)
    "warp_sph.scenes": 5,
    # the one place where config meets the scene registry
    "warp_sph.config": 6,
    "warp_sph.simulation": 7,
    "warp_sph.checkpoint": 8, "warp_sph.runner": 8, "warp_sph.resources": 8, "warp_sph.config_reference": 8, "warp_sph.plot": 8, "warp_sph.run_series": 8,
    "warp_sph.validation": 8,
    "warp_sph.cli": 9, "warp_sph.__main__": 9, "warp_sph": 9,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def resolve(importer: str, node: ast.AST) -> list[str]:
    """The warp_sph modules an import statement loads (parent packages below the root included)."""
    targets = []
    if isinstance(node, ast.Import):
        targets = [alias.name for alias in node.names]
    elif isinstance(node, ast.ImportFrom):
        if node.level:
            package = importer if is_package(importer) else importer.rpartition(".")[0]
            for _ in range(node.level - 1):
                package = package.rpartition(".")[0]
            base = f"{package}.{node.module}" if node.module else package
        else:
            base = node.module or ""
        targets = [base] + [f"{base}.{alias.name}" for alias in node.names]
    loaded = set()
    for target in targets:
        if not (target == ROOT or target.startswith(ROOT + ".")):
            continue
        parts = target.split(".")
        for depth in range(2, len(parts) + 1):  # the root package itself is always initialising
            candidate = ".".join(parts[:depth])
            if candidate in MODULES:
                loaded.add(candidate)
    # A module's own ancestors are already executing when it is imported through them.
    return sorted(t for t in loaded if t != importer and not importer.startswith(t + "."))


def import_graph() -> dict[str, set[str]]:
    graph = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        edges = set()
        for node in ast.walk(tree):  # every import, also those inside functions
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges.update(resolve(name, node))
        graph[name] = edges
    return graph


def layer(name: str) -> int:
    for prefix in sorted(LAYERS, key=len, reverse=True):
        if name == prefix or name.startswith(prefix + "."):
            return LAYERS[prefix]
    raise KeyError(f"module {name} has no layer in tests/test_imports.py: add it to LAYERS")


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            found = visit(node)
            if found:
                return found
    return None


def test_the_graph_sees_function_level_and_relative_imports():
    """The parser must see what the checks rely on, or they could not fail."""
    source = "def f():\n    from ..space import Domain\n    from . import tree\n"
    tree = ast.parse(source)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found.update(resolve("warp_sph.physics.gravity.solver", node))
    assert found == {"warp_sph.physics.gravity.tree"}
    found = set()
    for node in ast.walk(ast.parse("def g():\n    from ...space import Domain\n")):
        if isinstance(node, ast.ImportFrom):
            found.update(resolve("warp_sph.physics.gravity.solver", node))
    assert found == {"warp_sph.space"}
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_every_module_has_a_layer():
    for name in MODULES:
        layer(name)


def test_no_import_circle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_no_import_from_a_lower_layer_to_a_higher_one():
    upward = [f"{a} (layer {layer(a)}) imports {b} (layer {layer(b)})"
              for a, targets in import_graph().items() for b in sorted(targets) if layer(b) > layer(a)]
    assert not upward, "\n".join(upward)


def test_gravity_package_has_no_circle_and_one_dispatcher():
    graph = {a: {b for b in t if b.startswith("warp_sph.physics.gravity")}
             for a, t in import_graph().items() if a.startswith("warp_sph.physics.gravity")}
    assert find_cycle(graph) is None
    both = [a for a, t in import_graph().items()
            if {"warp_sph.physics.gravity.direct", "warp_sph.physics.gravity.tree"} <= t]
    assert both == ["warp_sph.physics.gravity.solver"]
    assert "warp_sph.physics.gravity.shared" in graph["warp_sph.physics.gravity.tree"]
    assert not graph["warp_sph.physics.gravity.shared"]
