"""A UFactory xArm7 (from example-robot-data) traces a circle on a table, pressing down.

Everything comes from the library API (``docs/api.md``): the arm from its URDF,
a table (a Mills–Lockhorst plane facing up), a 6-D hybrid task with a
null-space posture impedance for the seventh joint, a reference path of our
own (a circle, as a small class with a ``sample`` method), the paper's +20 %
model error and joint friction, and the run with and without the paper's
network, saved like ``hic-run`` saves a run.

    python examples/custom_arm.py                  # 3 s, writes runs/xarm7_table/
    python examples/custom_arm.py --duration 1 --out /tmp/x --no-figures
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

import hybrid_impedance as hi
from hybrid_impedance.control.task import profile


@dataclass(frozen=True)
class Circle:
    """Once around a circle of ``radius`` (m) in the plane ⟂ ``normal``, in ``duration`` s.

    The circle starts at the start point and keeps the start orientation; the
    angle follows a cycloidal profile, so the tool starts and stops at rest.
    """

    radius: float
    duration: float
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def sample(self, t, p_start, R_start):
        n = np.asarray(self.normal, float) / np.linalg.norm(self.normal)
        u = np.cross(n, [0.0, 1.0, 0.0] if abs(n[1]) < 0.9 else [1.0, 0.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        s, ds, dds = profile("cycloidal", np.asarray(t) / self.duration)
        th = 2 * np.pi * s
        dth, ddth = 2 * np.pi * ds / self.duration, 2 * np.pi * dds / self.duration**2
        radial = np.cos(th)[:, None] * u + np.sin(th)[:, None] * w
        tangent = -np.sin(th)[:, None] * u + np.cos(th)[:, None] * w
        center = p_start - self.radius * u
        N = len(t)
        p = center + self.radius * radial
        v = np.zeros((N, 6))
        a = np.zeros((N, 6))
        v[:, :3] = self.radius * dth[:, None] * tangent
        a[:, :3] = self.radius * (ddth[:, None] * tangent - dth[:, None] ** 2 * radial)
        return p, np.tile(R_start, (N, 1, 1)), v, a


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="simulated time, s")
    parser.add_argument("--out", default="runs/xarm7_table", help="run folder")
    parser.add_argument("--no-figures", action="store_true")
    args = parser.parse_args(argv)

    arm = hi.load_urdf(hi.example_robot_data_path("xarm_description/urdf/xarm7.urdf"),
                       "link_eef", package_dirs=[hi.example_robot_data_dir()])
    table = hi.Wall(point=[0.0, 0.0, 0.25], normal=[0.0, 0.0, 1.0], tangent=[1.0, 0.0, 0.0],
                    Ke1=1e4, Ke2=1e4, Be=100.0)
    T = args.duration
    exp = hi.ContactExperiment(
        name="xarm7_table",
        # plant friction, lighter on the wrist: joint 7 moves only 1.4e-4 kg·m², and a
        # stiffer friction would need a shorter RK4 step (the run refuses it, saying so)
        robot=hi.Robot.of(arm, hi.Friction(viscous=[1, 1, 1, 1, 0.1, 0.1, 0.02],
                                           coulomb=[1, 1, 1, 1, 0.1, 0.1, 0.02],
                                           smoothing_velocity=0.1)),
        wall=table,
        task=hi.Task(
            force_axes=["z"], impedance_axes=["x", "y", "rx", "ry", "rz"],
            Md=[2.5, 2.5, 2.5, 0.1, 0.1, 0.1], Kd=[250, 250, 250, 10, 10, 10],
            nullspace=hi.Nullspace(stiffness=50.0, damping=10.0),
            start=hi.Pose([0.45, 0.0, 0.25], rpy=[np.pi, 0.0, 0.0]),  # tool pointing down
            seed_posture=[0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0],
            motion=Circle(radius=0.08, duration=T),
            force=hi.Ramp(15.0, duration=T)),                         # 0 → 15 N
        estimate=hi.Perturbation.uniform(1.2),                        # +20 % model error
        simulation=hi.Simulation(duration=T),
    )
    run = exp.run_cases({"without_nn": hi.NoCompensation(), "with_nn": hi.NeuralNetwork()})
    print(run.table())
    out = run.save(args.out, figures=not args.no_figures, force=True)
    m = run.metrics["with_nn"]
    print(f"null-space posture error (max): {m['max_nullspace_posture_error']:.3g} rad")
    print(f"results in {out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
