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
# # The paper's Table 1 and Figure 8
#
# `hic-run paper` (the shipped `configs/paper.yaml`), from Python: the paper's experiment (a 2-DOF
# PUMA 560 pressing on a Mills–Lockhorst wall while sliding 0.432 m along it in
# 3 s, its model 20 % off and ignorant of the joint friction), run without and
# with the neural-network compensator. [The reproduction page](../reproduction.md)
# discusses the numbers; [the paper page](../paper.md) maps every equation to
# the code. The source of this page is `docs/tutorials/paper.py` (jupytext
# `py:percent`); it runs from any folder, in a clone or an installed wheel.

# %% tags=["remove_cell"]
# ruff: noqa: D100
# (the line above keeps the docstring rule off this notebook; the cell is not rendered)

# %%
import json
import tempfile
import time
from pathlib import Path

from IPython.display import Image, display

from hybrid_impedance.cli import main as hic_run

out = Path(tempfile.mkdtemp(prefix="hic-paper-")) / "paper"

# %% [markdown]
# ## The run
#
# `hic-run`'s own entry point, with its arguments: the shipped config's name and a
# run folder.
# It prints each case's sum squared errors beside the paper's Table 1 and writes
# the run folder: a CSV log per case, the network's weights, `metrics.json`,
# the figures and the resolved config that repeats the run.

# %%
t0 = time.perf_counter()
exit_code = hic_run(["paper", "--out", str(out)])
print(f"exit code {exit_code}, {time.perf_counter() - t0:.1f} s")
print(sorted(p.name for p in out.iterdir()))

# %% [markdown]
# ## Table 1
#
# The sum squared errors over the 3000 control samples (position in m², velocity
# in (m/s)², force in N²), ours beside the paper's (the config's `compare` section),
# both from the run's `metrics.json`.

# %%
saved = json.loads((out / "metrics.json").read_text())
metrics, paper = saved["cases"], saved["compare"]
labels = {"sse_pos": "SSE(pos), m²", "sse_vel": "SSE(vel), (m/s)²", "sse_fe": "SSE(f_e), N²"}
print(f"{'':18}" + "".join(f"{case + ' ours':>16}{'paper':>11}" for case in paper))
for key, label in labels.items():
    print(f"{label:18}" + "".join(f"{metrics[case][key]:16.4g}{paper[case][key]:11.4g}"
                                  for case in paper))
for key, label in labels.items():
    ours = metrics["without_nn"][key] / metrics["with_nn"][key]
    theirs = paper["without_nn"][key] / paper["with_nn"][key]
    print(f"{label}: the network divides it by {ours:.3g} (paper: {theirs:.3g})")

# %% [markdown]
# ## Figure 8
#
# The paper's Figure 8 shows the contact force error e_f = f_e − f_d and the
# coordinate error along the wall, e_y, without the network (its Figure 11 is the
# same with it). `hic-run` draws both into `figures/<case>_errors.png`:

# %%
for case in ("without_nn", "with_nn"):
    display(Image(filename=str(out / "figures" / f"{case}_errors.png")))

# %% tags=["remove_cell"]
import shutil  # noqa: E402 - the clean-up of this page's run folder (not rendered)

shutil.rmtree(out.parent)
