"""The API checks its arguments where they are given (issue 12)."""

import pytest

import hybrid_impedance as hi
from hybrid_impedance.errors import ConfigError


def _task(**kw):
    args = dict(force_axes=["z"], impedance_axes=["x"], Md=[2.5, 2.5], Kd=[250, 250])
    args.update(kw)
    return hi.HybridTask(**args)


@pytest.mark.parametrize("kw,expect", [
    (dict(force_axes=["normal"]), "task.force_axes: unknown axis 'normal'; valid: x, y, z"),
    (dict(impedance_axes="x"), "task.impedance_axes: Input should be a valid list"),
    (dict(force_axes=[3]), r"task.force_axes\[0\]: Input should be a valid string"),
])
def test_task_axes_are_checked_at_construction(kw, expect):
    with pytest.raises(ConfigError, match=expect):
        _task(**kw)


def test_experiment_argument_types_are_checked_at_construction(puma):
    wall = hi.MillsLockhorstWall(point=[0.432, 0, 0], normal=[-1, 0, 0], Ke1=1e4, Ke2=1e4,
                                 Be=100)
    base = dict(robot=puma, wall=wall, task=_task(), start=hi.Pose([0.432, 0, 0]),
                seed_posture=[-1.0, 2.0], duration=0.01)
    hi.ContactExperiment(**base)  # fine
    for key, bad, expect in (("estimate", 1.2, "estimate: needs a Perturbation or RobotModel"),
                             ("wall", "wall", "wall: needs a Environment"),
                             ("start", [0.4, 0, 0], "start: needs a Pose"),
                             ("force", 10.0, "force: needs a force reference")):
        with pytest.raises(ConfigError, match=expect):
            hi.ContactExperiment(**dict(base, **{key: bad}))
