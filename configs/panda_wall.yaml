# A Franka Panda (example-robot-data, fingers locked) presses its hand's TCP
# on a plane tilted 15° (a sloped desk) while sliding 0.3 m across it and
# turning the hand 0.4 rad about the surface normal, in 3 s; the normal force
# rises from 0 to 10 N. 6-D task on a 7-joint arm: force along the normal,
# impedance on the other five axes, and a joint-space posture impedance in
# the null space so the elbow does not drift. The controller's model is 20 %
# off and knows no joint friction. See docs/arms.md.
name: panda_wall

robot:
  urdf: example-robot-data://panda_description/urdf/panda.urdf
  tool_frame: panda_hand_tcp
  package_dirs: [example-robot-data]
  locked_joints: [panda_finger_joint1, panda_finger_joint2]   # at 0 (closed)
  friction:            # in the plant only
    viscous: [2.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0]   # N·m·s/rad
    coulomb: [2.0, 2.0, 2.0, 2.0, 1.0, 1.0, 1.0]   # N·m
    smoothing_velocity: 0.1  # rad/s; 0.01 makes 1 ms RK4 unstable on the wrist (docs/arms.md)

estimate:
  mass_scale: 1.2
  com_scale: 1.2
  inertia_scale: 1.2

wall:
  point: [0.5, 0.0, 0.2]
  normal: [-0.25881904510252074, 0.0, 0.9659258262890683]  # up, tilted 15° towards the robot
  tangent: [0.0, 1.0, 0.0]   # task x: +world y (across the desk)
  Ke1: 10000.0
  Ke2: 10000.0
  Be: 100.0

task:
  force_axes: [z]
  impedance_axes: [x, y, rx, ry, rz]
  Md: [2.5, 2.5, 2.5, 0.1, 0.1, 0.1]
  Kd: [250.0, 250.0, 250.0, 10.0, 10.0, 10.0]
  Bd: critical
  start:
    position: [0.5, -0.15, 0.2]                            # on the plane
    rpy: [3.141592653589793, -0.2617993877991494, 0.0]     # hand z along -normal
  seed_posture: [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]   # Franka's "ready" pose
  motion:
    end:
      position: [0.5482962913144534, 0.15, 0.21294095225512604]  # on the plane
      rpy: [-3.037624561, -0.24070579, -0.4125848]          # start turned 0.4 rad about the normal
    duration: 3.0
    profile: cycloidal
  force:
    start: 0.0
    end: 10.0
    duration: 3.0
    profile: cycloidal
  nullspace:                 # posture impedance towards the start posture (solved by IK)
    stiffness: 50.0          # N·m/rad: above the 2 N·m friction by a margin (docs/arms.md)
    damping: 10.0            # N·m·s/rad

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
      type: nn
      hidden: 10
      eta: 0.08
      alpha: 0.8
      init:
        method: offline
        epochs: 20
        seed: 0
