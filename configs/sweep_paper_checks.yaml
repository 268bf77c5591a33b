# Two checks on the paper reproduction (docs/reproduction.md):
# - the sign of the paper's "20 % deviation": the controller's model 20 % low
#   (scale 0.8) as well as 20 % high (1.2, the default reading);
# - the integration step: RK4 at 1 ms (one step per control period) and at
#   0.25 ms (four steps), which should give the same metrics.
#   hic-sweep configs/sweep_paper_checks.yaml     -> runs/sweep_paper_checks/
name: sweep_paper_checks
config: paper.yaml
cases: [without_nn, with_nn]
method: grid
parameters:
  - name: model_scale
    keys: [estimate.mass_scale, estimate.com_scale, estimate.inertia_scale]
    values: [0.8, 1.2]
  - name: integration_step
    key: simulation.integration_step
    values: [0.001, 0.00025]
summary:
  x: model_scale
  metrics: [sse_pos, sse_vel, sse_fe]
