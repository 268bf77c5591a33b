# The paper's experiment on MuJoCo (docs/engines.md): configs/paper.yaml with
# MuJoCo as the plant and a Kelvin-Voigt wall (f = K d + B d', MuJoCo's native
# contact) in place of the paper's Mills-Lockhorst wall; controller unchanged.
#
# The paper's experiment (Section 5): a 2-DOF PUMA 560 arm (links 2 and 3) in
# the vertical x-z plane presses on a Mills-Lockhorst wall at x = 0.432 m while
# its tool slides 0.432 m up the wall in 3 s, and the normal force rises from
# 0 to 10 N; the controller's model is 20 % off and knows no friction.
# Paper coordinates: paper x = world x (wall normal) = task z; paper y = world
# z (up, along the wall) = task x. See docs/paper.md for every choice.
name: paper_mujoco

robot:
  urdf: ../urdf/puma560_2dof.urdf
  tool_frame: tool
  friction:            # in the plant only (the paper gives no values)
    viscous: [2.0, 1.0]      # N·m·s/rad
    coulomb: [2.0, 1.0]      # N·m
    smoothing_velocity: 0.01 # rad/s

estimate:              # "deviations of 20 % ... in all the terms" of the controller
  mass_scale: 1.2
  com_scale: 1.2
  inertia_scale: 1.2

wall:
  model: kelvin_voigt
  point: [0.432, 0.0, 0.0]
  normal: [-1.0, 0.0, 0.0]   # outward, towards the robot
  tangent: [0.0, 0.0, 1.0]   # task x axis: up along the wall
  K: 10000.0                 # N/m
  B: 100.0                   # N·s/m

plant:
  engine: mujoco
  mujoco:
    timestep: 0.00025        # 4 MuJoCo steps per 1 ms control period
    integrator: rk4           # implicitfast is first order: 0.43 N off at impact (docs/engines.md)
    tool_radius: 0.005       # the tool sphere; the plane sits r behind wall.point

task:
  force_axes: [z]            # the wall normal (paper x)
  impedance_axes: [x]        # along the wall (paper y)
  Md: [2.5, 2.5]
  Kd: [250.0, 250.0]
  Bd: critical               # 2 sqrt(Md Kd) = 50
  start:
    position: [0.432, 0.0, 0.0]  # p1 (garbled in the paper; see docs/paper.md)
  seed_posture: [-1.0, 2.0]      # elbow below the line from base to tool
  motion:
    end:
      position: [0.432, 0.0, 0.432]  # p2: link 1 horizontal, link 2 along the wall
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
  integration_step: 0.001
  integrator: rk4

compensator:
  type: none

cases:
  without_nn: {}
  with_nn:
    compensator:
      type: nn
      hidden: 10
      eta: 0.08
      alpha: 0.8
      init:
        method: offline      # trained on the without-NN run (see docs/paper.md)
        epochs: 20
        seed: 0
