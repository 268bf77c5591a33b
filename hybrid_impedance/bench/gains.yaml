# The benchmark's frozen compensator gains: per compensator name, its `compensator`
# section, used unchanged on every arm, scenario, variant and seed of hic-bench.
# benchmarks/tune_gains.py writes this file; until it has run, each entry is the
# compensator's built-in defaults, and `nn` the paper's network (docs/paper.md), with no
# seed: the case's seed (the benchmark's seed) draws its initial weights.
# A compensator not listed here (a plug-in) runs with {type: <name>}.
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
momentum_observer:
  type: momentum_observer
disturbance_observer:
  type: disturbance_observer
time_delay:
  type: time_delay
adaptive:
  type: adaptive
rbf:
  type: rbf
