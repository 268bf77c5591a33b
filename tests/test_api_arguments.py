"""The API checks its arguments where they are given (issue 12)."""

import pytest

import hybrid_impedance as hi
from hybrid_impedance.errors import ConfigError


def _task(**kw):
    args = dict(force_axes=["z"], impedance_axes=["x"], Md=[2.5, 2.5], Kd=[250, 250],
                start=hi.Pose([0.432, 0, 0]), seed_posture=[-1.0, 2.0])
    args.update(kw)
    return hi.Task(**args)


@pytest.mark.parametrize("kw,expect", [
    (dict(force_axes=["normal"]), "task.force_axes: unknown axis 'normal'; valid: x, y, z"),
    (dict(impedance_axes="x"), "task.impedance_axes: Input should be a valid list"),
    (dict(force_axes=[3]), r"task.force_axes\[0\]: Input should be a valid string"),
])
def test_task_axes_are_checked_at_construction(kw, expect):
    with pytest.raises(ConfigError, match=expect):
        _task(**kw)


def test_experiment_argument_types_are_checked_at_construction(puma):
    wall = hi.Wall(point=[0.432, 0, 0], normal=[-1, 0, 0], Ke1=1e4, Ke2=1e4, Be=100)
    base = dict(robot=puma, wall=wall, task=_task(), simulation=hi.Simulation(duration=0.01))
    hi.ContactExperiment(**base)  # fine
    hi.ContactExperiment(**dict(base, wall=hi.MillsLockhorstWall(  # an environment object
        point=[0.432, 0, 0], normal=[-1, 0, 0], Ke1=1e4, Ke2=1e4, Be=100)))
    for key, bad, expect in (
            ("estimate", 1.2, "estimate: Input should be a valid dictionary or instance of "
                              "Perturbation"),
            ("wall", "wall", "wall: needs a mapping with 'model: <environment>' "
                             r"\(one of mills_lockhorst, kelvin_voigt"),
            ("task", dict(_task().model_dump(), start=[0.4, 0, 0]),
             "task.start: Input should be a valid dictionary or instance of Start"),
            ("task", dict(_task().model_dump(), force=10.0), "task.force: Input should be a "
                                                             "valid dictionary or instance of "
                                                             "Ramp"),
            ("duration", 3.0, r"duration: unknown key \(did you mean 'simulation'\?\)")):
        with pytest.raises(ConfigError, match=expect):
            hi.ContactExperiment(**dict(base, **{key: bad}))


def test_the_task_frame_has_a_yaml_form():
    import numpy as np
    import pinocchio as pin

    from hybrid_impedance.schema.config import validate_case

    R = pin.exp3(np.array([0.3, 0.2, -0.4]))
    task = _task(frame=(R, [0.1, 0.0, 0.2]))
    assert task.frame == hi.Frame(rotation=R.tolist(), position=[0.1, 0.0, 0.2])
    raw = dict(robot={"urdf": "x.urdf", "tool_frame": "tool"}, simulation={"duration": 1.0},
               wall={"point": [0, 0, 0], "normal": [1, 0, 0], "Ke1": 1, "Ke2": 1, "Be": 1},
               task=task.model_dump(mode="json"))
    assert validate_case(raw).task.frame.rotation == R.tolist()   # saved as it is, exactly
    raw["task"]["frame"]["rotation"] = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]
    with pytest.raises(ConfigError, match=r"^task.frame.rotation: is not a rotation matrix"):
        validate_case(raw)
