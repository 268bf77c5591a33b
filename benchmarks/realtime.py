"""Real-time behaviour: the controller step paced at 1 kHz, and the whole loop against franky-sim.

Part 1 (no robot): for the paper's arm (configs/paper.yaml), the Panda
(configs/panda_wall.yaml) and the FR3 (configs/fr3_wall.yaml on our own plant),
the with-NN controller of the config (network trained off-line as hic-run
does) replays the states of its own closed-loop run; each step
(``est.state`` + ``step_into``, what the Franka plant's loop computes
between ``sense()`` and ``advance()``) is timed at a 1 kHz pace (the next
step starts on the next millisecond), with Python's collector running as
usual and with it frozen and disabled (as the Franka plant runs).

Part 2 (``--robot``): franky-sim is started with the table
(``python -m hybrid_impedance.plants.franka_sim``) and configs/fr3_wall.yaml's
with-NN case runs for ``--seconds`` (default 30 s; the references hold
their end values after 3 s) through pylibfranka: compute time, loop period,
deadline misses and the robot's command success rate.

    PYTHONPATH=. python benchmarks/realtime.py [--steps 10000] [--robot] [--seconds 30]

Prints a JSON summary (times in ms) with the machine's load (``os.getloadavg``).
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control.compensators import NoCompensator  # noqa: E402
from hybrid_impedance.experiment.run import build_scenario, make_compensator  # noqa: E402
from hybrid_impedance.io.config import parse_config  # noqa: E402


def _case(name: str):
    if name == "fr3":
        from hybrid_impedance.experiment.franka import load_case
        from hybrid_impedance.spec import PlantChoice

        case = load_case(ROOT / "configs" / "fr3_wall.yaml", "with_nn")[0]
        return case.model_copy(update={"plant": PlantChoice()})  # the FR3 on our own plant
    path = ROOT / "configs" / f"{name}.yaml"
    return parse_config(yaml.safe_load(path.read_text()), path.parent).cases["with_nn"]


def _stats(ns: np.ndarray) -> dict:
    ms = ns * 1e-6
    return {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
            "p99.9": float(np.percentile(ms, 99.9)), "max": float(ms.max()), "n": len(ms)}


def controller_step(name: str, steps: int) -> dict:
    """The with-NN controller step of a config, paced at 1 kHz, collector on and frozen."""
    case = _case(name)
    sc = build_scenario(case)
    comp, _, _ = make_compensator(case.compensator, sc.task.m,
                                  lambda: sc.run(NoCompensator(sc.task.m)), case.seed)
    log = sc.run(comp)  # the states the controller meets in closed loop
    ctl = sc.controller(comp)
    est = ctl.model
    ref = np.hstack([sc.reference.p, sc.reference.v, sc.reference.a, sc.reference.f_d])
    R, N = sc.reference.R, len(log)
    rec = np.empty(ctl.record_size)
    wrench = np.zeros((N, 6))  # what the plant's sensor gave (bench.py's reconstruction)
    for j in range(N):
        F, _, _ = sc.plant.contact(log.q[j], log.dq[j], log.env_state[j])  # type: ignore[attr-defined]
        wrench[j, :3] = -F
    out: dict = {}
    for mode in ("collector", "frozen"):
        if mode == "frozen":
            gc.collect()
            gc.freeze()
            gc.disable()
        ns = np.empty(steps, dtype=np.int64)
        clock = time.perf_counter_ns
        tick = clock()
        for i in range(steps):
            j = i % N
            if j == 0:
                ctl.reset(est.state(log.q[0], log.dq[0]))
            tick += 1_000_000
            while clock() < tick - 50_000:   # sleep most of the millisecond, spin the rest
                time.sleep(2e-5)
            while clock() < tick:
                pass
            t0 = clock()
            ctl.step_into(rec, est.state(log.q[j], log.dq[j], copy=False), ref[j], R[j],
                          wrench[j])
            ns[i] = clock() - t0
        if mode == "frozen":
            gc.enable()
            gc.unfreeze()
        out[mode] = _stats(ns)
    out["n_joints"] = int(est.n)
    return out


def robot_loop(seconds: float) -> dict:
    """configs/fr3_wall.yaml's with-NN case for ``seconds`` s against franky-sim."""
    from hybrid_impedance.experiment.franka import load_case, run_case

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    srv = subprocess.Popen([sys.executable, "-m", "hybrid_impedance.plants.franka_sim",
                            "--point", "0.5", "0", "0.44", "--normal", "0", "0", "1"],
                           stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        if srv.stdout is None or not srv.stdout.readline().startswith("ready"):
            raise RuntimeError("franky-sim did not start")
        out = {}
        base = None
        for name in ("without_nn", "with_nn"):
            case, options = load_case(ROOT / "configs" / "fr3_wall.yaml", name)
            case = case.model_copy(update={"simulation": case.simulation.model_copy(
                update={"duration": seconds})})
            load0 = os.getloadavg()
            run, plant = run_case(case, options, baseline=base)
            base = base if base is not None else run.result
            out[name] = dict(plant.timing(), completed=bool(run.result.completed),
                             load_before=load0, load_after=os.getloadavg())
        return out
    finally:
        srv.send_signal(signal.SIGTERM)
        srv.wait(30)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=10_000)
    parser.add_argument("--robot", action="store_true", help="also the loop against franky-sim")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--arms", nargs="*", default=["paper", "panda_wall", "fr3"])
    args = parser.parse_args(argv)
    res: dict = {"load_before": os.getloadavg(), "cpus": os.cpu_count()}
    for arm in args.arms:
        res[arm] = controller_step(arm, args.steps)
        res[arm]["load_after"] = os.getloadavg()
    if args.robot:
        res["franky_sim"] = robot_loop(args.seconds)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
