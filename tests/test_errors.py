"""Bad input: every mistake in the table gives exit code 2 and one line naming it.

Each row builds a broken input (config, URDF, task or run folder), runs
``hic-run`` in-process and checks the exit code, that stderr is exactly one
line holding the expected words, and that no traceback was printed.
"""

import re
from pathlib import Path

import pytest
import yaml

from hybrid_impedance.cli import main

from .conftest import PAPER, PUMA


def paper_dict() -> dict:
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    return cfg


def _set(cfg: dict, path: str, value) -> None:
    node = cfg
    keys = path.split(".")
    for k in keys[:-1]:
        node = node.setdefault(k, {})
    node[keys[-1]] = value


def config(**changes):
    """A row's setup: the paper config with dotted keys set (``None`` deletes)."""
    def setup(tmp_path):
        cfg = paper_dict()
        for key, value in changes.items():
            key = key.replace("__", ".")
            if value is _DELETE:
                parent = cfg
                *head, last = key.split(".")
                for k in head:
                    parent = parent[k]
                del parent[last]
            else:
                _set(cfg, key, value)
        path = tmp_path / "cfg.yaml"
        path.write_text(yaml.safe_dump(cfg, sort_keys=False))
        return [str(path)]
    return setup


_DELETE = object()


def yaml_text(text):
    def setup(tmp_path):
        path = tmp_path / "cfg.yaml"
        path.write_text(text)
        return [str(path)]
    return setup


def urdf(edit):
    """A row's setup: the paper config on a copy of the arm's URDF edited by ``edit``."""
    def setup(tmp_path):
        path = tmp_path / "arm.urdf"
        path.write_text(edit(PUMA.read_text()))
        return config(robot__urdf=str(path))(tmp_path)
    return setup


def run_folder(kind):
    def setup(tmp_path):
        out = tmp_path / "out"
        out.mkdir()
        (out / ("metrics.json" if kind == "run" else "thesis.tex")).write_text("{}")
        argv = config()(tmp_path) + ["--out", str(out), "--no-figures"]
        return argv + (["--force"] if kind == "other" else [])
    return setup


def _no_inertial(link):
    return lambda t: re.sub(rf'(<link name="{link}">)\s*<inertial>.*?</inertial>', r"\1", t,
                            flags=re.S)


BAD_INPUTS = [
    # -- config file ---------------------------------------------------------
    ("missing config", lambda p: [str(p / "nope.yaml")], "config file not found"),
    ("config is a folder", lambda p: [str(p)], "is a folder, not a config file"),
    ("yaml syntax", yaml_text("name: x\nwall:\n  Ke1: 1\n   Ke2: 2\n"), "YAML syntax error"),
    ("yaml syntax line", yaml_text("name: x\nwall: [1, 2\n"), "line 3"),
    ("duplicate key", yaml_text("name: x\nseed: 1\nseed: 2\n"), "duplicate key 'seed'"),
    ("not a mapping", yaml_text("- 1\n- 2\n"), "must be a mapping"),
    ("unknown key", config(wall__Kee1=1.0), "wall.Kee1: unknown key (did you mean 'Ke1'?)"),
    ("unknown top key", config(simulaton={}), "simulaton: unknown key (did you mean "
                                              "'simulation'?)"),
    ("unknown key in case", config(cases__with_nn__compensator__etaa=0.1),
     "did you mean 'eta'"),
    ("missing key", config(wall__Ke1=_DELETE), "wall.Ke1: required key is missing"),
    ("wrong type", config(wall__Ke1="stiff"), "wall.Ke1: Input should be a valid number"),
    ("boolean for number", config(wall__Be=True), "wall.Be: expected a number, got the "
                                                  "boolean True"),
    ("nan", config(wall__Ke2=float("nan")), "wall.Ke2: expected a finite number, got nan"),
    ("negative wall stiffness", config(wall__Ke1=-5.0), "wall.Ke1: Input should be greater "
                                                        "than 0"),
    ("zero wall normal", config(wall__normal=[0.0, 0.0, 0.0]), "wall.normal: must be a "
                                                               "non-zero 3-vector"),
    ("tangent along normal", config(wall__tangent=[1.0, 0.0, 0.0]), "is parallel to the "
                                                                    "normal"),
    ("step not a divisor", config(simulation__integration_step=0.0003),
     "simulation.integration_step: control_period 0.001 s is not a whole multiple"),
    ("zero control period", config(simulation__control_period=0.0),
     "simulation.control_period: Input should be greater than 0"),
    ("negative step", config(simulation__integration_step=-0.001),
     "simulation.integration_step: Input should be greater than 0"),
    ("too many substeps", config(simulation__integration_step=1e-7), "at most 1000"),
    ("run too long", config(simulation__duration=1e7), "more than max_samples"),
    ("run shorter than a period", config(simulation__duration=0.0005), "shorter than one "
                                                                       "control period"),
    ("unknown torque mode", config(simulation__torque_limit="clip"),
     "simulation.torque_limit: Input should be 'none', 'saturate' or 'stop'"),
    ("torque limits size", config(simulation__torque_limit="saturate",
                                  simulation__limits={"torque": [1.0, 2.0, 3.0]}),
     "simulation.limits.torque: needs 1 or 2 values, got 3"),
    ("zero mass scale", config(estimate__mass_scale=0.0), "estimate.mass_scale: Input should "
                                                          "be greater than 0"),
    ("negative mass scale element", config(estimate__inertia_scale=[1.2, -1.0]),
     "estimate.inertia_scale[1]: Input should be greater than 0"),
    ("mass scale size", config(estimate__mass_scale=[1.0, 1.0, 1.0]),
     "estimate.mass_scale: needs 1 or 2 values, got 3"),
    ("negative inertia Md", config(task__Md=[-2.5, 2.5]), "task.Md[0]: desired inertia -2.5 "
                                                          "on axis 'z' is not positive"),
    ("negative stiffness", config(task__Kd=[250.0, -250.0]),
     "task.Kd[1]: negative stiffness -250 on axis 'x'; the target impedance must be positive "
     "definite"),
    ("zero stiffness impedance axis", config(task__Kd=[250.0, 0.0]), "task.Kd[1]: zero "
                                                                     "stiffness"),
    ("zero damping", config(task__Bd=[50.0, 0.0]), "task.Bd[1]: damping 0 on axis 'x' is "
                                                   "not positive"),
    ("critical damping, no stiffness", config(task__Kd=[0.0, 250.0]),
     "task.Bd: 'critical' gives zero damping on force axis 'z'"),
    ("gain count", config(task__Md=[2.5]), "task: Md has 1 values for 2 task axes"),
    ("unknown axis", config(task__force_axes=["q"]), "unknown axis 'q'"),
    ("axis twice", config(task__impedance_axes=["z"]), "both force- and impedance-controlled"),
    ("hidden width 0", config(cases__with_nn__compensator__hidden=0),
     "cases.with_nn.compensator.hidden: Input should be greater than or equal to 1"),
    ("momentum 1", config(cases__with_nn__compensator__alpha=1.0),
     "cases.with_nn.compensator.alpha: Input should be less than 1"),
    ("weights file missing", config(cases__with_nn__compensator__init={
        "method": "file", "file": "/nonexistent/w.npz"}),
     "case with_nn: compensator.init.file: cannot read network weights"),
    ("seed posture size", config(task__seed_posture=[0.1]), "task.seed_posture: needs 2 "
                                                            "joint values, got 1"),
    ("friction size", config(robot__friction__viscous=[1.0, 2.0, 3.0]),
     "robot.friction.viscous: needs 1 or 2 values, got 3"),
    ("negative seed", config(seed=-1), "seed: Input should be greater than or equal to 0"),
    ("unknown case", lambda p: config()(p) + ["--case", "with_n"], "no case 'with_n'"),
    # -- URDF ----------------------------------------------------------------
    ("missing urdf", config(robot__urdf="/nonexistent/arm.urdf"), "URDF file not found"),
    ("urdf xml syntax", urdf(lambda t: t[: len(t) // 2]), "cannot parse URDF"),
    ("unknown tool frame", config(robot__tool_frame="tol"),
     "unknown frame 'tol' (did you mean 'tool'?)"),
    ("unknown locked joint", config(robot__locked_joints=["jiont1"]),
     "unknown joint 'jiont1' (did you mean 'joint1'?)"),
    ("negative link mass", urdf(lambda t: t.replace('<mass value="15.91"/>',
                                                    '<mass value="-15.91"/>')),
     "link 'link1' has a physically invalid inertia: mass -15.91 is negative"),
    ("inertia triangle inequality", urdf(lambda t: t.replace('ixx="0.0198875"', 'ixx="2.0"')),
     "link 'link1' has a physically invalid inertia: principal moments"),
    ("massless link", urdf(_no_inertial("link2")), "joint 'joint2' moves no mass or inertia"),
    ("floating joint", urdf(lambda t: t.replace('"joint2" type="revolute"',
                                                '"joint2" type="floating"')),
     "joint 'joint2' (JointModelFreeFlyer, nq = 7, nv = 6) is not supported"),
    # -- task ----------------------------------------------------------------
    ("start unreachable", config(task__start__position=[2.0, 0.0, 0.0]),
     "cannot reach the pose p = [2.0, 0.0, 0.0]"),
    ("end unreachable", config(task__motion__end__position=[0.432, 0.0, 1.2]),
     "task.motion: the reference path leaves the reachable workspace by t = "),
    ("start off the wall", config(task__start__position=[0.40, 0.0, 0.1]),
     "task.start: the tool starts 32.000 mm in front of the wall"),
    ("start behind the wall", config(task__start__position=[0.45, 0.0, 0.1]),
     "task.start: the tool starts 18.000 mm behind the wall"),
    ("negative standoff", config(task__start__standoff=-0.01),
     "task.start.standoff: Input should be greater than or equal to 0"),
    # -- run folder ----------------------------------------------------------
    ("run folder exists", run_folder("run"), "exists; pass --force to replace it"),
    ("force on a non-run folder", run_folder("other"), "is not a hic-run folder"),
]


def test_table_is_large_enough():
    assert len(BAD_INPUTS) >= 25
    assert len({name for name, _, _ in BAD_INPUTS}) == len(BAD_INPUTS)


@pytest.mark.parametrize("setup,expect", [row[1:] for row in BAD_INPUTS],
                         ids=[row[0] for row in BAD_INPUTS])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, setup, expect):
    argv = setup(tmp_path)
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "run"), "--no-figures"]
    code = main(argv)
    captured = capsys.readouterr()
    err = captured.err
    assert code == 2, err
    assert err.startswith("hic-run: error: ") and err.endswith("\n")
    assert err.count("\n") == 1, err
    assert expect in err, err
    assert "Traceback" not in err + captured.out
    # Nothing was left behind: a bad input is refused before anything is written.
    assert not (tmp_path / "run").exists() and not (tmp_path / "run.partial").exists()


def test_a_non_run_folder_survives_force(tmp_path):
    argv = run_folder("other")(tmp_path)
    assert main(argv) == 2
    assert (tmp_path / "out" / "thesis.tex").read_text() == "{}"


def test_internal_error_is_exit_1_with_a_report_hint(tmp_path, capsys, monkeypatch):
    def bug(*args, **kwargs):
        raise RuntimeError("an index went\nwrong")

    monkeypatch.setattr("hybrid_impedance.experiment.run_experiment", bug)
    argv = config()(tmp_path) + ["--out", str(tmp_path / "run"), "--no-figures"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "internal error: RuntimeError: an index went wrong; please report it" in err
    saved = re.search(r"attach the traceback in (\S+)\)", err).group(1)
    text = Path(saved).read_text()
    Path(saved).unlink()
    assert "Traceback" in text and "RuntimeError" in text
    # the partial output stays, marked as such
    assert (tmp_path / "run.partial" / "PARTIAL").exists() and not (tmp_path / "run").exists()


def test_a_ctrl_c_inside_a_pydantic_serializer_counts_as_an_interrupt():
    """pydantic-core reports a KeyboardInterrupt in a function serializer by name only."""
    from pydantic import BaseModel, model_serializer

    from hybrid_impedance.cli.guard import _interrupted

    class Section(BaseModel):
        x: int = 1

        @model_serializer(mode="wrap")
        def _dump(self, handler):
            raise KeyboardInterrupt

    with pytest.raises(BaseException) as info:
        Section().model_dump()
    exc = info.value  # pydantic 2.x: a PydanticSerializationError naming the interrupt
    assert isinstance(exc, KeyboardInterrupt) or _interrupted(exc), f"{type(exc).__name__}: {exc}"
    assert not _interrupted(ValueError("Error calling function `f`: TypeError: no"))
