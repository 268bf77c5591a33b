"""Per-sample cost of ``rbf`` and ``adaptive``: their Python step against their kernels.

    python benchmarks/compensator_kernels.py [--samples 500] [--repeats 5] [--json out.json]

Each compensator first runs in Python in a closed-loop run of a shipped config
(configs/paper.yaml: the 2-DOF arm, m = 2; configs/panda_wall.yaml: the 7-joint
Panda, m = 6), recording the inputs it was given; then both forms replay those
inputs from a fresh start: the Python ``step`` (numpy and Pinocchio) and the
kernels' ``sample`` (:class:`~hybrid_impedance.control.compensators.rbf.RBFKernels`,
:class:`~hybrid_impedance.control.compensators.adaptive.AdaptiveKernels`:
the numba kernels, and for adaptive its one Pinocchio call, the regressor at
the interval's midpoint). Printed: the least over the repeats (another
process's load only adds) of the mean µs per sample, and for adaptive the
Pinocchio calls of its Python form alone (two regressors and one ``crba``).

Then the compiled forms where they run, in the fused compiled period: the
closed-loop run of the config's first ``--samples`` samples with each
compensator, its µs per period beyond ``none``'s (what ``hic-bench``'s cost
column reports). The issue's targets on the Panda: ≤ 10 µs for rbf, ≤ 40 µs
for adaptive (its regressor included).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from dataclasses import fields
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control.compensators import (  # noqa: E402
    AdaptiveInverseDynamics,
    CompensatorInput,
    RBFCompensator,
    python_reference,
)
from hybrid_impedance.control.compensators.adaptive import AdaptiveKernels  # noqa: E402
from hybrid_impedance.control.compensators.rbf import RBFKernels  # noqa: E402
from hybrid_impedance.experiment.run import run_case  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402

ARMS = {"paper (2-DOF)": ROOT / "configs" / "paper.yaml",
        "panda (7 joints)": ROOT / "configs" / "panda_wall.yaml"}


def recorded_inputs(path: Path, cls, name: str, samples: int) -> list[CompensatorInput]:
    """The inputs a Python ``name`` is given over the first ``samples`` of the config's run."""
    raw = yaml.safe_load(path.read_text())
    raw["compensator"] = {"type": name}
    raw["simulation"]["duration"] = samples * raw["simulation"]["control_period"]
    case = parse_config(raw, path.parent, name=path.stem).cases["without_nn"]
    inputs: list[CompensatorInput] = []
    step = cls.step

    def recording(self, inp):
        inputs.append(CompensatorInput(**{f.name: copy.deepcopy(getattr(inp, f.name))
                                          for f in fields(inp) if f.name != "model"},
                                       model=inp.model))
        return step(self, inp)

    cls.step = recording
    try:
        with python_reference():  # the Python step (the compiled form would not call it)
            run_case(case)
    finally:
        cls.step = step
    return inputs


def period_cost(path: Path, samples: int, repeats: int) -> dict[str, float]:
    """µs per control period beyond ``none`` of the compiled rbf and adaptive (fused loop).

    The three compensators' runs alternate, ``repeats`` times; each one's least
    time counts (another process's load only ever adds to a run's time).
    """
    from hybrid_impedance.experiment.build import build_case
    from hybrid_impedance.experiment.run import make_compensator

    built = {}
    for name in ("none", "rbf", "adaptive"):
        raw = yaml.safe_load(path.read_text())
        raw["compensator"] = {"type": name}
        raw["simulation"]["duration"] = samples * raw["simulation"]["control_period"]
        case = parse_config(raw, path.parent, name=path.stem).cases["without_nn"]
        built[name] = (case, build_case(case))
    times: dict[str, list[float]] = {name: [] for name in built}
    for r in range(repeats + 1):  # the first round compiles or loads the kernels
        for name, (case, sc) in built.items():
            comp, _, _ = make_compensator(case.compensator, sc.task.m, lambda: None, 0)
            t0 = time.perf_counter()
            result = sc.run(comp)
            if r:
                times[name].append((time.perf_counter() - t0) / len(result.t) * 1e6)
    best = {name: min(v) for name, v in times.items()}
    return {f"{k} compiled, beyond none": v - best["none"] for k, v in best.items()
            if k != "none"} | {"none compiled period": best["none"]}


def per_sample(run, inputs: list, repeats: int) -> float:
    """The least over ``repeats`` of the mean µs per sample of run(inputs) (a fresh start each)."""
    times = []
    for _ in range(repeats):
        go = run()
        t0 = time.perf_counter()
        for k, inp in enumerate(inputs):
            go(k, inp)
        times.append((time.perf_counter() - t0) / len(inputs) * 1e6)
    return min(times)


def python_form(make):
    """A fresh Python compensator's per-sample call."""
    def run():
        comp = make()
        return lambda k, inp: comp.step(inp)
    return run


def rbf_kernels(m: int, n: int):
    """A fresh RBFKernels' per-sample call."""
    def run():
        kern, tau = RBFKernels(RBFCompensator(), m, n), np.zeros(n)
        return lambda k, inp: kern.sample(k, inp, tau)
    return run


def adaptive_kernels(model: pin.Model):
    """A fresh AdaptiveKernels' per-sample call."""
    def run():
        kern, tau = AdaptiveKernels(AdaptiveInverseDynamics(), model), np.zeros(model.nv)

        def go(k, inp):
            kern.sample(k, inp.dt, inp.q, inp.dq, inp.tau_prev, inp.J, inp.w_e, inp.M,
                        inp.J_task, inp.Jdot_dq_task, inp.xdd_t, tau)
        return go
    return run


def pinocchio_floor(model: pin.Model):
    """Two regressors and one crba per sample: what any form keeping Pinocchio pays."""
    def run():
        m2 = model.copy()
        d2 = m2.createData()
        a = np.zeros(model.nv)

        def go(k, inp):
            pin.computeJointTorqueRegressor(m2, d2, inp.q, inp.dq, a)
            pin.crba(m2, d2, inp.q)
            pin.computeJointTorqueRegressor(m2, d2, inp.q, inp.dq, a)
        return go
    return run


def main(argv: list[str] | None = None) -> int:
    """Print (and optionally save) the per-sample costs."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    out: dict = {}
    for arm, path in ARMS.items():
        rbf_in = recorded_inputs(path, RBFCompensator, "rbf", args.samples)
        ad_in = recorded_inputs(path, AdaptiveInverseDynamics, "adaptive", args.samples)
        m, n = rbf_in[0].x.size, rbf_in[0].dq.size
        model = ad_in[0].model.model
        row = {
            "rbf python": per_sample(python_form(RBFCompensator), rbf_in, args.repeats),
            "rbf kernels": per_sample(rbf_kernels(m, n), rbf_in, args.repeats),
            "adaptive python": per_sample(python_form(AdaptiveInverseDynamics), ad_in,
                                          args.repeats),
            "adaptive kernels": per_sample(adaptive_kernels(model), ad_in, args.repeats),
            "adaptive pinocchio calls": per_sample(pinocchio_floor(model), ad_in,
                                                   args.repeats),
        }
        row |= period_cost(path, args.samples, args.repeats)
        out[arm] = row
        print(f"{arm}: n = {n}, m = {m}, {len(rbf_in)} samples")
        for k, v in row.items():
            print(f"  {k:26s} {v:8.1f} µs/sample")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
