# Robustness to model error: the paper's task (configs/paper.yaml) with the
# controller's inertial parameters off by 0 % to 50 % (every body's mass,
# centre of mass and rotational inertia scaled by 1.0 ... 1.5 together), with
# and without the network. The plant's joint friction stays unknown to the
# controller at every point, so even at scale 1.0 there is a model error.
#   hic-sweep configs/sweep_uncertainty.yaml      -> runs/sweep_uncertainty/
name: sweep_uncertainty
config: paper.yaml
cases: [without_nn, with_nn]
method: grid
parameters:
  - name: model_scale        # 1 + relative error of the controller's model
    keys: [estimate.mass_scale, estimate.com_scale, estimate.inertia_scale]
    linspace: [1.0, 1.5, 6]
summary:
  x: model_scale
  metrics: [sse_pos, sse_vel, sse_fe]
