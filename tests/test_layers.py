"""The package's layers (docs/design.md "Layers"): read from the source, so that they cannot drift.

Each test fails on the first module that breaks the rule, naming it: an import
upward, an import cycle, a private name reached from another module, a control
module that imports a plant or an environment, a top level that grows.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hybrid_impedance"

#: Bottom to top. A module may import its own layer's package and any layer below it;
#: packages on one line are peers that must not import each other.
LAYERS: list[tuple[str, ...]] = [
    ("errors", "cache", "_version"),
    ("kernels", "registry"),
    ("robot",),
    ("control", "plants"),
    ("simulation",),
    ("spec",),
    ("io",),
    ("viz",),
    ("experiment",),
    ("starter", "sweep"),
    ("studies", "bench"),
    ("cli", ""),  # "" is the package's own __init__ (the public API)
]
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}
MAX_TOP_LEVEL_MODULES = 8
#: Modules that reach into a third party's private members, and why (pinned versions).
THIRD_PARTY_INTERNALS = {
    # franky-sim 1.0.4 (pinned < 1.1 in the franka extra) reports the motor-side torque as
    # tau_J; the test simulator patches its robot to report the link-side one, as a real
    # FR3's torque sensors do (docs/robots.md).
    "hybrid_impedance.plants.franka_sim",
}


def _modname(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_modname(p): p for p in PKG.rglob("*.py")}


def _group(mod: str) -> str:
    """The top-level room of a module: 'control' for hybrid_impedance.control.task."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


class _Imports(ast.NodeVisitor):
    """Runtime imports of one module (``if TYPE_CHECKING:`` blocks are annotations only)."""

    def __init__(self, mod: str, is_package: bool):
        self.mod, self.is_package = mod, is_package
        self.targets: set[str] = set()
        self.private: list[str] = []

    def visit_If(self, node):
        if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_ImportFrom(self, node):
        if node.level:
            base = self.mod.split(".") if self.is_package else self.mod.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        if not target.startswith("hybrid_impedance"):
            return
        for alias in node.names:
            full = f"{target}.{alias.name}"
            if full in MODULES:
                self.targets.add(full)
                continue
            self.targets.add(target)
            if alias.name.startswith("_") and not alias.name.startswith("__"):
                self.private.append(f"{target}.{alias.name}")

    def visit_Import(self, node):
        for alias in node.names:
            if alias.name.startswith("hybrid_impedance"):
                self.targets.add(alias.name)


def _graph():
    graph, private = {}, {}
    for mod, path in MODULES.items():
        v = _Imports(mod, path.name == "__init__.py")
        v.visit(ast.parse(path.read_text(), str(path)))
        graph[mod] = {t for t in v.targets if t in MODULES and t != mod}
        private[mod] = v.private
    return graph, private


GRAPH, PRIVATE = _graph()


def test_every_room_has_a_layer():
    rooms = {_group(m) for m in MODULES}
    top_modules = {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert rooms - set(RANK) - top_modules == set(), "a subpackage with no layer"
    assert top_modules <= set(RANK), f"top-level modules with no layer: {top_modules - set(RANK)}"


def test_the_top_level_stays_small():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_no_module_imports_upward_or_sideways(mod):
    me = _group(mod)
    for target in GRAPH[mod]:
        other = _group(target)
        if other == me or mod == "hybrid_impedance":
            continue
        assert RANK[other] < RANK[me], (
            f"{mod} imports {target}: layer {other!r} is not below {me!r}")


def test_no_import_cycles():
    index, low, stack, on, cycles = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in GRAPH[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert cycles == []


def test_no_private_name_is_imported_from_another_module():
    reached = {m: p for m, p in PRIVATE.items() if p}
    assert reached == {}


def _defined_private(tree: ast.AST) -> set[str]:
    """Private names a module defines itself (attributes set on self/cls/objects, defs)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
    return {n for n in names if n.startswith("_")}


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_no_private_member_of_another_module_is_read(mod):
    """``obj._x`` is allowed only for an ``_x`` this module defines (its own class's copy)."""
    if mod in THIRD_PARTY_INTERNALS:  # the reason must still hold: it patches franky-sim
        assert "franky_sim" in MODULES[mod].read_text()
        return
    tree = ast.parse(MODULES[mod].read_text())
    own = _defined_private(tree)
    foreign = sorted({f"{ast.unparse(node.value)}.{node.attr}" for node in ast.walk(tree)
                      if isinstance(node, ast.Attribute) and node.attr.startswith("_")
                      and not node.attr.startswith("__") and node.attr not in own
                      and not (isinstance(node.value, ast.Name)
                               and node.value.id in ("self", "cls", "sys", "os", "np"))})
    assert foreign == []


def test_control_code_never_imports_the_plant_or_the_wall():
    for mod, targets in GRAPH.items():
        if _group(mod) == "control":
            assert not {t for t in targets if _group(t) in ("plants", "simulation")}, mod


def test_importing_the_simulation_loads_neither_matplotlib_nor_meshcat():
    # the benchmark's workers import its runner and command: they draw no figure
    code = ("import sys, hybrid_impedance.simulation, hybrid_impedance.experiment, "
            "hybrid_impedance.bench.runner, hybrid_impedance.cli.bench; "
            "print(sorted(m for m in ('matplotlib', 'meshcat') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == "[]"
