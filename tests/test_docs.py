"""The documentation site's generated pages: the config reference covers every shipped key.

The site itself (``mkdocs build --strict``, the executed tutorials) is built by
``docs/build.sh``; these tests need only the package, so they run in the suite.
"""

import importlib.util
import re
import sys

import pytest
import yaml

import hybrid_impedance as hi

from .conftest import ROOT

DOCS = ROOT / "docs"


def _module(name):
    """A script of docs/ imported by path (docs/ is not a package)."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, DOCS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def reference():
    return _module("config_reference")


def _flat(mapping, prefix=""):
    """Dotted keys of a nested mapping (lists are values: not descended into)."""
    for key, value in mapping.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        yield path
        if isinstance(value, dict):
            yield from _flat(value, path)


def _is_sweep(data):
    from hybrid_impedance.studies.sweep import SweepSpec

    return "parameters" in data and set(data) <= set(SweepSpec.model_fields)


def _config_keys(data):
    """Every config key a shipped file spells, as the reference names it.

    A config: its base keys, each case's override keys (without ``cases.<case>.``) and
    ``compare`` (whose entries are case and metric names, not keys). A sweep file: not
    its own keys (``method``, ``parameters``, ...), but the config keys it varies and
    overrides, indices (``task.Kd.1``) dropped.
    """
    if _is_sweep(data):
        keys = list(data.get("overrides", {}))
        for p in data["parameters"]:
            keys += [p["key"]] if "key" in p else list(p.get("keys", []))
        out = set()
        for k in keys:
            k = re.sub(r"^cases\.[^.]+\.", "", k)
            out.add(".".join(part for part in k.split(".") if not part.isdigit()))
        return out
    out = set()
    for key in _flat({k: v for k, v in data.items() if k not in ("cases", "compare")}):
        out.add(key)
    for case in (data.get("cases") or {}).values():
        out |= set(_flat(case or {}))
    out |= {k for k in ("cases", "compare") if k in data}
    return out


SHIPPED = sorted((ROOT / "configs").glob("*.yaml"))


def test_configs_are_found():
    assert len(SHIPPED) >= 5, SHIPPED  # the check below must not pass on no file


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_key_of_a_shipped_config_is_in_the_reference(reference, path):
    data = yaml.safe_load(path.read_text())
    missing = sorted(_config_keys(data) - reference.keys())
    assert not missing, f"{path.name}: keys not in the generated config reference: {missing}"


def test_reference_has_types_defaults_and_units(reference):
    rows = {(r.key, r.variant): r for r in reference.rows()}
    by_key = {r.key: r for r in reference.rows()}
    # units from Attributes blocks, a sibling's Attributes, and field comments
    assert by_key["robot.friction.viscous"].unit == "N·m·s/rad"
    assert by_key["task.Kd"].unit == "N/m (N·m/rad)"
    assert by_key["wall.K"].unit == "N/m"
    assert by_key["sensors.force.cutoff"].unit == "Hz"
    # defaults and required keys, from the schema
    assert by_key["simulation.control_period"].default == "`0.001`"
    assert by_key["robot.urdf"].default == "required"
    assert by_key["task.singularity.sigma_threshold"].default == "`0.05`"
    # both members of the compensator union, each with its keys
    assert ("compensator.type", "NoCompensation") in rows
    assert ("compensator.hidden", "NeuralNetwork") in rows
    assert by_key["compensator.learning.rule"].type.startswith('"backprop"')


def test_reference_follows_the_schema(reference):
    """A field added to a section appears without touching the generator."""
    from hybrid_impedance.schema import Case

    keys = reference.keys()
    assert set(Case.model_fields) <= keys
    page = reference.markdown()
    assert all(f"`{k}`" in page for k in keys)


def test_unit_extraction(reference):
    u = reference.unit_of
    assert u("desired inertia per axis, kg (kg·m² on rotational axes).") == \
        "kg (kg·m² on rotational axes)"
    assert u("velocity, rad/s, below which the Coulomb term is smoothed") == "rad/s"
    assert u("s; the pose is held before and after.") == "s"
    assert u("the filter's cut-off frequency, Hz (below the Nyquist frequency 1 / (2 dt)).") \
        == "Hz"
    assert u("log-sigmoid neurons.") == ""


def test_api_reference_documents_every_public_name_by_its_public_path():
    pages = _module("gen_pages")
    page = pages.api_page()
    for name in hi.__all__:
        assert f"::: hybrid_impedance.{name}\n" in page, name


def test_plugin_interfaces_resolve_to_the_objects_they_name():
    pages = _module("gen_pages")
    for name, _ in pages.PLUGINS:
        obj, path, exported = pages.find(name)
        module, attr = path.rsplit(".", 1)
        assert attr == name and getattr(importlib.import_module(module), name) is obj
        assert exported == (name in hi.__all__)


def test_readme_links_work_in_the_site():
    pages = _module("gen_pages")
    index = pages.site_links((ROOT / "README.md").read_text())
    for target in re.findall(r"\]\(([^)\s]+)\)", index):
        if re.match(r"^[a-z]+:|^#", target):
            continue
        page = target.split("#")[0]
        if page.startswith("tutorials/") and page.endswith(".ipynb"):  # built from its .py
            page = page[:-len(".ipynb")] + ".py"
        assert (DOCS / page).exists(), target

