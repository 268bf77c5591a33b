"""The built-ins are the package's own entry points: one list, checked, and what it guards.

``pyproject.toml`` lists every built-in under the groups a plug-in uses;
``hybrid_impedance.entry_points.BUILTINS`` is the same list, which the registries
register from (an install's metadata may be stale or missing). Then: a plug-in cannot
take a built-in's name, the package's own (possibly stale) metadata is not read, and a
factory of the earlier signatures still runs, with one warning.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from typing import Literal

import pytest
import tomllib

from hybrid_impedance import registry
from hybrid_impedance.entry_points import BUILTINS, REGISTRIES
from hybrid_impedance.errors import PluginError
from hybrid_impedance.registry import Entry, Registry
from hybrid_impedance.schema.base import PosFloat, Spec

from .conftest import ROOT
from .test_plugins import install


def test_pyproject_lists_exactly_the_builtins_in_their_order():
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    ours = {g: tuple(v.items()) for g, v in eps.items() if g.startswith("hybrid_impedance.")}
    assert ours == BUILTINS
    assert list(ours) == list(BUILTINS)


def test_every_builtin_is_registered_first_in_its_registry_and_is_the_listed_object():
    from importlib import metadata

    assert set(REGISTRIES) == {r.group for r in (getattr(registry, n) for n in registry.__all__)
                               if isinstance(r, Registry)}
    for group, entries in BUILTINS.items():
        reg = REGISTRIES[group]
        names = [name for name, _ in entries]
        assert list(reg.names()[:len(names)]) == names, group
        for name, value in entries:
            assert reg.entry(name) is metadata.EntryPoint(name, value, group).load()
            # each entry is defined in the module that defines its section type's tag
            module = value.split(":")[0]
            assert reg.entry(name).spec.__module__ == module or \
                value.startswith("hybrid_impedance.studies.bench.scenarios."), value


def test_stale_metadata_of_the_package_itself_is_not_read(tmp_path):
    # an install whose metadata names an attribute that no longer exists (an editable
    # install of an older tree): the built-ins come from the package's list all the same
    site = install(tmp_path / "site", {}, "hybrid-impedance-stale")
    info = next(site.glob("*.dist-info"))
    (info / "entry_points.txt").write_text(
        "[hybrid_impedance.compensators]\nnn = hybrid_impedance.schema.compensator:GONE\n")
    code = ("import hybrid_impedance.registry as r; print(' '.join(r.COMPENSATORS.names()))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=ROOT, env={"PYTHONPATH": f"{site}:{ROOT}", "PATH": ""},
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [n for n, _ in BUILTINS["hybrid_impedance.compensators"]]


def test_a_plugin_cannot_replace_a_builtin(tmp_path):
    code = ("from typing import Literal\n"
            "from hybrid_impedance.registry import Entry\n"
            "from hybrid_impedance.schema.base import Spec\n"
            "class Mine(Spec):\n    type: Literal['nn'] = 'nn'\n"
            "ENTRY = Entry('nn', Mine, lambda spec, ctx: None)\n")
    site = install(tmp_path / "site", {"hic_mine.py": code}, "hic-mine")
    info = next(site.glob("*.dist-info"))
    (info / "entry_points.txt").write_text("[hybrid_impedance.compensators]\n"
                                           "nn = hic_mine:ENTRY\n")
    run = "import hybrid_impedance.registry as r; r.COMPENSATORS.names()"
    proc = subprocess.run([sys.executable, "-c", run], capture_output=True, text=True,
                          cwd=ROOT, env={"PYTHONPATH": f"{site}:{ROOT}", "PATH": ""},
                          timeout=300)
    last = proc.stderr.strip().splitlines()[-1]
    assert proc.returncode == 1 and last.startswith("hybrid_impedance.errors.PluginError")
    assert ("plug-in 'nn' (hic_mine:ENTRY) takes the name of the compensator 'nn' already "
            "registered (hybrid_impedance.schema.compensator.NeuralNetwork)") in last


class _Old(Spec):
    name: Literal["old"] = "old"
    gain: PosFloat = 2.0


@pytest.mark.parametrize("reg,factory,ctx,expect", [
    (registry.ENVIRONMENTS, lambda spec: ("env", spec.gain), registry.EnvironmentContext(),
     ("env", 2.0)),
    (registry.ESTIMATORS, lambda spec, dt: ("est", spec.gain * dt),
     registry.EstimatorContext(0.5), ("est", 1.0)),
    (registry.SENSORS, lambda spec, n, dt: ("sens", n, dt), registry.SensorContext(3, 0.5),
     ("sens", 3, 0.5)),
    (registry.SCENARIOS, lambda spec, arm: ("arm", arm), registry.ScenarioContext("facts"),
     ("arm", "facts")),
])
def test_a_factory_of_the_earlier_signature_runs_with_one_warning(reg, factory, ctx, expect):
    tag = reg.tag
    Old = type("Old", (Spec,), {"__annotations__": {tag: Literal["old"], "gain": PosFloat},
                                tag: "old", "gain": 2.0})
    spec = Old()
    with pytest.warns(FutureWarning, match=r"factory\(spec.*\) is the signature of") as rec:
        reg.register(Entry("old", Old, factory))
    try:
        assert len(rec) == 1 and str(rec[0].message).count("\n") == 0
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no second warning when it runs
            assert reg.build(spec, ctx) == expect
            assert reg.build(spec, ctx) == expect
    finally:
        reg.unregister("old")


def test_a_factory_of_the_new_signature_gets_the_context_and_no_warning():
    seen = []

    class New(Spec):
        estimator: Literal["new"] = "new"

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        registry.ESTIMATORS.register(Entry("new", New, lambda spec, ctx: seen.append(ctx)))
    try:
        ctx = registry.EstimatorContext(1e-3)
        registry.ESTIMATORS.build(New(), ctx)
        assert seen == [ctx]
        with pytest.raises(TypeError, match="estimator factories take a EstimatorContext, "
                                            "got float, float"):
            registry.ESTIMATORS.build(New(), 1e-3, 1e-3)
        # the earlier call, build(spec, dt): the context from its arguments, with a warning
        with pytest.warns(FutureWarning, match=r"build\(spec, dt\) is the call of"):
            registry.ESTIMATORS.build(New(), 2e-3)
        assert seen[-1] == registry.EstimatorContext(2e-3)
    finally:
        registry.ESTIMATORS.unregister("new")
    with pytest.raises(PluginError, match="needs a field estimator"):
        registry.ESTIMATORS.register(Entry("x", _Old, lambda spec, ctx: None))
