"""Cost of one control period of the compiled loop against the number of joints.

    python benchmarks/joint_scaling.py [--steps 1500] [--repeats 5] [--json FILE]

Arms: the paper's 2-DOF arm, the UR5 (6), the Panda (7, fingers locked) and a
12-joint serial chain built here (alternating z/y axes, 0.1 m links, 1 kg each).
Each runs the whole hot path: a 6-D (2-D for the planar arm) impedance task
holding a slowly moving pose, the network compensator learning on line, the
true plant with (light) joint friction and a Mills–Lockhorst wall out of reach (its
kernel runs every stage), RK4 at 1 ms. The closed loop (``simulate``) and the
Pinocchio floor of the same periods (the controller's four calls and four
``computeFrameJacobian`` + ``aba``) are timed interleaved; per arm the median
µs per period and the median of the per-repetition ratios with its range.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control.compensators import NetworkWeights, NeuralCompensator  # noqa: E402
from hybrid_impedance.control.controller import (  # noqa: E402
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
)
from hybrid_impedance.control.task import SampledReference, TaskSpace, pose_trajectory  # noqa: E402
from hybrid_impedance.plants import PinocchioPlant  # noqa: E402
from hybrid_impedance.plants.environments import MillsLockhorstWall  # noqa: E402
from hybrid_impedance.robot import Friction, example_robot_data_path, load_urdf  # noqa: E402
from hybrid_impedance.simulation.loop import simulate  # noqa: E402

sys.path.insert(0, str(ROOT / "benchmarks"))
from bench import loop_floor  # noqa: E402  (the floor the main benchmark times)


def chain_urdf(n: int) -> str:
    """A serial chain of n revolute joints, axes alternating z and y, 0.1 m links of 1 kg."""
    links = ['<link name="base"/>']
    joints = []
    parent = "base"
    for i in range(n):
        axis = "0 0 1" if i % 2 == 0 else "0 1 0"
        links.append(f'''<link name="l{i}"><inertial><origin xyz="0 0 0.05"/><mass value="1"/>
<inertia ixx="0.001" iyy="0.001" izz="0.0005" ixy="0" ixz="0" iyz="0"/></inertial></link>''')
        joints.append(f'''<joint name="j{i}" type="revolute"><parent link="{parent}"/>
<child link="l{i}"/><origin xyz="0 0 {0.1 if i else 0.0}"/><axis xyz="{axis}"/>
<limit lower="-3" upper="3" effort="500" velocity="10"/></joint>''')
        parent = f"l{i}"
    links.append('<link name="tool"/>')
    joints.append(f'''<joint name="tool_joint" type="fixed"><parent link="{parent}"/>
<child link="tool"/><origin xyz="0 0 0.1"/></joint>''')
    return '<robot name="chain">' + "".join(links + joints) + "</robot>"


def arms(tmp: Path):
    """(name, robot, q0, task axes) for each arm."""
    chain = tmp / "chain12.urdf"
    chain.write_text(chain_urdf(12))
    q12 = np.array([0.0, 0.4, 0.0, 0.4, 0.0, 0.4, 0.0, 0.4, 0.0, 0.3, 0.0, 0.3])
    return [
        ("paper_2dof", load_urdf(ROOT / "urdf" / "puma560_2dof.urdf", "tool"),
         np.array([0.1, 1.4]), ("z", "x")),
        ("ur5", load_urdf(example_robot_data_path("ur_description/urdf/ur5_robot.urdf"),
                          "tool0"), np.array([0.0, -1.2, 1.6, -1.9, -1.57, 0.0]), None),
        ("panda", load_urdf(example_robot_data_path("panda_description/urdf/panda.urdf"),
                            "panda_hand_tcp",
                            locked_joints=["panda_finger_joint1", "panda_finger_joint2"]),
         np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]), None),
        ("chain_12", load_urdf(chain, "tool"), q12, None),
    ]


def scenario(robot, q0, axes, steps: int, rng):
    """(plant, controller, reference, q0) of the hot-path run for one arm."""
    T0 = robot.tool_pose(q0)
    axes = axes or ("z", "x", "y", "rx", "ry", "rz")
    far = T0.translation + np.array([0.0, 0.0, 5.0])  # a wall out of reach
    wall = MillsLockhorstWall(far, np.array([0.0, 0.0, -1.0]), 1e4, 1e4, 100.0)
    task = TaskSpace(np.eye(3), T0.translation.copy(), (), axes)
    m = task.m
    rot = np.array([a.startswith("r") for a in axes])
    Md = np.where(rot, 0.1, 2.0)
    Kd = np.where(rot, 20.0, 300.0)
    gains = ImpedanceGains.critically_damped(Md, Kd)
    ns = None
    if robot.n > m:
        # soft posture gains: at 1 ms a stiffer damping destabilises the light chain
        ns = NullspaceGains(q0.copy(), np.full(robot.n, 1.0), np.full(robot.n, 0.02))
    nn = NeuralCompensator(NetworkWeights.random(m, 10, rng), 0.08, 0.8)
    est = robot.perturbed(1.2, 1.2, 1.2)
    ctrl = HybridImpedanceController(est, task, gains, nn, 0.001, nullspace=ns)
    t = np.arange(steps) * 0.001
    p, R, v, a = pose_trajectory(t, T0.translation, T0.translation + [0.02, 0.01, 0.0],
                                 T0.rotation, T0.rotation, t[-1])
    ref = SampledReference(t, p, R, v, a, np.zeros((steps, m)))
    # light friction: the 12-joint chain's wrist is light, and explicit RK4 at 1 ms must
    # stay stable on it (the cost of a period does not depend on the coefficients)
    plant = PinocchioPlant(robot, Friction(np.full(robot.n, 0.02), np.full(robot.n, 0.01),
                                           0.05), wall)
    return plant, ctrl, ref


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    out = {}
    print(f"{'arm':<12}{'n':>3}{'m':>3}{'period µs':>11}{'floor µs':>10}{'ratio':>7}"
          f"{'range':>13}  completed")
    with tempfile.TemporaryDirectory() as tmp:
        for name, robot, q0, axes in arms(Path(tmp)):
            plant, ctrl, ref = scenario(robot, q0, axes, args.steps, rng)
            log = simulate(plant, ctrl, ref, q0)  # warm-up (kernels loaded or compiled)
            runs, floors = [], []
            for _ in range(args.repeats):
                t0 = time.perf_counter()
                log = simulate(plant, ctrl, ref, q0)
                runs.append(time.perf_counter() - t0)
                floors.append(loop_floor(robot, log))
            k = len(log.t)
            ratios = np.array(runs) / np.array(floors)
            out[name] = {"n": robot.n, "m": ctrl.task.m, "period_us": np.median(runs) / k * 1e6,
                         "floor_us": np.median(floors) / k * 1e6,
                         "ratio": float(np.median(ratios)),
                         "ratio_range": [float(ratios.min()), float(ratios.max())],
                         "completed": bool(log.completed)}
            r = out[name]
            print(f"{name:<12}{r['n']:>3}{r['m']:>3}{r['period_us']:>11.1f}"
                  f"{r['floor_us']:>10.1f}{r['ratio']:>7.2f}"
                  f"{f'{ratios.min():.2f}–{ratios.max():.2f}':>13}  {r['completed']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
