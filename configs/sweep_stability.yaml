# Empirical stability map of the force loop (docs/stability.md): the paper's arm,
# wall and gains (configs/paper.yaml), holding its start pose, on walls from 1e3 to 1e6 N/m, with the force axis's damping
# B_d from 0.03 to 30 times B_critical = 2 sqrt(M_d K_e1) (the damping that makes
# eq 10 closed through the wall's static stiffness critically damped), at two
# model-error factors, with and without the network. Each point is classified
# stable / unstable from its run (docs/stability.md), and compared with the
# predicted margin of hybrid_impedance.stability:
#   nice -n 5 hic-sweep configs/sweep_stability.yaml      -> runs/sweep_stability/
#   python -m hybrid_impedance.cli.stability_map runs/sweep_stability
# Wall stiffness, the wall's damper and B_d vary together (one group): K_e1 = K_e2
# = Ke as in the paper, and B_e = Ke / 100 s keeps the paper's relaxation time
# B_e / K_e2 = 10 ms (so the wall's internal state stays as easy to integrate as
# in the paper at every stiffness). The table's Bd column is [force, impedance].
name: sweep_stability
config: paper.yaml
cases: [without_nn, with_nn]
method: grid
overrides:                     # steady contact, as the analysis assumes:
  simulation.duration: 0.6     # hold the start pose and step f_d to 10 N
  task.force.duration: 0.01    # (a 10 ms cycloid) to excite every mode,
  task.motion.end.position: [0.432, 0.0, 0.0]   # then watch 0.6 s
parameters:
  - name: Ke
    keys: [wall.Ke1, wall.Ke2]
    group: wall
    values: [1000, 1000, 1000, 1000, 1000, 1000, 1000, 10000, 10000, 10000, 10000, 10000, 10000, 10000, 100000, 100000, 100000, 100000, 100000, 100000, 100000, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0, 1000000.0]
  - name: Be
    key: wall.Be
    group: wall
    values: [10, 10, 10, 10, 10, 10, 10, 100, 100, 100, 100, 100, 100, 100, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 10000, 10000, 10000, 10000, 10000, 10000, 10000]
  - name: Bd                   # [force, impedance] N s/m: 0.03 ... 30 B_critical per Ke
    key: task.Bd
    group: wall
    values: [[3, 50], [10, 50], [30, 50], [100, 50], [300, 50], [1000, 50], [3000, 50], [9.48683, 50], [31.6228, 50], [94.8683, 50], [316.228, 50], [948.683, 50], [3162.28, 50], [9486.83, 50], [30, 50], [100, 50], [300, 50], [1000, 50], [3000, 50], [10000, 50], [30000, 50], [94.8683, 50], [316.228, 50], [948.683, 50], [3162.28, 50], [9486.83, 50], [31622.8, 50], [94868.3, 50]]
  - name: model_scale
    keys: [estimate.mass_scale, estimate.com_scale, estimate.inertia_scale]
    values: [1.0, 1.5]
summary:
  x: Ke
  metrics: [max_abs_fe_error, fe_osc_growth]
  log_y: true
