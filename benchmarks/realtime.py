"""Real-time behaviour: the controller step and the whole cycle, and the loop on franky-sim.

Part 1 (no robot): for the paper's arm (configs/paper.yaml), the Panda
(configs/panda_wall.yaml) and the FR3 (configs/fr3_wall.yaml on our own plant),
the with-NN controller of the config (network trained off-line as hic-run
does) replays the states of its own closed-loop run; each step
(``est.state`` + ``step_into``, what the Franka plant's loop computes
between ``sense()`` and ``advance()``) is timed at a 1 kHz pace (the next
step starts on the next millisecond), with Python's collector running as
usual and with it frozen and disabled (as the Franka plant runs).

For the FR3 the WHOLE cycle is also timed (``fr3.cycle``, :func:`whole_cycle`):
configs/fr3_wall.yaml's cases (``--cycle-cases``, default with_nn and
momentum_observer) run through ``experiment.franka.run_case`` (the plant, the
loop, the controller: exactly what runs on the robot) against
``plants.franka.replay.ReplayDriver``, a stand-in for pylibfranka whose
readOnce returns recorded states at a 1 kHz pace (the with-NN case's own run on
our plant) and whose writeOnce keeps the command: readOnce returning →
writeOnce called, p50 / p99 / p99.9 / max, and its parts from the plant's own
record (sense, controller, advance), for the compiled cycle and the Python one
(``--cycle``; ``plant.franka.cycle``).

Part 2 (``--robot``): franky-sim is started with the table
(``python -m hybrid_impedance.cli.franka_sim``) and configs/fr3_wall.yaml's
cases run for ``--seconds`` (default 30 s; the references hold their end
values after 3 s) through pylibfranka: compute time, loop period, deadline
misses and the robot's command success rate, and the WHOLE cycle as the
robot sees it: from ``readOnce`` returning to ``writeOnce`` returning (the
observer, the controller, the checks, building and sending the command),
timed around pylibfranka's own calls (``whole_cycle``, the run's samples
only, not the approach move).

    PYTHONPATH=. python benchmarks/realtime.py [--steps 10000] [--arms fr3] [--robot]

Prints a JSON summary (times in ms) with the machine's load (``os.getloadavg``).
The target of issue 27 is sense → advance p99.9 ≤ 0.3 ms with the observer
(``fr3.cycle["with_nn/compiled"].whole``; docs/robots.md, "The cycle's budget").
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


def _case(name: str, case_name: str = "with_nn"):
    if name == "fr3":
        from hybrid_impedance.experiment.franka import load_case
        from hybrid_impedance.schema import PlantChoice

        case = load_case(ROOT / "configs" / "fr3_wall.yaml", case_name)[0]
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
    out["n_joints"] = int(est.n)
    return out


def fr3_recording(seconds: float, case_name: str = "with_nn"):
    """The states of a configs/fr3_wall.yaml case on our own plant, as a robot sends them.

    q and q̇ per 1 ms sample; τ_J, the link-side torque a joint sensor reads, is
    the torque the controller applied over the interval that ended at the
    sample less the joint friction then (zero at the first sample: the arm's
    gravity, with τ = ĝ... as the controller's first command): so the plant's
    observer sees the contact, as on franky-sim. The references hold their end
    values after 3 s. Each case replays its own closed-loop run: the replayed arm does
    not answer the commands, and a compensator that integrates what the model does not
    explain (``momentum_observer``) runs away on another controller's states.
    """
    from hybrid_impedance.plants.franka.replay import Recording

    case = _case("fr3", case_name)
    case = case.model_copy(update={"simulation": case.simulation.model_copy(
        update={"duration": seconds})})
    sc = build_case(case)
    comp, _, _ = make_compensator(case.compensator, sc.task.m,
                                  lambda: sc.run(NoCompensator(sc.task.m)), case.seed)
    log = sc.run(comp)
    if not log.completed:
        raise RuntimeError(f"fr3 {case_name} on our plant: {log.fault}")
    tau_J = np.empty_like(log.tau)
    tau_J[0] = log.tau[0]
    tau_J[1:] = log.tau[:-1] - log.tau_friction[:-1]
    return Recording(log.q, log.dq, tau_J)


def whole_cycle(steps: int, case_name: str = "with_nn", cycle: str = "compiled",
                fifo: int = 0) -> dict:
    """The FrankaPlant's own sense() → controller → advance() on replayed states, paced at 1 kHz.

    configs/fr3_wall.yaml's case runs through ``experiment.franka.run_case`` (what runs
    on the robot: the plant, the loop's Python path, the controller, the collector
    frozen) against :class:`~hybrid_impedance.plants.franka.replay.ReplayDriver`,
    pylibfranka's stand-in whose readOnce returns the states of
    :func:`fr3_recording` one per millisecond and whose writeOnce keeps the command.
    ``whole``: readOnce returning → writeOnce called, per run cycle; its parts from
    the plant's own record: ``sense`` (readOnce returning → sense() returning),
    ``controller`` (sense() returning → advance() called, the loop's checks
    included), ``advance`` (advance() called → writeOnce called). ``fifo``: a
    SCHED_FIFO priority the motion runs at (libfranka's kEnforce does so on a robot),
    0: the ordinary scheduler.
    """
    from hybrid_impedance.errors import SimulationFault
    from hybrid_impedance.experiment.franka import load_case, run_case
    from hybrid_impedance.plants.franka.replay import ReplayDriver

    rec = fr3_recording(steps * 1e-3 + 0.01, case_name)
    gc.collect()
    case, options = load_case(ROOT / "configs" / "fr3_wall.yaml", case_name, {"cycle": cycle})
    case = case.model_copy(update={"simulation": case.simulation.model_copy(
        update={"duration": (steps + 1) * 1e-3})})
    lead = 1 + 1000 + int(round(options.tare_time * 1000))  # the move (1 s at rest) and tare
    driver = ReplayDriver(rec.held(lead), pace=True, fifo=fifo, capacity=steps + lead + 1000)
    load0 = os.getloadavg()
    fault = None
    try:
        run, plant = run_case(case, options, driver=driver)
    except SimulationFault as exc:  # the samples before it are timed all the same
        fault, plant = str(exc), exc.plant  # type: ignore[attr-defined]
    finally:
        if fifo:  # the driver restores it at the motion's end; this is for a fault before
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    record = plant.record()
    K = len(record["t"])
    r0 = 1 + int(np.ceil(plant.move_time * 1000)) + int(round(options.tare_time * 1000))
    # the run's cycles but its first (the loop's set-up) and its last (sensed, not commanded)
    run_ = slice(1, K - 1)
    whole = (driver.write_ns[r0:r0 + K] - driver.read_ns[r0:r0 + K])[run_]
    parts = {name: record[key][run_] * 1e9 for name, key in
             (("sense", "sense_time"), ("controller", "compute"), ("advance", "advance_time"))}
    out = {"whole": _stats(whole), **{k: _stats(v) for k, v in parts.items()},
           "first_cycle_ms": float((driver.write_ns[r0] - driver.read_ns[r0]) * 1e-6),
           "fault": fault, "samples": K,
           "cycle": options.cycle, "fifo": fifo,
           "slowest": [{"cycle": int(i) + 1, "whole": float(whole[i] * 1e-6),
                        **{k: float(v[i] * 1e-6) for k, v in parts.items()}}
                       for i in np.argsort(whole)[-5:][::-1]],
           "load_before": load0, "load_after": os.getloadavg()}
    return out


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
    parser.add_argument("--cycle-cases", nargs="*", default=["with_nn", "momentum_observer"],
                        help="configs/fr3_wall.yaml's cases whose whole cycle is timed")
    parser.add_argument("--cycle", nargs="*", default=["compiled", "python"],
                        help="the plant's cycle (plant.franka.cycle) to time")
    parser.add_argument("--fifo", type=int, default=0,
                        help="also time the cycle at this SCHED_FIFO priority, as libfranka's "
                        "kEnforce runs its control loop (needs the right to)")
    args = parser.parse_args(argv)
    res: dict = {"load_before": os.getloadavg(), "cpus": os.cpu_count()}
    for arm in args.arms:
        res[arm] = controller_step(arm, args.steps)
        res[arm]["load_after"] = os.getloadavg()
        if arm == "fr3":
            res[arm]["cycle"] = {f"{c}/{cy}" + (f"/fifo{f}" if f else ""):
                                 whole_cycle(args.steps, c, cy, f)
                                 for c in args.cycle_cases for cy in args.cycle
                                 for f in sorted({0, args.fifo})}
    if args.robot:
        res["franky_sim"] = robot_loop(args.seconds)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
