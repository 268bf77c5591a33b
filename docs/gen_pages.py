"""Pages generated at build time (mkdocs-gen-files), so none of them can drift from the code.

- ``index.md``: the README, with its links rewritten for the site.
- ``reference/api.md``: every name of ``hybrid_impedance.__all__``, documented as
  ``hybrid_impedance.<Name>`` (mkdocstrings follows the alias to where it is defined).
- ``reference/plugins.md``: the interfaces a user implements to plug in a piece of
  their own. One that is not exported from ``hybrid_impedance`` is found by its name
  in the package's modules and documented at ``obj.__module__``, wherever it lives today.
- ``reference/config.md``: every config key, from the schema (``config_reference.py``).
- ``tutorials/*.ipynb``: the notebooks ``docs/tutorials/*.py`` (jupytext ``py:percent``),
  executed beforehand by ``docs/execute_notebooks.py`` when its output is there
  (``build/docs/notebooks/``, or ``$HIC_DOCS_NOTEBOOKS``), else unexecuted.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import logging
import os
import pkgutil
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
PACKAGE = "hybrid_impedance"
log = logging.getLogger(f"mkdocs.plugins.{__name__}")

#: The interfaces a user implements, by public name, with what each is for. Their
#: helpers (the values they take or return) are listed after them.
PLUGINS = [
    ("Compensator", "Φ, the compensating signal added to the inner loop (eq 15): "
                    "`reset`, `output(x_t)`, `update(eps)`. Pass an instance as a case."),
    ("Environment", "what the tool touches: `force_and_rate(p_world, v_world, s)`. Pass "
                    "an instance as the wall (with `HybridTask(frame=...)` unless it is a "
                    "plane)."),
    ("Plant", "the true arm: another simulator or a real arm's driver: `reset(q0, dq0)`, "
              "`sense()`, `advance(tau, dt)`. Pass a factory as `plant=`."),
    ("Measurement", "what `Plant.sense()` returns."),
    ("PlantStep", "what `Plant.advance()` returns."),
    ("PoseReference", "a tool pose over time: `sample(t, p_start, R_start)`. Pass as "
                      "`motion=`."),
    ("ForceReference", "the desired force over time: `sample(t, n_axes)`. Pass as `force=`."),
    ("AccelerationEstimator", "the causal estimate of the task acceleration that ε needs "
                              "(eq 18–21): `reset(sample)`, `update(sample)`."),
    ("TaskSample", "what an acceleration estimator is given at each control sample."),
    ("Sensors", "what stands between the plant and the controller: `reset()`, "
                "`measure(k, q, dq, w_e)`, called once per control sample by the "
                "simulation loop (`simulate(..., sensors=)`); built from a `SensorSpec`."),
    ("SensorReading", "what `Sensors.measure` returns to the controller."),
]


def _package():
    if str(ROOT) not in sys.path:  # the checkout's package, not another installed copy
        sys.path.insert(0, str(ROOT))
    return importlib.import_module(PACKAGE)


def find(name: str) -> tuple[object, str, bool]:
    """(object, its documented path, whether it is exported) for a public name.

    An exported name is documented as ``hybrid_impedance.<name>``; another is looked
    for in the package's modules (the first that defines it) and documented where it
    is defined, ``obj.__module__``.
    """
    pkg = _package()
    if name in pkg.__all__:
        return getattr(pkg, name), f"{PACKAGE}.{name}", True
    for info in pkgutil.walk_packages(pkg.__path__, f"{PACKAGE}."):
        if info.name.endswith("__main__"):
            continue
        try:
            module = importlib.import_module(info.name)
        except Exception:  # noqa: BLE001 - an optional dependency missing: not there
            continue
        obj = getattr(module, name, None)
        if obj is not None and getattr(obj, "__module__", None) == info.name:
            return obj, f"{obj.__module__}.{name}", False
    raise LookupError(f"no public object named {name!r} in {PACKAGE}")


def _group(obj: object) -> str:
    """Which part of the API reference a public object belongs to (by what it is)."""
    from pydantic import BaseModel

    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return "Errors"
        if issubclass(obj, BaseModel) or obj.__name__.endswith("Spec"):
            return "Experiment sections (the config schema)"
        if inspect.isabstract(obj) or getattr(obj, "_is_protocol", False):
            return "Interfaces (see also the plug-in page)"
        return "Classes"
    return "Functions"


GROUP_ORDER = ["Experiment sections (the config schema)", "Classes",
               "Interfaces (see also the plug-in page)", "Functions", "Errors"]


def api_page() -> str:
    """``reference/api.md``: every name of ``__all__``, grouped by what it is."""
    pkg = _package()
    groups: dict[str, list[str]] = {g: [] for g in GROUP_ORDER}
    for name in sorted(pkg.__all__, key=str.lower):
        groups[_group(getattr(pkg, name))].append(name)
    out = ["# API reference", "",
           f"Every public name of the library: `{PACKAGE}.__all__` (version "
           f"{pkg.__version__}), generated when the site was built. Import them from the "
           f"package itself, `import {PACKAGE} as hi; hi.load_urdf(...)`; the module each "
           "one is defined in is an implementation detail that may move. "
           "[The library API](../api.md) shows them at work.", ""]
    for group, names in groups.items():
        if not names:
            continue
        out += [f"## {group}", "", " · ".join(f"[`{n}`](#{PACKAGE}.{n})" for n in names), ""]
        out += [f"::: {PACKAGE}.{n}\n" for n in names]
    return "\n".join(out)


def plugins_page() -> tuple[str, list[str]]:
    """``reference/plugins.md``, and the interfaces missing from ``__all__``."""
    out = ["# Plug-in interfaces", "",
           "The pieces a user replaces with their own: subclass (or, for a protocol, "
           "match) the interface and pass an instance through the API "
           "([api.md](../api.md#your-own-references), [engines.md](../engines.md), "
           "[beyond.md](../beyond.md)). Generated when the site was built.", "",
           "| interface | what it is for |", "|---|---|"]
    missing, body = [], []
    for name, role in PLUGINS:
        _, path, exported = find(name)
        if not exported:
            missing.append(name)
        note = "" if exported else (" (not exported from the package: documented where it "
                                    "is defined)")
        out.append(f"| [`{name}`](#{path}) | {role}{note} |")
        full = str(not exported).lower()  # the module path only where it is the only one
        body.append(f"::: {path}\n    options:\n      show_root_full_path: {full}\n")
    return "\n".join(out + [""] + body), missing


_LINK = re.compile(r"(!?)\[([^\]]*)\]\(([^)\s]+)\)")


def site_links(markdown: str, page_dir: str = "") -> str:
    """A Markdown file from the repository root, with its links made to work in the site.

    ``docs/x.md#a`` → ``x.md#a``; a link to another file of the repository (outside
    docs/) becomes its path as code, since the site has no copy of it.
    """

    def fix(m: re.Match) -> str:
        bang, text, target = m.groups()
        if re.match(r"^[a-z]+:|^#", target):
            return m.group(0)
        path = os.path.normpath(os.path.join(page_dir, target.split("#")[0]))
        anchor = target[len(target.split("#")[0]):]
        if path.startswith("docs" + os.sep):
            page = os.path.relpath(path, "docs")
            if page.startswith("tutorials" + os.sep) and page.endswith(".py"):
                page = page[:-len(".py")] + ".ipynb"  # a tutorial's page, not its source
            return f"{bang}[{text}]({page}{anchor})"
        shown = text.strip("`")
        return f"`{path}`" if shown == path or shown == target else f"{text} (`{path}`)"

    return _LINK.sub(fix, markdown)


def notebooks() -> None:
    """The tutorials, executed beforehand when they were, else as plain notebooks."""
    import jupytext
    import mkdocs_gen_files

    executed = Path(os.environ.get("HIC_DOCS_NOTEBOOKS", ROOT / "build" / "docs" / "notebooks"))
    for src in sorted((DOCS / "tutorials").glob("*.py")):
        done = executed / f"{src.stem}.ipynb"
        if done.exists() and done.stat().st_mtime >= src.stat().st_mtime:
            text = done.read_text(encoding="utf-8")
        elif os.environ.get("HIC_DOCS_REQUIRE_EXECUTED"):  # docs/build.sh: CI's build
            raise FileNotFoundError(f"{done}: {src.name} was not executed (or is older "
                                    "than its source)")
        else:
            log.info("%s: not executed (run docs/build.sh); rendered without outputs",
                     src.name)
            text = jupytext.writes(jupytext.read(src), fmt="ipynb")
        with mkdocs_gen_files.open(f"tutorials/{src.stem}.ipynb", "w") as f:
            f.write(notebook_links(text, src.name))


GENERATED = ("index.md", "reference/api.md", "reference/plugins.md", "reference/config.md")


def notebook_links(text: str, source: str) -> str:
    """A notebook's links to the site's pages (``../api.md#x``) as the URLs they become.

    mkdocs checks and rewrites the links of Markdown pages, not of notebooks: here a
    link to a missing page stops the build, as ``--strict`` does for a page.
    """
    import nbformat

    nb = nbformat.reads(text, as_version=4)

    def fix(m: re.Match) -> str:
        bang, label, target = m.groups()
        path, _, anchor = target.partition("#")
        if re.match(r"^[a-z]+:", target) or not path.endswith(".md"):
            return m.group(0)
        page = os.path.normpath(os.path.join("tutorials", path))
        if not (DOCS / page).exists() and page not in GENERATED:
            raise FileNotFoundError(f"tutorials/{source}: link to {target}, no such page")
        url = "" if page == "index.md" else page[:-len(".md")] + "/"
        return f"{bang}[{label}](../../{url}{'#' + anchor if anchor else ''})"

    for cell in nb.cells:
        if cell.cell_type == "markdown":
            cell.source = _LINK.sub(fix, cell.source)
    return nbformat.writes(nb)


def _config_reference():
    spec = importlib.util.spec_from_file_location("config_reference", DOCS / "config_reference.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules["config_reference"] = module
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module


def main() -> None:
    """Write every generated page."""
    import mkdocs_gen_files  # the docs extra; the rest of this module needs only the package

    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    with mkdocs_gen_files.open("index.md", "w") as f:
        f.write(site_links(readme))
    with mkdocs_gen_files.open("reference/api.md", "w") as f:
        f.write(api_page())
    page, missing = plugins_page()
    if missing:
        log.info("plug-in interfaces not in %s.__all__: %s", PACKAGE, ", ".join(missing))
    with mkdocs_gen_files.open("reference/plugins.md", "w") as f:
        f.write(page)
    with mkdocs_gen_files.open("reference/config.md", "w") as f:
        f.write(_config_reference().markdown())
    notebooks()


if __name__ in ("__main__", "<run_path>"):  # mkdocs-gen-files runs it with runpy
    main()
