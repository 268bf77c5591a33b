# Real sensing on the paper's task (configs/paper.yaml): joint encoders of
# 2^14, 2^18 and 2^22 counts per revolution (velocity by finite differences of
# the quantized positions) × white noise on the wrist F/T sensor of σ = 0.01,
# 0.1 and 1 N × the estimator of the acceleration in ε, with and without the
# network: 3 × 3 × 4 = 36 points × 2 cases (docs/beyond.md).
#   hic-sweep configs/sweep_sensing.yaml      -> runs/sweep_sensing/
name: sweep_sensing
config: paper.yaml
cases: [without_nn, with_nn]
method: grid
overrides:
  sensors.encoder.velocity: finite_difference
parameters:
  - name: counts_per_rev
    key: sensors.encoder.counts_per_rev
    values: [16384, 262144, 4194304]
  - name: ft_noise           # N, σ on each force component
    key: sensors.force.noise
    values: [0.01, 0.1, 1.0]
  - name: estimator
    key: sensors.acceleration.estimator
    values: [ideal, finite_difference, filtered, kalman]
summary:
  x: ft_noise
  metrics: [sse_pos, sse_fe]
  log_y: true
