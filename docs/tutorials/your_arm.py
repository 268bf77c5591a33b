# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Your arm in ten minutes
#
# This notebook takes an arm the project has no config for, the UR5 of
# example-robot-data, from its URDF to a force-controlled slide on a wall:
#
# 1. load the arm and inspect it,
# 2. make a starter experiment, as `hic-init` does,
# 3. run it without and with the paper's network, and plot the force and the errors,
# 4. sweep the wall's stiffness over three values,
# 5. swap the compensator for other ones, including one of your own.
#
# It uses only the library's public names (`import hybrid_impedance as hi`,
# [the API reference](../reference/api.md)) and `hybrid_impedance.experiment.starter`. The
# first run in a fresh environment compiles the hot path once (about a minute);
# after that each 3 s run takes a second or two. The source of this page is
# `docs/tutorials/your_arm.py`, a plain-text notebook (jupytext `py:percent`):
# open it in Jupyter with jupytext, or run it as a script.

# %% tags=["remove_cell"]
# ruff: noqa: D100
# (the line above keeps the docstring rule off this notebook; the cell is not rendered)

# %%
import time

import matplotlib.pyplot as plt
import numpy as np

import hybrid_impedance as hi
from hybrid_impedance.experiment.starter import inspect_arm, starter_config

# %% [markdown]
# ## 1. The arm
#
# `hi.example_robot_data_path` finds a file of the example-robot-data package;
# `hi.load_urdf` loads any URDF with revolute or prismatic joints and names the
# frame whose origin is the tool point. `inspect_arm` tells what a new user needs
# to know: joints, limits, masses, which tool axis points out of the gripper and
# how far the arm reaches.

# %%
URDF = "ur_description/urdf/ur5_robot.urdf"   # relative to example-robot-data
TOOL = "tool0"

arm = hi.load_urdf(hi.example_robot_data_path(URDF), TOOL,
                   package_dirs=[hi.example_robot_data_dir()])
robot, inspection = inspect_arm(URDF, TOOL)
print(f"{arm.n} joints: {', '.join(arm.joint_names)}")
print(inspection.describe())

# %% [markdown]
# ## 2. A starter experiment
#
# `starter_config` makes the config that `hic-init ... --surface wall` writes: a
# wall within reach, the tool axis into it, a slide along it with a force ramp,
# gains scaled to the arm (10 rad/s on every axis), the paper's +20 % model error
# and a joint friction the controller does not know. Every choice comes with a
# line of explanation.

# %%
starter = starter_config(URDF, TOOL, "wall", duration=3.0)
for note in starter.notes:
    print("-", note)
config = starter.config   # the YAML config as plain values (starter.yaml() is the file)

# %% [markdown]
# The config's sections are the API's own types, so the same experiment in
# Python is the mapping's values passed to them (`hic-run` validates a YAML file
# into exactly these objects):

# %%
wall_cfg, task_cfg = config["wall"], config["task"]
friction = hi.Friction(**config["robot"]["friction"])


def experiment(Ke: float = wall_cfg["Ke1"]) -> hi.ContactExperiment:
    """The starter experiment, on a wall of stiffness Ke (N/m)."""
    sections = {key: value for key, value in config.items() if key in hi.Case.model_fields}
    return hi.ContactExperiment(**dict(
        sections,
        robot=hi.Robot.of(arm, friction),             # the arm loaded above, its friction
        wall=hi.Wall(**dict(wall_cfg, Ke1=Ke, Ke2=Ke)),
        compensator=hi.NoCompensation(),
    ))


exp = experiment()

# %% [markdown]
# ## 3. Without and with the network
#
# `run_cases` runs each case; the run without compensation is simulated once
# and shared: it is the `NoCompensation` case and the network's off-line
# training data. `run.table()` is the table `hic-run` prints.

# %%
t0 = time.perf_counter()
run = exp.run_cases({"without_nn": hi.NoCompensation(), "with_nn": hi.NeuralNetwork()})
print(f"two cases in {time.perf_counter() - t0:.1f} s")
print(run.table())

# %% [markdown]
# Each case's `result` holds the logs, one row per control sample: `t`, the
# force `f_e` and its reference `f_d` on the force axes (force axes come first
# in every per-axis vector), the errors `e = x_d − x` on every task axis, and
# more (`q`, `tau`, `eps`, `phi`, ...).

# %%
fig, (ax_f, ax_e) = plt.subplots(1, 2, figsize=(11, 3.8))
for name, style in (("without_nn", "-"), ("with_nn", "--")):
    r = run.cases[name].result
    along = [i for i, axis in enumerate(r.axes) if axis in ("x", "y")]  # r.axes: task axes
    ax_f.plot(r.t, r.f_e[:, 0], style, label=name)
    ax_e.semilogy(r.t, 1e3 * np.linalg.norm(r.e[:, along], axis=1) + 1e-9, style, label=name)
ax_f.plot(r.t, r.f_d[:, 0], "k:", label="desired")
ax_f.set(xlabel="t (s)", ylabel="normal force f_e (N)", title="force on the wall")
ax_e.set(xlabel="t (s)", ylabel="position error (mm)", title="error along the wall (x, y)")
ax_f.legend(), ax_e.legend()
fig.tight_layout()

# %% [markdown]
# `run.save("runs/ur5_wall")` would write the folder `hic-run` writes (CSV logs,
# weights, `metrics.json`, figures and a `config.resolved.yaml` that `hic-run`
# repeats exactly).
#
# ## 4. Sweep the wall's stiffness
#
# Three walls, 10× apart, with and without the network. `hic-sweep` does this
# from a sweep file over any config key (in parallel, or on a Dask cluster;
# see [the sweeps page](../sweeps.md)); from Python it is a loop.

# %%
rows = []
for Ke in (1e3, 1e4, 1e5):
    m = experiment(Ke).run_cases({"without_nn": hi.NoCompensation(),
                                  "with_nn": hi.NeuralNetwork()}).metrics
    rows.append((Ke, m["without_nn"]["sse_fe"], m["with_nn"]["sse_fe"],
                 m["without_nn"]["sse_pos"], m["with_nn"]["sse_pos"]))
print(f"{'Ke (N/m)':>9} {'SSE(f_e) without':>17} {'with NN':>10} "
      f"{'SSE(pos) without':>17} {'with NN':>10}")
for Ke, f0, f1, p0, p1 in rows:
    print(f"{Ke:9.0e} {f0:17.4g} {f1:10.4g} {p0:17.4g} {p1:10.4g}")

# %% [markdown]
# ## 5. Swap the compensator
#
# A case is any compensator: the paper's network with other settings (here a
# wider one with a bounded learning rule, σ-modification), a built-in of another
# kind (time-delay estimation; the observers, the adaptive law and the RBF network
# are `compensator.type` names too, see [compensators](../compensators.md)), or a
# `hi.Compensator` of your own (`hi.TargetCompensator` for the paper's form, as here). A
# compensator gives Φ, an acceleration added in the inner loop
# (eq 15), and learns from ε = Ψ − Φ, the part of the model error it has not yet
# cancelled. The simplest learner lets Φ follow ε: Φ ← Φ + γ ε.

# %%
class FollowEps(hi.TargetCompensator):
    """Φ ← Φ + γ ε: a running estimate of the model error, with no model of it."""

    def __init__(self, m: int, gain: float = 0.05):
        self.m, self.gain = m, gain

    def reset(self, x_t0):
        """Start a run with Φ = 0."""
        self.phi = np.zeros(self.m)

    def output(self, x_t):
        """Φ, whatever the target position."""
        return self.phi

    def update(self, eps):
        """Move Φ a fraction γ of the way towards Φ + ε."""
        self.phi = self.phi + self.gain * eps


m = len(task_cfg["force_axes"]) + len(task_cfg["impedance_axes"])
cases = {
    "without_nn": hi.NoCompensation(),
    "paper_nn": hi.NeuralNetwork(),
    "wide_nn_sigma": hi.NeuralNetwork(hidden=20, learning=hi.LearningRule(
        "sigma_modification", sigma=1e-3)),
    "follow_eps": FollowEps(m),
    "time_delay": hi.TimeDelaySpec(),   # a built-in per-sample compensator (no training)
}
t0 = time.perf_counter()
swapped = exp.replace(name="swapped").run_cases(cases)
print(f"{len(cases)} cases in {time.perf_counter() - t0:.1f} s")
print(swapped.table())

# %%
fig, ax = plt.subplots(figsize=(7, 3.5))
for name in cases:
    r = swapped.cases[name].result
    ax.plot(r.t, r.f_e[:, 0] - r.f_d[:, 0], label=name)
ax.set(xlabel="t (s)", ylabel="f_e − f_d (N)", title="force error, per compensator")
ax.legend()
fig.tight_layout()

# %% [markdown]
# ## Next
#
# - `hic-init URDF --tool FRAME --surface wall --out my_arm.yaml && hic-run my_arm.yaml`
#   does steps 1–3 from the shell ([other arms](../arms.md#your-own-arm)).
# - [The library API](../api.md) lists every piece; [the config reference](../reference/config.md)
#   every key of a config file.
# - [Plug-in interfaces](../reference/plugins.md): your own environment, plant,
#   references, sensors and acceleration estimator.
