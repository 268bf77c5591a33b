# The benchmark's frozen compensator gains: per compensator name, its `compensator`
# section, used unchanged on every arm, scenario, variant and seed of hic-bench.
# Written by `python benchmarks/tune_gains.py --write` on 2026-12-24
# (hybrid_impedance/studies/bench/tune.py): each gain tuned once on the paper arm, scenario
# sensing plus sensors.delay 1, on the held-out seeds 1000-1004 (the
# benchmark's seeds are below 1000), by the median SSE(f_e). `_tuning`
# records the seeds, the settings and where each optimum sits (interior, or at a
# bound and why). Not tuned: none; nn (the paper's own gains); time_delay (no gain).
# A compensator not listed here (a plug-in) runs with {type: <name>}.
#
# adaptive: median SSE(f_e) over 5 seeds
#   friction True, gamma 0.008, gamma_f 0.01 2.965e+05
#   friction True, gamma 0.008, gamma_f 0.1  3.252e+05
#   friction True, gamma 0.008, gamma_f 1    3.553e+05
#   friction True, gamma 0.008, gamma_f 10   2.693e+05  <- frozen
#   friction True, gamma 0.008, gamma_f 100  4.022e+05
#   friction True, gamma 0.04, gamma_f 0.01  not ok: fault
#   friction True, gamma 0.04, gamma_f 0.1   not ok: fault
#   friction True, gamma 0.04, gamma_f 1     not ok: fault
#   friction True, gamma 0.04, gamma_f 10    not ok: fault
#   friction True, gamma 0.04, gamma_f 100   not ok: fault
#   friction True, gamma 0.2, gamma_f 0.01   not ok: fault
#   friction True, gamma 0.2, gamma_f 0.1    not ok: fault
#   friction True, gamma 0.2, gamma_f 1      not ok: fault
#   friction True, gamma 0.2, gamma_f 10     not ok: fault
#   friction True, gamma 0.2, gamma_f 100    not ok: fault
#   friction True, gamma 1, gamma_f 0.01     not ok: fault
#   friction True, gamma 1, gamma_f 0.1      not ok: fault
#   friction True, gamma 1, gamma_f 1        not ok: fault
#   friction True, gamma 1, gamma_f 10       not ok: fault
#   friction True, gamma 1, gamma_f 100      not ok: fault
#   friction True, gamma 5, gamma_f 0.01     not ok: fault
#   friction True, gamma 5, gamma_f 0.1      not ok: fault
#   friction True, gamma 5, gamma_f 1        not ok: fault
#   friction True, gamma 5, gamma_f 10       not ok: fault
#   friction True, gamma 5, gamma_f 100      not ok: fault
#   friction True, gamma 25, gamma_f 0.01    not ok: fault
#   friction True, gamma 25, gamma_f 0.1     not ok: fault
#   friction True, gamma 25, gamma_f 1       not ok: fault
#   friction True, gamma 25, gamma_f 10      not ok: fault
#   friction True, gamma 25, gamma_f 100     not ok: fault
#   friction True, gamma 125, gamma_f 0.01   not ok: fault
#   friction True, gamma 125, gamma_f 0.1    not ok: fault
#   friction True, gamma 125, gamma_f 1      not ok: fault
#   friction True, gamma 125, gamma_f 10     not ok: fault
#   friction True, gamma 125, gamma_f 100    not ok: fault
# disturbance_observer: median SSE(f_e) over 5 seeds
#   bandwidth 25                             17.4
#   bandwidth 50                             8.809
#   bandwidth 100                            7.4  <- frozen
#   bandwidth 200                            12.13
#   bandwidth 400                            not ok: fault
# momentum_observer: median SSE(f_e) over 5 seeds
#   gain 50                                  41.63
#   gain 100                                 18.01
#   gain 200                                 8.738
#   gain 400                                 8.571  <- frozen
#   gain 800                                 14.58
# rbf: median SSE(f_e) over 5 seeds
#   rate 400, phi_max 80                     4020
#   rate 400, phi_max 320                    3971
#   rate 400, phi_max 1280                   3960
#   rate 400, phi_max 5120                   3958
#   rate 800, phi_max 80                     3621
#   rate 800, phi_max 320                    3549
#   rate 800, phi_max 1280                   3533  <- frozen
#   rate 800, phi_max 5120                   3529
#   rate 1600, phi_max 80                    4214
#   rate 1600, phi_max 320                   3925
#   rate 1600, phi_max 1280                  3869
#   rate 1600, phi_max 5120                  3872
#   rate 3200, phi_max 80                    3.743e+04
#   rate 3200, phi_max 320                   4.081e+04
#   rate 3200, phi_max 1280                  4.164e+04
#   rate 3200, phi_max 5120                  4.189e+04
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
  gain: 400.0
disturbance_observer:
  type: disturbance_observer
  bandwidth: 100.0
adaptive:
  type: adaptive
  friction: true
  gamma: 0.008
  gamma_f: 10.0
rbf:
  type: rbf
  rate: 800.0
  phi_max: 1280.0
_tuning:
  date: '2026-12-24'
  arm: paper
  scenario: sensing
  overrides:
    sensors:
      delay: 1
  seeds:
  - 1000
  - 1001
  - 1002
  - 1003
  - 1004
  score: median SSE(f_e) over the seeds; a candidate with a seed not ok is out
  not_tuned:
  - none
  - nn
  - time_delay
  compensators:
    adaptive:
      gamma:
        chosen: 0.008
        tested:
        - 0.008
        - 0.04
        - 0.2
        - 1.0
        - 5.0
        - 25.0
        - 125.0
        optimum: edge
        why: still at the grid's edge after 4 rounds (the limit); every other tested
          gamma faulted on a tuning seed
      gamma_f:
        chosen: 10.0
        tested:
        - 0.01
        - 0.1
        - 1.0
        - 10.0
        - 100.0
        optimum: interior
    disturbance_observer:
      bandwidth:
        chosen: 100.0
        tested:
        - 25.0
        - 50.0
        - 100.0
        - 200.0
        - 400.0
        optimum: interior
    momentum_observer:
      gain:
        chosen: 400.0
        tested:
        - 50.0
        - 100.0
        - 200.0
        - 400.0
        - 800.0
        optimum: interior
    rbf:
      rate:
        chosen: 800.0
        tested:
        - 400.0
        - 800.0
        - 1600.0
        - 3200.0
        optimum: interior
      phi_max:
        chosen: 1280.0
        tested:
        - 80.0
        - 320.0
        - 1280.0
        - 5120.0
        optimum: saturated
        why: 'saturated: phi_max 5120 instead of 1280 lowered the median SSE(f_e)
          by 0.11 % (< 1 %), so it no longer binds; 1280 kept'
