"""Real-time behaviour: the controller step and the whole cycle, and the loop on franky-sim.

Part 1 (no robot): for the paper's arm (configs/paper.yaml), the Panda
(configs/panda_wall.yaml) and the FR3 (configs/fr3_wall.yaml on our own plant),
the with-NN controller of the config (network trained off-line as hic-run
does) replays the states of its own closed-loop run; each step
(``est.state`` + ``step_into``, what the Franka plant's loop computes
between ``sense()`` and ``advance()``) is timed at a 1 kHz pace (the next
step starts on the next millisecond), with Python's collector running as
usual and with it frozen and disabled (as the Franka plant runs). For the
FR3 the whole cycle's computation is also timed (``cycle``): what
``FrankaPlant.sense()`` computes after ``readOnce`` returns (the momentum
observer's update on q, q̇ and τ_J, the tool Jacobian, the wrench through
(Jᵀ)⁺, the nominal gravity g(q)), the controller step, and what
``advance()`` computes before ``writeOnce`` (τ − g and the torque, velocity
and position checks); the libfranka calls themselves are not in it.

Part 2 (``--robot``): franky-sim is started with the table
(``python -m hybrid_impedance.cli.franka_sim``) and configs/fr3_wall.yaml's
cases run for ``--seconds`` (default 30 s; the references hold their end
values after 3 s) through pylibfranka: compute time, loop period, deadline
misses and the robot's command success rate, and the WHOLE cycle as the
robot sees it: from ``readOnce`` returning to ``writeOnce`` returning (the
observer, the controller, the checks, building and sending the command),
timed around pylibfranka's own calls (``whole_cycle``, the run's samples
only, not the approach move).

    PYTHONPATH=. python benchmarks/realtime.py [--steps 10000] [--robot] [--seconds 30]

Prints a JSON summary (times in ms) with the machine's load (``os.getloadavg``).
The target of issue 27 (sense → advance p99.9 ≤ 0.3 ms with the observer)
needs the compiled compensators; what is measured here is the code as it is.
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
from hybrid_impedance.experiment.run import build_case, make_compensator  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402


def _case(name: str):
    if name == "fr3":
        from hybrid_impedance.experiment.franka import load_case
        from hybrid_impedance.schema import PlantChoice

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
    sc = build_case(case)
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
    if name == "fr3":
        out["cycle"] = _whole_cycle(sc, ctl, log, ref, R, steps)
    out["n_joints"] = int(est.n)
    return out


def _whole_cycle(sc, ctl, log, ref, R, steps: int) -> dict:
    """The FR3's sense → advance computation (module docstring), paced at 1 kHz, frozen gc.

    The observer and the checks are the Franka plant's own pieces (its
    MomentumObserver, gravity and limits) on the states of the closed-loop
    run; τ_J is the torque the controller computed at that sample (the
    values do not change the cost).
    """
    import pinocchio as pin

    from hybrid_impedance.plants.franka_options import (
        FR3_DQ_MAX,
        FR3_Q_MAX,
        FR3_Q_MIN,
        FR3_TAU_MAX,
        FrankaOptions,
    )
    from hybrid_impedance.robot.momentum import MomentumObserver

    o = FrankaOptions()
    nominal = sc.robot
    obs = MomentumObserver(nominal, o.observer_gain, 1e-3)
    est = ctl.model
    tau_max = np.asarray(FR3_TAU_MAX) * o.tau_margin
    dq_max = np.asarray(FR3_DQ_MAX) * o.dq_max_scale
    q_lo, q_hi = np.asarray(FR3_Q_MIN) + o.q_margin, np.asarray(FR3_Q_MAX) - o.q_margin
    normal = np.asarray(sc.environment.normal, float)  # type: ignore[attr-defined]
    N = len(log)
    rec = np.empty(ctl.record_size)
    tau_j = np.zeros(7)
    obs.reset(log.q[0], log.dq[0])
    ns = np.empty(steps, dtype=np.int64)
    clock = time.perf_counter_ns
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        tick = clock()
        for i in range(steps):
            j = i % N
            if j == 0:
                ctl.reset(est.state(log.q[0], log.dq[0]))
            tick += 1_000_000
            while clock() < tick - 50_000:
                time.sleep(2e-5)
            while clock() < tick:
                pass
            t0 = clock()
            q, dq = log.q[j], log.dq[j]
            # sense(): observer, Jacobian, wrench, gravity, the normal force
            r = obs.update(q, dq, tau_j)
            J = nominal.tool_jacobian(q)
            w = -obs.wrench_on_tool(J, r)
            g = pin.computeGeneralizedGravity(nominal.model, nominal.data, q).copy()
            f_n = float(w[:3] @ -normal)
            # the controller
            ctl.step_into(rec, est.state(q, dq, copy=False), ref[j], R[j], w)
            tau = rec[:7]
            # advance(): the command and its checks
            sent = tau - g
            bad = (not (np.all(np.isfinite(sent)) and np.all(np.isfinite(q)))
                   or bool((np.abs(sent) > tau_max).any()) or bool((np.abs(dq) > dq_max).any())
                   or bool(((q < q_lo) | (q > q_hi)).any()))
            ns[i] = clock() - t0
            tau_j[:] = tau
            del bad, f_n
    finally:
        gc.enable()
        gc.unfreeze()
    return _stats(ns)


class _TimedControl:
    """pylibfranka's active torque control, with the time each readOnce and writeOnce returned."""

    def __init__(self, ctl, reads: list, writes: list):
        self.ctl, self.reads, self.writes = ctl, reads, writes

    def readOnce(self):  # noqa: N802 (libfranka's name)
        out = self.ctl.readOnce()
        self.reads.append(time.perf_counter_ns())
        return out

    def writeOnce(self, cmd):  # noqa: N802
        self.ctl.writeOnce(cmd)
        self.writes.append(time.perf_counter_ns())

    def __getattr__(self, name):
        return getattr(self.ctl, name)


def _timed_robot(pf, reads: list, writes: list):
    """A pylibfranka.Robot whose torque control is a :class:`_TimedControl`."""

    class TimedRobot(pf.Robot):
        def start_torque_control(self, *args, **kwargs):
            reads.clear()
            writes.clear()
            return _TimedControl(super().start_torque_control(*args, **kwargs), reads, writes)

    return TimedRobot


def _cycle_stats(reads: list, writes: list, samples: int) -> dict:
    """readOnce return → writeOnce return, over the run's ``samples`` control cycles.

    Each writeOnce is paired with the last readOnce that returned before it
    (libfranka's active control alternates them). The approach move and the
    hold come first, and the last writeOnce is the stop the plant's close()
    sends (``motion_finished``: libfranka waits there for the robot to end
    the motion, about 0.2 s measured), not a control cycle: the run is the
    ``samples`` pairs before that one.
    """
    r, w = np.asarray(reads, dtype=np.int64), np.asarray(writes, dtype=np.int64)
    i = np.searchsorted(r, w, side="right") - 1  # the last read before each write
    ok = i >= 0
    d_all = w[ok] - r[i[ok]]
    d = d_all[-samples - 1:-1]
    out = _stats(d)
    out["argmax"] = int(np.argmax(d))        # which cycle of the run was the slowest
    out["stop_ms"] = float(d_all[-1] * 1e-6)  # the close()'s stop command, ms
    return out


def robot_loop(seconds: float) -> dict:
    """configs/fr3_wall.yaml's cases for ``seconds`` s against franky-sim."""
    import pylibfranka as pf

    from hybrid_impedance.experiment.franka import load_case, run_case

    env = dict(os.environ, PYTHONPATH=str(ROOT))
    srv = subprocess.Popen([sys.executable, "-m", "hybrid_impedance.cli.franka_sim",
                            "--point", "0.5", "0", "0.44", "--normal", "0", "0", "1"],
                           stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        line = srv.stdout.readline() if srv.stdout is not None else ""
        if not line.startswith("ready"):
            raise RuntimeError("franky-sim did not start")
        host = line.split()[1]  # the first free loopback address (another may hold .0.1)
        out = {}
        base = None
        reads: list[int] = []
        writes: list[int] = []
        real = pf.Robot
        pf.Robot = _timed_robot(pf, reads, writes)
        try:
            for name in ("without_nn", "with_nn", "momentum_observer"):
                case, options = load_case(ROOT / "configs" / "fr3_wall.yaml", name,
                                          {"host": host})
                case = case.model_copy(update={"simulation": case.simulation.model_copy(
                    update={"duration": seconds})})
                load0 = os.getloadavg()
                run, plant = run_case(case, options, baseline=base)
                base = base if base is not None else run.result
                timing = plant.timing()
                out[name] = dict(timing, completed=bool(run.result.completed),
                                 whole_cycle=_cycle_stats(reads, writes,
                                                          int(timing["samples"]) - 1),
                                 load_before=load0, load_after=os.getloadavg())
        finally:
            pf.Robot = real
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
