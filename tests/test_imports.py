"""The package's import graph, read from the source with `ast` (imports inside functions included):
no circle anywhere, no import from a lower layer to a higher one, and the gravity dispatcher is the
only module that knows both self-gravity solvers. Loading a config is light: it imports no engine,
no integrator, no sweep, no parallel layer and sets no global Warp state (checked in the source and
in a fresh process)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "warp_sph"
ROOT = "warp_sph"

# Lower numbers are lower layers; a module may import only from its own layer or below. Prefixes
# are matched longest first ("warp_sph.physics.gravity" before "warp_sph.physics").
LAYERS = {
    # foundation: no solver, no config assembly
    "warp_sph.schema": 0, "warp_sph.precision": 0, "warp_sph.initial_conditions": 0, "warp_sph.schedules": 0,
    "warp_sph.analysis": 0, "warp_sph.io": 0, "warp_sph.progress": 0, "warp_sph.interrupts": 0,
    "warp_sph.run_tables": 0,  # the [run], [integrator] and [time] tables, apart from engine and integrator
    # numerical building blocks
    "warp_sph.space": 1, "warp_sph.smoothing": 1, "warp_sph.neighbours": 1, "warp_sph.physics.terms": 1,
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
    "warp_sph.glass": 4.5,  # relaxes particles on an Engine; the box scenes start from its glasses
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


def import_nodes(tree: ast.AST, in_functions: bool = True):
    """The import statements of a module; in_functions=False: only those that run when it is imported
    (module and class bodies, not the bodies of functions)."""
    if in_functions:
        yield from (node for node in ast.walk(tree) if isinstance(node, (ast.Import, ast.ImportFrom)))
        return
    pending = [tree]
    while pending:
        node = pending.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                yield child
            elif not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                pending.append(child)


def import_graph(in_functions: bool = True) -> dict[str, set[str]]:
    """Module -> the warp_sph modules it imports (in_functions=False: when it is imported)."""
    graph = {}
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        edges = set()
        for node in import_nodes(tree, in_functions):
            edges.update(resolve(name, node))
        graph[name] = edges
    return graph


def loaded_by_importing(graph: dict[str, set[str]], name: str, packages: bool = True) -> set[str]:
    """The modules that `import name` loads: its packages' __init__ (the root's too; packages=False:
    not those of `name` itself), then what each loaded module imports in turn."""
    parts = name.split(".")
    pending = [".".join(parts[:depth]) for depth in range(1, len(parts) + 1)] if packages else [name]
    seen: set[str] = set()
    while pending:
        module = pending.pop()
        if module not in seen:
            seen.add(module)
            pending.extend(graph.get(module, ()))
    return seen


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    return [f"{a} (layer {layer(a)}) imports {b} (layer {layer(b)})"
            for a, targets in sorted(graph.items()) for b in sorted(targets) if layer(b) > layer(a)]


# What loading a config must not load: the engine and what only a run needs.
HEAVY = ("warp_sph.engine", "warp_sph.simulation", "warp_sph.integrators", "warp_sph.physics.solver",
         "warp_sph.physics.density", "warp_sph.physics.forces", "warp_sph.parallel")


def heavy(modules) -> list[str]:
    return sorted(m for m in modules if any(m == h or m.startswith(h + ".") for h in HEAVY))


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
    # Only module-level imports run at import time; a function's own imports wait for its call.
    tree = ast.parse("import warp_sph.engine\nclass C:\n    from warp_sph import state\n"
                     "def f():\n    from warp_sph import simulation\n")
    found = set()
    for node in import_nodes(tree, in_functions=False):
        found.update(resolve("warp_sph.scenes.x", node))
    assert found == {"warp_sph.engine", "warp_sph.state"}
    graph = {"warp_sph": set(), "warp_sph.config": {"warp_sph.scenes"}, "warp_sph.scenes": {"warp_sph.engine"},
             "warp_sph.engine": {"warp_sph.parallel.comm"}, "warp_sph.parallel": set(), "warp_sph.parallel.comm": set()}
    assert heavy(loaded_by_importing(graph, "warp_sph.config")) == ["warp_sph.engine", "warp_sph.parallel.comm"]
    assert upward_imports({"warp_sph.state": {"warp_sph.engine"}, "warp_sph.engine": {"warp_sph.state"}}) == [
        "warp_sph.state (layer 1) imports warp_sph.engine (layer 4)"]


def test_every_module_has_a_layer():
    for name in MODULES:
        layer(name)


def test_no_import_circle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_no_import_from_a_lower_layer_to_a_higher_one():
    upward = upward_imports(import_graph())
    assert not upward, "\n".join(upward)


def test_the_state_layer_holds_field_and_imports_nothing_above_it():
    assert layer("warp_sph.state") == 1
    assert "Field" in {node.name for node in ast.parse(MODULES["warp_sph.state"].read_text(encoding="utf-8")).body
                       if isinstance(node, ast.ClassDef)}
    graph = import_graph()
    assert not [m for m in loaded_by_importing(graph, "warp_sph.state", packages=False)
                if layer(m) > 1]


def test_config_imports_no_engine_in_the_source():
    """What `import warp_sph.config` loads by its module-level imports (imports inside functions
    wait for the scene build or the run that needs them)."""
    loaded = loaded_by_importing(import_graph(in_functions=False), "warp_sph.config")
    assert not heavy(loaded), "import warp_sph.config loads " + ", ".join(heavy(loaded))


LOAD_CONFIGS = """
import json, sys
from pathlib import Path
import warp
NAMES = ("enable_backward", "quiet", "log_level")
def options():
    return {name: repr(getattr(warp.config, name, None)) for name in NAMES}
fresh = options()
import warp_sph.config
for path in sorted(Path("configs").glob("*.toml")):
    warp_sph.config.load_config(path)
print(json.dumps({"file": warp_sph.config.__file__, "fresh": fresh, "after": options(),
                  "modules": sorted(m for m in sys.modules if m.startswith("warp_sph"))}))
"""


def test_loading_a_config_imports_no_engine_and_sets_no_warp_option():
    """In a fresh process: load every shipped config; the engine, the integrator, the sweeps and the
    parallel layer stay unimported, and warp.config is as a plain `import warp` left it."""
    done = subprocess.run([sys.executable, "-c", LOAD_CONFIGS], cwd=REPO, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert Path(found["file"]).resolve() == (PACKAGE / "config.py").resolve()
    assert found["after"] == found["fresh"], "loading a config changed warp.config"
    assert not heavy(found["modules"]), "loading a config imports " + ", ".join(heavy(found["modules"]))


def test_gravity_package_has_no_circle_and_one_dispatcher():
    graph = {a: {b for b in t if b.startswith("warp_sph.physics.gravity")}
             for a, t in import_graph().items() if a.startswith("warp_sph.physics.gravity")}
    assert find_cycle(graph) is None
    both = [a for a, t in import_graph().items()
            if {"warp_sph.physics.gravity.direct", "warp_sph.physics.gravity.tree"} <= t]
    assert both == ["warp_sph.physics.gravity.solver"]
    assert "warp_sph.physics.gravity.shared" in graph["warp_sph.physics.gravity.tree"]
    assert not graph["warp_sph.physics.gravity.shared"]
