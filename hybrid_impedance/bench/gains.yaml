# The benchmark's frozen compensator gains: per compensator name, its `compensator`
# section, used unchanged on every arm, scenario, variant and seed of hic-bench.
# Written by `python benchmarks/tune_gains.py --write` on 2026-12-17: each gain
# tuned once on the paper's scenario on the paper's arm (configs/paper.yaml,
# seeds 0-4 of the model perturbation), by the median SSE(f_e); never
# on another scenario or arm. Not tuned: none; nn (the paper's own gains, no seed:
# the benchmark's seed draws its initial weights); time_delay (no gain).
# A compensator not listed here (a plug-in) runs with {type: <name>}.
#
# adaptive: median SSE(f_e) over 5 seeds
#   gamma 0.2                                  3138
#   gamma 1.0                                  1531
#   gamma 5.0                                  1111
#   gamma 20.0                                 1014
#   gamma 1.0, friction True, gamma_f 10.0     96.73
#   gamma 1.0, friction True, gamma_f 100.0    57.48
#   gamma 5.0, friction True, gamma_f 10.0     36.28
#   gamma 5.0, friction True, gamma_f 100.0    19.15
#   gamma 10.0, friction True, gamma_f 10.0    30.05
#   gamma 10.0, friction True, gamma_f 100.0   15.56
#   gamma 20.0, friction True, gamma_f 10.0    27.07
#   gamma 20.0, friction True, gamma_f 100.0   13.9
#   gamma 50.0, friction True, gamma_f 10.0    25.3
#   gamma 50.0, friction True, gamma_f 100.0   12.95
#   gamma 100.0, friction True, gamma_f 10.0   24.72
#   gamma 100.0, friction True, gamma_f 100.0  12.64  <- frozen
# disturbance_observer: median SSE(f_e) over 5 seeds
#   bandwidth 25.0                             54.47
#   bandwidth 50.0                             21.02
#   bandwidth 100.0                            8.864
#   bandwidth 200.0                            4.467
#   bandwidth 400.0                            2.986
#   bandwidth 800.0                            2.509
#   bandwidth 1600.0                           2.385  <- frozen
# momentum_observer: median SSE(f_e) over 5 seeds
#   gain 25.0                                  237.3
#   gain 50.0                                  84.54
#   gain 100.0                                 31.41
#   gain 200.0                                 12.67
#   gain 400.0                                 5.803
#   gain 800.0                                 3.421
#   gain 1600.0                                2.639  <- frozen
# rbf: median SSE(f_e) over 5 seeds
#   rate 800.0, phi_max 80.0                   2470
#   rate 800.0, phi_max 320.0                  2409
#   rate 800.0, phi_max 1280.0                 2394
#   rate 1600.0, phi_max 80.0                  2223
#   rate 1600.0, phi_max 320.0                 2107
#   rate 1600.0, phi_max 1280.0                2081  <- frozen
#   rate 3200.0, phi_max 80.0                  1.5e+04
#   rate 3200.0, phi_max 320.0                 1.613e+04
#   rate 3200.0, phi_max 1280.0                1.645e+04
none:
  type: none
nn:
  type: nn
  hidden: 10
  eta: 0.08
  alpha: 0.8
  init:
    method: offline
    epochs: 20
time_delay:
  type: time_delay
momentum_observer:
  type: momentum_observer
  gain: 1600.0
disturbance_observer:
  type: disturbance_observer
  bandwidth: 1600.0
adaptive:
  type: adaptive
  gamma: 100.0
  friction: true
  gamma_f: 100.0
rbf:
  type: rbf
  rate: 1600.0
  phi_max: 1280.0
