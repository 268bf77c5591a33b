"""The package's layers (docs/design.md "The layers"): read from the source and from design.md.

The layer table is parsed out of docs/design.md itself, so the page and the test cannot
drift: a room added to the package and not to the table fails, and so does a room moved in
the table that the source does not follow.

Every import is an edge: a runtime import, one inside a function, one under
``if TYPE_CHECKING:`` (an annotation's import is still a dependency, and it is how a cycle
hides), ``importlib.import_module("...")``, and a string constant that names a module of
the package (a registry that names its built-ins' module by string imports it later). Each
test fails naming the edge (module, line, kind): an import upward or sideways, an import
cycle, a private name reached from another module, a control module that imports a plant or
an environment, a top level that grows.
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hybrid_impedance"
DESIGN = ROOT / "docs" / "design.md"
#: The heading of design.md's section that holds the table (the table is its first one).
LAYER_SECTION = "## The layers, and what each may import"
MAX_TOP_LEVEL_MODULES = 8
#: Strings that spell a module's name but name something else, and what they name.
NOT_MODULE_NAMES = {
    ("hybrid_impedance.registry", "hybrid_impedance.plants"): "the plants' entry-point group",
}
#: Modules that reach into a third party's private members, and why (pinned versions).
THIRD_PARTY_INTERNALS = {
    # franky-sim 1.0.4 (pinned < 1.1 in the franka extra) reports the motor-side torque as
    # tau_J; the test simulator patches its robot to report the link-side one, as a real
    # FR3's torque sensors do (docs/robots.md).
    "hybrid_impedance.plants.franka_sim",
}


def read_layer_table(text: str) -> list[tuple[str, ...]]:
    """The rooms of each layer, bottom first, from design.md's layer table.

    A row is ``| <n> | `room/`, `module` (peers) | what they hold |``: the rooms are the
    backquoted names of its second cell (a trailing ``/`` marks a subpackage; "the
    package's `__init__`" is the package itself, ``""``); the layer numbers count up
    from 0, one per row.

    Raises:
        ValueError: no such section or table, a row out of order, a row without rooms.
    """
    if LAYER_SECTION not in text:
        raise ValueError(f"docs/design.md has no section {LAYER_SECTION!r}")
    section = text.split(LAYER_SECTION, 1)[1].split("\n## ", 1)[0]
    lines = [ln.strip() for ln in section.splitlines()]
    start = next((i for i, ln in enumerate(lines) if ln.startswith("|")), None)
    if start is None:
        raise ValueError(f"docs/design.md's {LAYER_SECTION!r} has no table")
    rows = []
    for ln in lines[start:]:
        if not ln.startswith("|"):
            break
        rows.append([c.strip() for c in ln.strip("|").split("|")])
    header, rule, *body = rows
    if not (header[0].startswith("layer") and header[1] == "rooms"
            and set("".join(rule)) <= set("-: ")):
        raise ValueError(f"design.md's layer table has the header {header}")
    layers = []
    for i, cells in enumerate(body):
        if cells[0] != str(i):
            raise ValueError(f"design.md's layer table: row {i} is numbered {cells[0]!r}")
        rooms = tuple("" if name == "__init__" else name.rstrip("/")
                      for name in re.findall(r"`([^`]+)`", cells[1]))
        if not rooms:
            raise ValueError(f"design.md's layer table: layer {i} names no room")
        layers.append(rooms)
    return layers


#: Bottom to top. A module may import its own room and any layer below it; rooms on one
#: row are peers that must not import each other.
LAYERS = read_layer_table(DESIGN.read_text())
RANK = {name: i for i, names in enumerate(LAYERS) for name in names}


def _modname(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_modname(p): p for p in PKG.rglob("*.py")}
PACKAGES = {m for m, p in MODULES.items() if p.name == "__init__.py"}


def _group(mod: str) -> str:
    """The top-level room of a module: 'control' for hybrid_impedance.control.task."""
    parts = mod.split(".")
    return parts[1] if len(parts) > 1 else ""


@dataclass(frozen=True)
class Edge:
    """One dependency of a module on another, where it is written and how."""

    source: str
    target: str
    line: int
    how: str  # "import", "TYPE_CHECKING import", "import_module", "module name as a string"

    def __str__(self) -> str:
        return f"{self.source} -> {self.target} (line {self.line}, {self.how})"


def _is_type_checking(test: ast.expr) -> bool:
    return ((isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
            or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


class _Imports(ast.NodeVisitor):
    """Every edge of one module (see the module's docstring for what counts)."""

    def __init__(self, mod: str):
        self.mod = mod
        self.package = mod if mod in PACKAGES else mod.rpartition(".")[0]
        self.edges: dict[str, Edge] = {}
        self.private: list[str] = []
        self.unresolved: list[str] = []
        self._typing = 0

    def _add(self, target: str, node: ast.AST, how: str) -> None:
        if target in MODULES and target != self.mod and target not in self.edges:
            self.edges[target] = Edge(self.mod, target, node.lineno, how)

    def _how(self) -> str:
        return "TYPE_CHECKING import" if self._typing else "import"

    def _resolve(self, name: str, level: int) -> str:
        if not level:
            return name
        base = self.package.split(".")
        base = base[:len(base) - (level - 1)]
        return ".".join(base + ([name] if name else []))

    def visit_If(self, node):
        if _is_type_checking(node.test):
            self._typing += 1
            for child in node.body:
                self.visit(child)
            self._typing -= 1
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_ImportFrom(self, node):
        target = self._resolve(node.module or "", node.level)
        if not target.startswith("hybrid_impedance"):
            return
        for alias in node.names:
            full = f"{target}.{alias.name}"
            if full in MODULES:
                self._add(full, node, self._how())
                continue
            self._add(target, node, self._how())
            if alias.name.startswith("_") and not alias.name.startswith("__"):
                self.private.append(f"{target}.{alias.name} (line {node.lineno})")

    def visit_Import(self, node):
        for alias in node.names:
            if alias.name.startswith("hybrid_impedance"):
                self._add(alias.name, node, self._how())

    def visit_Call(self, node):
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if name == "getLogger":  # a logger named after its package imports nothing
            return
        if name != "import_module" or not node.args:
            self.generic_visit(node)
            return
        arg = node.args[0]
        relative_to_me = len(node.args) > 1 and isinstance(node.args[1], ast.Name) and \
            node.args[1].id in ("__name__", "__package__")
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            level = len(arg.value) - len(arg.value.lstrip("."))
            self._add(self._resolve(arg.value[level:], level) if relative_to_me or not level
                      else arg.value, node, "import_module")
        elif (isinstance(arg, ast.JoinedStr) and relative_to_me and arg.values
              and isinstance(arg.values[0], ast.Constant) and arg.values[0].value == "."):
            # f".{name}" from a package's __getattr__: it may load any of its own submodules
            for sub in MODULES:
                if sub.rpartition(".")[0] == self.package and sub != self.mod:
                    self._add(sub, node, "import_module")
        else:
            self.unresolved.append(f"{self.mod} line {node.lineno}: {ast.unparse(node)}")
        for rest in node.args[1:]:
            self.visit(rest)

    def visit_Constant(self, node):
        # an entry point's value, "module:attribute", imports its module too
        if isinstance(node.value, str) and node.value.count(":") == 1:
            module = node.value.split(":")[0]
            if module in MODULES and module.startswith("hybrid_impedance."):
                self._add(module, node, "entry point as a string")
                return
        # the package's own name is also its distribution's (versions, metadata)
        if (isinstance(node.value, str) and node.value in MODULES
                and node.value != "hybrid_impedance"
                and (self.mod, node.value) not in NOT_MODULE_NAMES):
            self._add(node.value, node, "module name as a string")


def _graph():
    edges, private, unresolved = {}, {}, []
    for mod, path in MODULES.items():
        v = _Imports(mod)
        v.visit(ast.parse(path.read_text(), str(path)))
        edges[mod] = v.edges
        private[mod] = v.private
        unresolved += v.unresolved
    return edges, private, unresolved


EDGES, PRIVATE, UNRESOLVED = _graph()
GRAPH = {mod: set(targets) for mod, targets in EDGES.items()}


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return comps


def one_cycle(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """A shortest cycle through the first module of a strongly connected component."""
    start, inside = comp[0], set(comp)
    parent: dict[str, str] = {}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & inside):
            if w == start:
                path = [v]
                while path[-1] != start:
                    path.append(parent[path[-1]])
                return [start] + path[::-1][1:] + [start] if len(path) > 1 else [start, start]
            if w not in parent:
                parent[w] = v
                queue.append(w)
    raise AssertionError(f"no cycle through {start}")  # a component always has one


# ---- the table itself


def test_the_layer_table_is_read_from_design_md():
    # design.md's rows as the page shows them: 0 is the bottom, each room once
    rooms = [r for layer in LAYERS for r in layer]
    assert len(rooms) == len(set(rooms)), f"a room on two rows of design.md: {rooms}"
    assert RANK["errors"] == 0 and RANK[""] == len(LAYERS) - 1
    table = ("| layer | rooms | what |\n|---|---|---|\n| 0 | `a` | x |\n"
             "| 1 | `b/`, `c` (peers) | y |\n| 2 | `d/`, the package's `__init__` | z |\n")
    assert read_layer_table(f"{LAYER_SECTION}\n\nText.\n\n{table}\nMore.\n") == [
        ("a",), ("b", "c"), ("d", "")]
    with pytest.raises(ValueError, match="row 1 is numbered '2'"):
        read_layer_table(f"{LAYER_SECTION}\n{table.replace('| 1 |', '| 2 |')}")
    with pytest.raises(ValueError, match="no section"):
        read_layer_table(table)


def test_every_room_has_a_layer():
    rooms = {_group(m) for m in MODULES}
    assert rooms - set(RANK) == set(), "rooms of the package missing from design.md's table"
    assert set(RANK) - rooms == set(), "rooms of design.md's table the package does not have"


NUMBERS = {w: i for i, w in enumerate(
    "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen "
    "fifteen sixteen seventeen eighteen nineteen twenty".split())}


def test_design_md_counts_the_rooms_and_top_level_modules_there_are():
    m = re.search(r"The package is (\w+) rooms \(subpackages\) and (\w+) small top-level "
                  r"modules\s+\(([^)]*)\)", DESIGN.read_text())
    assert m, "design.md's sentence that counts the rooms"
    subpackages = {_group(p) for p in PACKAGES if p.count(".") >= 1}
    top = {p.stem for p in PKG.glob("*.py") if p.stem != "__init__"}
    assert NUMBERS[m.group(1)] == len(subpackages), sorted(subpackages)
    assert NUMBERS[m.group(2)] == len(top)
    assert set(re.findall(r"`(\w+)`", m.group(3))) == top


def test_the_top_level_stays_small():
    top = sorted(p.name for p in PKG.glob("*.py"))
    assert len(top) <= MAX_TOP_LEVEL_MODULES, top


# ---- the edges


def test_the_edge_reader_sees_every_kind_of_import(tmp_path):
    # the kinds that once hid cycles: an annotation's import and a module named by string
    src = ("from typing import TYPE_CHECKING\nimport importlib\n"
           "if TYPE_CHECKING:\n    from .model import RobotModel\n"
           "def f():\n    from ..kernels import plant\n"
           "    return importlib.import_module('hybrid_impedance.schema.case')\n"
           "BUILTINS = 'hybrid_impedance.studies.bench.scenarios'\n"
           "ENTRY = 'hybrid_impedance.control.estimators:IDEAL_ENTRY'\n")
    v = _Imports("hybrid_impedance.robot.urdf")
    v.visit(ast.parse(src))
    assert {t: e.how for t, e in v.edges.items()} == {
        "hybrid_impedance.robot.model": "TYPE_CHECKING import",
        "hybrid_impedance.kernels.plant": "import",
        "hybrid_impedance.schema.case": "import_module",
        "hybrid_impedance.studies.bench.scenarios": "module name as a string",
        "hybrid_impedance.control.estimators": "entry point as a string"}
    assert v.edges["hybrid_impedance.schema.case"].line == 7
    # what only looks like a module: the distribution's name, a logger's
    v = _Imports("hybrid_impedance.experiment.run_folder")
    v.visit(ast.parse("import logging\nV = {'hybrid_impedance': 1}\n"
                      "log = logging.getLogger('hybrid_impedance.plants')\n"))
    assert v.edges == {}


def test_what_only_looks_like_a_module_is_still_written_there():
    for (mod, text), what in NOT_MODULE_NAMES.items():
        assert repr(text).replace("'", '"') in MODULES[mod].read_text(), (mod, text, what)


def test_every_import_module_names_its_module():
    assert UNRESOLVED == [], "an import_module whose module the layer test cannot read"


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_no_module_imports_upward_or_sideways(mod):
    if mod == "hybrid_impedance":
        return
    me = _group(mod)
    bad = [f"{edge}: room {_group(edge.target)!r} is not below {me!r}"
           for edge in EDGES[mod].values()
           if _group(edge.target) != me and not RANK[_group(edge.target)] < RANK[me]]
    assert bad == []


def test_no_import_cycles():
    cycles = []
    for comp in strongly_connected(GRAPH):
        path = one_cycle(GRAPH, comp)
        cycles.append(" ; ".join(str(EDGES[a][b]) for a, b in zip(path, path[1:])))
    assert cycles == []


def test_the_cycle_finder_names_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}}
    assert strongly_connected(graph) == [["a", "b", "c"]]
    assert one_cycle(graph, ["a", "b", "c"]) == ["a", "b", "c", "a"]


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
    for mod, edges in EDGES.items():
        if _group(mod) == "control":
            bad = [str(e) for e in edges.values() if _group(e.target) in ("plants", "simulation")]
            assert bad == [], mod


REGISTRIES = ("COMPENSATORS", "ENVIRONMENTS", "PLANTS", "ESTIMATORS", "SENSORS", "SCENARIOS",
              "CONTACT_LAWS")


def test_the_registry_core_imports_nothing_above_it():
    # for typing neither: the contexts' robot and baseline are typed Any, described in words
    assert {e.target: e.how for e in EDGES["hybrid_impedance.registry"].values()} == {
        "hybrid_impedance.errors": "import"}


def test_importing_the_registry_registers_every_built_in():
    # its built-ins register from their own modules; the package's import imports each, so
    # the registry alone already lists all of them (and no look-up ran during the import):
    # importing every module of the package finds no built-in that was missing
    others = sorted(m for m in MODULES if not m.endswith("__main__"))
    code = (f"import importlib, json, hybrid_impedance.registry as r\n"
            f"names = {list(REGISTRIES)!r}\n"
            f"ready = [getattr(r, n)._ready for n in names]\n"
            f"first = {{n: getattr(r, n).names() for n in names}}\n"
            f"for m in {others!r}: importlib.import_module(m)\n"
            f"again = {{n: getattr(r, n)._entries for n in names}}\n"
            f"print(json.dumps([ready, first, {{n: list(e) for n, e in again.items()}},\n"
            f"  sorted({{e.spec.__module__ for d in again.values() for e in d.values()}})]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout
    ready, first, again, spec_modules = json.loads(out)
    assert ready == [False] * len(REGISTRIES)
    assert first == again
    assert all(len(first[n]) >= 1 for n in REGISTRIES)
    assert all(m.startswith("hybrid_impedance.") for m in spec_modules)  # no plug-in here


def test_importing_the_simulation_loads_neither_matplotlib_nor_meshcat():
    # the benchmark's workers import its runner and command: they draw no figure
    code = ("import sys, hybrid_impedance.simulation, hybrid_impedance.experiment, "
            "hybrid_impedance.studies.bench.runner, hybrid_impedance.cli.bench; "
            "print(sorted(m for m in ('matplotlib', 'meshcat') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == "[]"
