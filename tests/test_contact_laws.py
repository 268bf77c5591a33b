"""Contact laws are a registry: a plug-in law on a flat wall, a cylinder and a step, and MuJoCo.

The plug-in is installed as a real entry point (a throwaway ``*.dist-info`` on
``sys.path``, as tests/test_plugins.py installs docs/api.md's files) and run in a
fresh interpreter, which discovers it through ``importlib.metadata``. It
re-implements the paper's Mills–Lockhorst law (eq 8–9) in Python, so on each
surface it must give what the built-in, compiled law gives: the same run to the
last bit.
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Literal

import numpy as np
import pytest

from hybrid_impedance.errors import ConfigError, ParameterError
from hybrid_impedance.plants.contact import KelvinVoigtLaw, LawWall, MillsLockhorstLaw, law_force
from hybrid_impedance.plants.environments import NO_FORCE, KelvinVoigtWall, MillsLockhorstWall

from .conftest import PAPER, ROOT
from .test_plugins import install, recipe_files

PLUGIN = '''
"""The Mills-Lockhorst law again, in Python: f = (Ke1 + Ke2) d - Ke2 x, x' = Ke2/Be (d - x)."""

from typing import Literal

import numpy as np

from hybrid_impedance.plants.contact import ContactLaw
from hybrid_impedance.registry import ContactLawContext, Entry
from hybrid_impedance.schema.base import PosFloat, Spec


class MlsAgain(Spec):
    """``law: {law: mls_again, Ke1, Ke2, Be}``."""

    law: Literal["mls_again"] = "mls_again"
    Ke1: PosFloat
    Ke2: PosFloat
    Be: PosFloat


class MlsAgainLaw(ContactLaw):
    n_states = 1
    uses_velocity = False
    mujoco_refusal = "a spring in series with a damper is no MuJoCo contact"

    def __init__(self, Ke1, Ke2, Be):
        self.a, self.b, self.c = Ke1 + Ke2, Ke2, Ke2 / Be

    def normal_force(self, depth, rate, s):
        x = s[0]
        if depth <= 0.0:
            return 0.0, np.array([-self.c * x])       # relaxes out of contact
        return self.a * depth - self.b * x, np.array([self.c * (depth - x)])


def build(spec: MlsAgain, ctx: ContactLawContext) -> ContactLaw:
    return MlsAgainLaw(spec.Ke1, spec.Ke2, spec.Be)


ENTRY = Entry("mls_again", MlsAgain, build)
'''

K1, K2, B = 1e4, 2e4, 100.0
MLS = {"Ke1": K1, "Ke2": K2, "Be": B}
PLANE = {"point": [0.432, 0, 0], "normal": [-1, 0, 0], "tangent": [0, 0, 1]}
CYL = {"model": "cylinder", "point": [1.432, 0, 0], "axis": [0, 1, 0], "radius": 1.0}
STEP = {"model": "stepped", "point": [0.432, 0, 0], "normal": [-1, 0, 0], "tangent": [0, 0, 1],
        "at": 0.01, "depth": 0.0005}  # crossed at about 0.5 s
FRAME = {"rotation": [[0, 0, 1], [0, -1, 0], [1, 0, 0]], "position": [0.432, 0, 0]}

#: label -> (wall section, needs task.frame): each surface with the built-in law, then the plug-in
WALLS = {
    "flat_builtin": ({"model": "mills_lockhorst", **PLANE, **MLS}, False),
    "flat_plugin": ({"model": "plane", **PLANE, "law": {"law": "mls_again", **MLS}}, False),
    "flat_section": ({"model": "plane", **PLANE, "law": {"law": "mills_lockhorst", **MLS}},
                     False),
    "cylinder_builtin": ({**CYL, **MLS}, True),
    "cylinder_plugin": ({**CYL, "law": {"law": "mls_again", **MLS}}, True),
    "stepped_builtin": ({**STEP, **MLS}, False),
    "stepped_plugin": ({**STEP, "law": {"law": "mls_again", **MLS}}, False),
    # docs/api.md's law, on the cylinder
    "cylinder_hc": ({**CYL, "law": {"law": "hunt_crossley", "K": 1e6, "B": 0.1, "n": 1.5}},
                    True),
}

SCRIPT = '''
import json, sys
import numpy as np
import yaml
from hybrid_impedance.control.compensators import NoCompensator
from hybrid_impedance.errors import ConfigError
from hybrid_impedance.experiment.build import build_case
from hybrid_impedance.schema.config import parse_config

paper, walls, frame = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
out = {}
def case(wall, needs_frame, plant=None):
    raw = yaml.safe_load(open(paper).read())
    raw.pop("cases"), raw.pop("compare")
    raw["wall"] = wall
    if needs_frame:
        raw["task"]["frame"] = frame
    raw["simulation"]["duration"] = 0.6
    raw["task"]["force"] = {"end": 10.0, "duration": 0.3}  # pressing by 0.3 s
    if plant:
        raw["plant"] = plant
    return parse_config(raw, __import__('pathlib').Path(paper).parent).base
for label, (wall, needs_frame) in walls.items():
    sc = build_case(case(wall, needs_frame))
    r = sc.run(NoCompensator(sc.task.m))
    out[label] = {"env": type(sc.environment).__name__, "completed": r.completed,
                  **{k: getattr(r, k).tolist() for k in ("q", "tau", "f_e")}}
try:
    build_case(case(walls["flat_plugin"][0], False, {"engine": "mujoco"}))
    out["mujoco"] = "built"
except ConfigError as exc:
    out["mujoco"] = str(exc)
print(json.dumps(out))
'''


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    doc = recipe_files()["hic_hunt_crossley_law.py"]
    site = install(tmp_path_factory.mktemp("site"),
                   {"hic_mls_again.py": PLUGIN, "hic_hunt_crossley_law.py": doc}, "hic-law")
    info = next(site.glob("*.dist-info"))
    (info / "entry_points.txt").write_text("[hybrid_impedance.contact_laws]\n"
                                           "mls_again = hic_mls_again:ENTRY\n"
                                           "hunt_crossley = hic_hunt_crossley_law:ENTRY\n")
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(PAPER), json.dumps(WALLS),
                           json.dumps(FRAME)], capture_output=True, text=True, cwd=ROOT,
                          env={"PYTHONPATH": f"{site}:{ROOT}", "PATH": "",
                               "MPLBACKEND": "Agg"}, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


@pytest.mark.parametrize("surface", ["flat", "cylinder", "stepped"])
def test_a_plugin_law_equals_the_builtin_law_bit_for_bit_on_every_surface(runs, surface):
    builtin, plugin = runs[f"{surface}_builtin"], runs[f"{surface}_plugin"]
    assert builtin["completed"] and plugin["completed"]
    # the plug-in's plane is a LawWall (its force from Python); the built-in's compiled
    assert plugin["env"] == {"flat": "LawWall", "cylinder": "CylinderWall",
                             "stepped": "SteppedWall"}[surface]
    for key in ("q", "tau", "f_e"):
        assert np.array_equal(builtin[key], plugin[key]), (surface, key)
    f = np.linalg.norm(np.asarray(plugin["f_e"]), axis=1)
    assert f[-1] > 5.0  # pressing at the end: the runs compare a contact, not free motion
    if surface == "stepped":  # and the step was crossed: the run is not the flat wall's
        flat = np.linalg.norm(np.asarray(runs["flat_builtin"]["f_e"]), axis=1)
        assert np.abs(f - flat).max() > 0.5


def test_the_documented_law_presses_a_cylinder(runs):
    # docs/api.md's Hunt-Crossley law on the curved surface: the force loop regulates the
    # force, whatever the law, so it ends where the paper's law ends, not where it starts
    hc, ml = runs["cylinder_hc"], runs["cylinder_builtin"]
    assert hc["completed"] and hc["env"] == "CylinderWall"
    f_hc, f_ml = (np.linalg.norm(np.asarray(r["f_e"]), axis=1) for r in (hc, ml))
    assert f_hc[-1] == pytest.approx(f_ml[-1], rel=0.05) and f_hc[-1] > 5.0
    assert not np.array_equal(f_hc, f_ml)


def test_a_builtin_law_as_a_section_is_the_builtin_wall(runs):
    assert runs["flat_section"]["env"] == "MillsLockhorstWall"
    for key in ("q", "tau", "f_e"):
        assert runs["flat_section"][key] == runs["flat_builtin"][key]


def test_mujoco_refuses_a_plugin_law_with_its_reason(runs):
    assert runs["mujoco"] == ("wall.law: the contact law MlsAgainLaw is not a MuJoCo contact: "
                              "a spring in series with a damper is no MuJoCo contact")


# ---- in process: the built-in laws are the compiled walls' equations


@pytest.mark.parametrize("depth, x", [(1e-3, 2e-4), (1e-3, 5e-3), (-1e-3, 2e-4)])
def test_the_mills_lockhorst_law_is_eq_8_and_9(depth, x):
    law = MillsLockhorstLaw(K1, K2, B)
    f, ds = law.normal_force(depth, 0.0, np.array([x]))
    if depth <= 0:
        assert f == 0.0 and ds[0] == pytest.approx(-K2 / B * x, rel=1e-15)
    else:
        assert f == pytest.approx(max((K1 + K2) * depth - K2 * x, 0.0), rel=1e-14, abs=0)
        assert ds[0] == pytest.approx(K2 / B * (depth - x), rel=1e-14)


def test_the_kelvin_voigt_law_is_a_spring_damper():
    law = KelvinVoigtLaw(1e4, 50.0, 1e-3)
    f, ds = law.normal_force(2e-3, 0.1, np.zeros(0))
    assert f == pytest.approx(1e4 * 3e-3 + 50.0 * 0.1, rel=1e-14) and ds.shape == (0,)
    assert law.normal_force(-2e-3, 0.1, np.zeros(0))[0] == 0.0


def test_a_law_wall_pushes_along_its_normal_and_only_pushes():
    n = np.array([0.0, 0.6, 0.8])
    point = np.array([0.1, 0.2, 0.3])
    wall = LawWall(point, n, MillsLockhorstLaw(K1, K2, B))
    builtin = MillsLockhorstWall(point, n, K1, K2, B)
    for p in (point - 1e-3 * n, point + 1e-3 * n):
        for x in (0.0, 1e-4, 5e-3):
            F, ds = wall.force_and_rate(p, None, np.array([x]))
            G, es = builtin.force_and_rate(p, None, np.array([x]))
            np.testing.assert_array_equal(F, G)
            np.testing.assert_array_equal(ds, es)
    assert law_force(MillsLockhorstLaw(K1, K2, B), n, float(n @ point), point + n, None,
                     np.zeros(1))[0] is NO_FORCE


def test_the_builtin_laws_hand_over_their_compiled_walls():
    n, p = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    assert isinstance(MillsLockhorstLaw(K1, K2, B).plane_wall(p, n), MillsLockhorstWall)
    kv = KelvinVoigtLaw(1e4, 50.0, 1e-3, 0.2).plane_wall(p, n)
    assert isinstance(kv, KelvinVoigtWall) and (kv.K, kv.B, kv.offset, kv.friction) == \
        (1e4, 50.0, 1e-3, 0.2)
    with pytest.raises(ParameterError, match="Be"):
        MillsLockhorstLaw(K1, K2, 0.0)


@pytest.mark.parametrize("wall, message", [
    ({"model": "plane", **PLANE, "law": {"law": "mills_lockhorst", "Ke1": K1, "Ke2": K2}},
     "wall.law.Be"),
    ({"model": "plane", **PLANE, "law": {"law": "mills_lockhorst", **MLS, "Kee": 1.0}},
     "wall.law.Kee: unknown key (did you mean 'Ke2'?)"),
    ({"model": "plane", **PLANE, "law": {"law": "hertz"}},
     "wall.law.law: unknown contact law 'hertz'"),
    ({**CYL, "law": "hertz"}, "wall.law: unknown contact law 'hertz'; valid: mills_lockhorst, "
     "kelvin_voigt"),
    ({**CYL, "law": {"law": "kelvin_voigt", "K": 1e4}, "Ke1": K1}, "wall.Ke1: is a key of the "
     "law section here"),
])
def test_a_bad_law_section_is_one_line_at_its_key(wall, message):
    import yaml

    from hybrid_impedance.schema.config import parse_config

    raw = yaml.safe_load(PAPER.read_text())
    raw.pop("cases"), raw.pop("compare")
    raw["wall"] = wall
    with pytest.raises(ConfigError) as err:
        parse_config(raw, PAPER.parent)
    assert str(err.value).startswith(message) and "\n" not in str(err.value), str(err.value)


def _paper_case(wall, plant=None, frame=False):
    import yaml

    from hybrid_impedance.schema.config import parse_config

    raw = yaml.safe_load(PAPER.read_text())
    raw.pop("cases"), raw.pop("compare")
    raw["wall"] = wall
    raw["simulation"]["duration"] = 0.05
    if frame:
        raw["task"]["frame"] = FRAME
    if plant:
        raw["plant"] = plant
    return parse_config(raw, PAPER.parent).base


MUJOCO = {"engine": "mujoco", "mujoco": {"timestep": 0.00025}}


@pytest.mark.parametrize("flat, section", [
    ({"model": "kelvin_voigt", **PLANE, "K": 1e4, "B": 100.0},
     {"model": "plane", **PLANE, "law": {"law": "kelvin_voigt", "K": 1e4, "B": 100.0}}),
    ({**CYL, "law": "kelvin_voigt", "K": 1e4, "B": 100.0},
     {**CYL, "law": {"law": "kelvin_voigt", "K": 1e4, "B": 100.0}}),
], ids=["plane", "cylinder"])
def test_the_spring_damper_as_a_section_runs_on_mujoco_as_the_flat_keys_do(flat, section):
    from hybrid_impedance.control.compensators import NoCompensator
    from hybrid_impedance.experiment.build import build_case

    frame = flat["model"] == "cylinder"
    a, b = (build_case(_paper_case(w, MUJOCO, frame)) for w in (flat, section))
    ra, rb = (sc.run(NoCompensator(sc.task.m)) for sc in (a, b))
    assert ra.completed and rb.completed
    for key in ("q", "tau", "f_e"):
        np.testing.assert_array_equal(getattr(ra, key), getattr(rb, key), err_msg=key)


def test_a_plugin_law_that_is_a_spring_damper_runs_on_mujoco():
    # a law MuJoCo can express hands over its compiled wall: it then runs compiled, and on
    # MuJoCo, as the built-in spring-damper does
    from hybrid_impedance import registry
    from hybrid_impedance.control.compensators import NoCompensator
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.plants.contact import ContactLaw
    from hybrid_impedance.schema.base import PosFloat, Spec

    class Stiff(Spec):
        law: Literal["stiff"] = "stiff"
        K: PosFloat

    class StiffLaw(ContactLaw):
        def __init__(self, K):
            self.K = K

        def normal_force(self, depth, rate, s):
            return self.K * depth, np.zeros(0)

        def plane_wall(self, point, normal):
            return KelvinVoigtWall(point, normal, self.K, 0.0)

    registry.CONTACT_LAWS.register(registry.Entry("stiff", Stiff, lambda spec, ctx:
                                                  StiffLaw(spec.K)))
    try:
        law = {"model": "plane", **PLANE, "law": {"law": "stiff", "K": 1e4}}
        sc = build_case(_paper_case(law, MUJOCO))
        ref = build_case(_paper_case({"model": "kelvin_voigt", **PLANE, "K": 1e4, "B": 0.0},
                                         MUJOCO))
        r, q = (s.run(NoCompensator(s.task.m)) for s in (sc, ref))
        np.testing.assert_array_equal(r.f_e, q.f_e)
        # the paper's law as a section is its compiled wall, which MuJoCo refuses as before
        with pytest.raises(ConfigError, match=r"^wall.model: CylinderWall with a "
                                              "MillsLockhorstWall contact is not a MuJoCo"):
            build_case(_paper_case({**CYL, "law": {"law": "mills_lockhorst", **MLS}},
                                       MUJOCO, frame=True))
    finally:
        registry.CONTACT_LAWS.unregister("stiff")
