# A UR5 (example-robot-data) presses its tool flange on a vertical wall while
# sliding 0.25 m diagonally along it (0.2 m sideways, 0.15 m down) and turning
# the tool 0.3 rad about the wall normal, in 3 s; the normal force rises from 0
# to 10 N. Force control along the normal (task z), impedance control on the
# five other axes, orientation included (SO(3) log-map error). As in the
# paper, the controller's model is 20 % off and knows no joint friction.
# Task frame: z = +world x (into the wall), x = +world z (up), y = -world y.
# See docs/arms.md for every choice and the measured results.
name: ur5_wall

robot:
  urdf: example-robot-data://ur_description/urdf/ur5_robot.urdf
  tool_frame: tool0
  package_dirs: [example-robot-data]
  friction:            # in the plant only; the paper's levels, lighter on the wrist
    viscous: [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]    # N·m·s/rad
    coulomb: [2.0, 2.0, 2.0, 1.0, 1.0, 1.0]    # N·m
    smoothing_velocity: 0.1  # rad/s; 0.01 makes 1 ms RK4 unstable on the wrist (docs/arms.md)

estimate:              # "deviations of 20 % ... in all the terms"
  mass_scale: 1.2
  com_scale: 1.2
  inertia_scale: 1.2

wall:
  point: [0.5, 0.0, 0.0]
  normal: [-1.0, 0.0, 0.0]   # outward, towards the robot
  tangent: [0.0, 0.0, 1.0]   # task x: up
  Ke1: 10000.0
  Ke2: 10000.0
  Be: 100.0

task:
  force_axes: [z]
  impedance_axes: [x, y, rx, ry, rz]
  # translational: the paper's 2.5 kg, 250 N/m; rotational: 0.1 kg·m², 10 N·m/rad,
  # the same 10 rad/s natural frequency
  Md: [2.5, 2.5, 2.5, 0.1, 0.1, 0.1]
  Kd: [250.0, 250.0, 250.0, 10.0, 10.0, 10.0]
  Bd: critical
  start:
    position: [0.5, 0.1, 0.45]
    rpy: [1.5707963267948966, 0.0, 1.5707963267948966]   # tool z along +world x
  seed_posture: [0.0, -1.57, 1.57, 0.0, 1.57, 0.0]       # elbow up, wrist away from q5 = 0
  motion:
    end:
      position: [0.5, -0.1, 0.3]
      rpy: [1.5707963267948966, 0.3, 1.5707963267948966]  # 0.3 rad about the wall normal
    duration: 3.0
    profile: cycloidal
  force:
    start: 0.0
    end: 10.0
    duration: 3.0
    profile: cycloidal

simulation:
  duration: 3.0
  control_period: 0.001
  integrator: rk4

compensator:
  type: none

cases:
  without_nn: {}
  with_nn:
    compensator:             # the paper's network and learning rule, unchanged
      type: nn               # (18 inputs, 6 outputs for this 6-D task)
      hidden: 10
      eta: 0.08
      alpha: 0.8
      init:
        method: offline
        epochs: 20
        seed: 0
