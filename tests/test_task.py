"""Task frame, SO(3) errors and reference profiles."""

import numpy as np
import pinocchio as pin
import pytest

from hybrid_impedance.control.task import (
    TaskSpace,
    frame_from_normal,
    pose_trajectory,
    profile,
    ramp,
)
from hybrid_impedance.errors import TaskError, UnknownNameError


def test_frame_from_normal_points_into_the_surface():
    R = frame_from_normal([-1, 0, 0], [0, 0, 1])
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1)
    assert np.allclose(R[:, 2], [1, 0, 0])   # z into the wall
    assert np.allclose(R[:, 0], [0, 0, 1])   # x along the tangent
    R2 = frame_from_normal([0.3, -0.2, 0.9])  # any normal, default tangent
    assert np.allclose(R2.T @ R2, np.eye(3))
    with pytest.raises(TaskError, match="parallel"):
        frame_from_normal([0, 0, 1], [0, 0, 2])


def test_task_space_rejects_bad_axes():
    R = np.eye(3)
    with pytest.raises(UnknownNameError, match="did you mean 'rz'"):
        TaskSpace(R, np.zeros(3), ("rzz",), ())
    with pytest.raises(TaskError, match="twice"):
        TaskSpace(R, np.zeros(3), ("z",), ("z",))


def test_rotation_error_is_so3_log():
    R = frame_from_normal([0, 0, -1])
    task = TaskSpace(R, np.zeros(3), (), ("x", "y", "z", "rx", "ry", "rz"))
    Rc = pin.exp3(np.array([0.2, -0.1, 0.3]))
    w = np.array([0.5, 0.4, -1.2])  # a large rotation: Euler differences would be wrong
    Rd = pin.exp3(w) @ Rc
    e = task.error(np.zeros(3), Rc, np.array([1.0, 2, 3]), Rd)
    assert np.allclose(e[3:], R.T @ w)
    assert np.allclose(e[:3], R.T @ [1, 2, 3])


@pytest.mark.parametrize("kind", ["cycloidal", "quintic"])
def test_profiles_and_derivatives(kind):
    tau = np.linspace(0, 1, 2001)
    s, ds, dds = profile(kind, tau)
    assert s[0] == 0 and s[-1] == pytest.approx(1)
    assert ds[0] == pytest.approx(0) and ds[-1] == pytest.approx(0, abs=1e-9)
    assert np.allclose(np.gradient(s, tau)[1:-1], ds[1:-1], atol=1e-5)
    assert np.allclose(np.gradient(ds, tau)[2:-2], dds[2:-2], atol=1e-3)


def test_pose_trajectory_velocity_matches_finite_differences():
    t = np.linspace(0, 2, 4001)
    R0 = pin.exp3(np.array([0.1, 0.2, 0.3]))
    R1 = pin.exp3(np.array([-0.4, 0.5, 0.1]))
    p, R, v, a = pose_trajectory(t, [0, 0, 0], [0.3, -0.1, 0.2], R0, R1, 2.0)
    dt = t[1] - t[0]
    assert np.allclose(np.gradient(p, dt, axis=0)[1:-1], v[1:-1, :3], atol=1e-5)
    for k in (500, 2000, 3500):
        w_fd = pin.log3(R[k + 1] @ R[k - 1].T) / (2 * dt)
        assert np.allclose(w_fd, v[k, 3:], atol=1e-5)
    assert np.allclose(np.gradient(v, dt, axis=0)[2:-2], a[2:-2], atol=1e-3)
    assert np.allclose(R[-1], R1, atol=1e-12)


def test_ramp_holds_after_duration():
    t = np.array([0.0, 1.5, 3.0, 4.0])
    f = ramp(t, 0.0, 10.0, 3.0)
    assert f[:, 0].tolist() == pytest.approx([0, 5, 10, 10])
