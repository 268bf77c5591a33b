"""What the docs and the docstrings say can be imported, imported (issue 25, item 6).

Two kinds of claim are read from docs/, README.md, CONTRIBUTING.md and every docstring
of the package:

* an import statement (``from hybrid_impedance.x import a, b``, ``import
  hybrid_impedance.x``), in a code block or inline: it must run;
* a sentence that says names are "importable from" a module: the code-formatted names
  before the phrase must be attributes of every module named after it (``here`` is the
  docstring's own module), the same object where the name is written with its full path.
  "every name importable from here" in a package's docstring claims the public names of
  the submodules it names; docs/api.md's "All names below are importable from
  `hybrid_impedance`" claims the first names of its table's rows. A sentence of neither
  form fails: write it so that it can be checked.
"""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hybrid_impedance"
TEXTS = sorted([*ROOT.glob("docs/**/*.md"), *ROOT.glob("docs/tutorials/*.py"),
                ROOT / "README.md", ROOT / "CONTRIBUTING.md"])

IMPORT = re.compile(r"from\s+(hybrid_impedance[\w.]*)\s+import\s+"
                    r"(\([^)]*\)|[\w, ]+(?:\s+as\s+\w+)?)"
                    r"|(?<![\w.])import\s+(hybrid_impedance[\w.]*)")
CODE_REF = re.compile(r":(?:mod|class|func|data|meth|attr|exc):`~?([\w.]+)`"
                      r"|``([\w.]+)``|`([\w.]+)`")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in PKG.rglob("*.py")}


def _docstrings(path: Path) -> list[tuple[int, str]]:
    """(line, text) of the module's, its classes' and its functions' docstrings."""
    tree = ast.parse(path.read_text())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc:
                line = node.body[0].lineno if node.body else 1
                out.append((line, doc))
    return out


def _sources():
    """(where, module the text belongs to or None, text) of every text that may claim."""
    for path in TEXTS:
        yield str(path.relative_to(ROOT)), None, path.read_text()
    for mod, path in sorted(MODULES.items()):
        for line, doc in _docstrings(path):
            yield f"{path.relative_to(ROOT)}:{line}", mod, doc


SOURCES = list(_sources())


def _imports():
    for where, _mod, text in SOURCES:
        for m in IMPORT.finditer(text):
            if m.group(3):
                yield where, m.group(3), ()
                continue
            names = re.sub(r"#.*", "", m.group(2)).strip("() \n")
            yield where, m.group(1), tuple(
                n.split(" as ")[0].strip() for n in names.replace("\n", ",").split(",")
                if n.strip())


IMPORTS = sorted(set(_imports()))


def test_the_import_reader_finds_both_forms():
    text = ("```python\nfrom hybrid_impedance.schema.base import (\n"
            "    PosFloat,  # a\n    Spec,\n)\n"
            "import hybrid_impedance.viz\n```\nand `from hybrid_impedance import viz as v`.")
    found = [(m.group(1) or m.group(3), m.group(2)) for m in IMPORT.finditer(text)]
    assert [f[0] for f in found] == ["hybrid_impedance.schema.base", "hybrid_impedance.viz",
                                     "hybrid_impedance"]
    assert len(IMPORTS) > 20  # docs/api.md's plug-in files alone have more


@pytest.mark.parametrize("where,module,names", IMPORTS, ids=lambda v: str(v)[:60])
def test_every_import_in_the_docs_imports(where, module, names):
    mod = importlib.import_module(module)
    missing = [n for n in names if not hasattr(mod, n) and f"{module}.{n}" not in MODULES]
    assert missing == [], f"{where}: 'from {module} import ...' has no {missing}"


def _resolve_module(ref: str, here: str | None) -> str | None:
    """The module a reference names, or None: full, relative to ``here``, or a short name."""
    if ref == "here":
        return here
    if ref.startswith(".") and here:
        package = here if MODULES[here].name == "__init__.py" else here.rpartition(".")[0]
        return f"{package}{ref}" if f"{package}{ref}" in MODULES else None
    return ref if ref in MODULES else None


def _sentences(text: str):
    flat = re.sub(r"\s+", " ", text)
    return re.split(r"(?<=[.:;])\s+(?=[A-Z`:*(])", flat)


def _api_table_names(text: str) -> list[tuple[str, tuple[str, ...]]]:
    """docs/api.md's "The pieces" table: (dotted name, the modules its row notes)."""
    table = text.split("All names below are importable from", 1)[1].split("\n\n", 2)[1]
    rows = []
    for line in table.splitlines()[2:]:
        cell = line.strip("|").split("|")[0]
        notes = re.findall(r"\(((?:`[\w.]+`(?:, )?)+)(?:,[^)]*)?\)", cell)
        modules = tuple(n for note in notes for n in re.findall(r"`([\w.]+)`", note))
        for span in re.findall(r"`([^`]+)`", cell):
            m = re.match(r"([A-Za-z_][\w.]*)(\(|$)", span)
            if m and span not in modules and not span.startswith("."):
                rows.append((m.group(1), modules))
    return rows


def _public(module: str) -> tuple[str, ...]:
    """A module's ``__all__``, or else the public classes and functions it defines."""
    mod = importlib.import_module(module)
    if hasattr(mod, "__all__"):
        return tuple(mod.__all__)
    return tuple(n for n, v in vars(mod).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == module and callable(v))


def _claims():
    """(where, names, modules) of every "importable from" sentence; names None: unreadable."""
    for where, here, text in SOURCES:
        if "importable from" not in text:
            continue
        if "All names below are importable from `hybrid_impedance`" in text:
            for name, modules in _api_table_names(text):
                yield f"{where} (table)", (name,), ("hybrid_impedance",), modules
        for sentence in _sentences(text):
            if "importable from" not in sentence or "All names below" in sentence:
                continue
            before, after = sentence.split("importable from", 1)
            refs = [next(g for g in m.groups() if g) for m in CODE_REF.finditer(before)]
            targets = [_resolve_module(r, here) for r in
                       [next(g for g in m.groups() if g) for m in CODE_REF.finditer(after)]
                       + (["here"] if re.match(r"\s*here\b", after) else [])]
            targets = [t for t in targets if t]
            if re.search(r"every name (is )?importable from here", sentence) and here:
                # the submodules the docstring names (:mod:`.plant`): their public names
                subs = [_resolve_module(r, here) for r in
                        [next(g for g in m.groups() if g) for m in CODE_REF.finditer(text)]
                        if r.startswith(".")]
                names = tuple(n for s in subs if s for n in _public(s))
                yield where, names or None, (here,), ()
                continue
            names = tuple(r for r in refs if _resolve_module(r, here) is None)
            yield where, (names or None) if targets else None, tuple(targets), ()


CLAIMS = list(_claims())


def test_importable_from_claims_are_found():
    assert any("api.md (table)" in c[0] for c in CLAIMS)
    assert len(CLAIMS) > 20


@pytest.mark.parametrize("where,names,modules,notes", CLAIMS, ids=lambda v: str(v)[:60])
def test_every_importable_from_claim_holds(where, names, modules, notes):
    assert names is not None and modules, (
        f"{where}: an 'importable from' sentence that names no code-formatted name or "
        "module the test can read")
    for module in modules:
        mod = importlib.import_module(module)
        for name in names:
            head, *rest = name.split(".")
            if head.startswith("hybrid_impedance"):  # a full path: that very object
                owner, _, attr = name.rpartition(".")
                while owner not in MODULES:  # a method's path: its class's module
                    owner, _, outer = owner.rpartition(".")
                    attr = outer
                obj = getattr(importlib.import_module(owner), attr)
                assert getattr(mod, attr, None) is obj, f"{where}: {module} has no {name}"
                continue
            obj = getattr(mod, head, None)
            assert obj is not None, f"{where}: {module} has no {head}"
            for part in rest:
                obj = getattr(obj, part, None)
                assert obj is not None, f"{where}: {module}.{name} does not resolve"
            if notes:  # the row's note names the module it is defined in
                homes = [m for m in MODULES if m.rsplit(".", 1)[-1] in notes]
                assert any(getattr(importlib.import_module(h), head, None) is getattr(mod, head)
                           for h in homes), f"{where}: {head} is in none of {notes}"



#: The modules a plug-in author imports (docs/api.md's recipes, CONTRIBUTING.md's): each
#: has an ``__all__``, every name in it exists, and every name the docs import from it is
#: in it (issue 25, item 5's last clause).
PLUGIN_MODULES = sorted(
    {m for m in MODULES if m.startswith(("hybrid_impedance.control.compensators",
                                         "hybrid_impedance.studies.bench.scenarios",
                                         "hybrid_impedance.schema"))}
    | {"hybrid_impedance.plants", "hybrid_impedance.plants.base",
       "hybrid_impedance.plants.environments", "hybrid_impedance.registry",
       "hybrid_impedance.errors", "hybrid_impedance.control.estimators",
       "hybrid_impedance.simulation.sensors", "hybrid_impedance.schema.config"}
    | {module for _where, module, names in IMPORTS if names and module in MODULES})


@pytest.mark.parametrize("module", PLUGIN_MODULES)
def test_every_module_plugin_authors_import_has_all(module):
    mod = importlib.import_module(module)
    assert hasattr(mod, "__all__"), f"{module} has no __all__"
    assert len(set(mod.__all__)) == len(mod.__all__), f"{module}.__all__ repeats a name"
    assert [n for n in mod.__all__ if not hasattr(mod, n)] == [], module
    imported = {n for _where, m, names in IMPORTS if m == module for n in names
                if f"{module}.{n}" not in MODULES}  # a submodule is not a name of __all__
    assert imported - set(mod.__all__) == set(), f"the docs import these from {module}"
