"""Speed of hybrid-impedance, measured against the floor of its Pinocchio calls.

    python benchmarks/bench.py [--json FILE] [--quick] [--profile FILE]

In one process, side by side:

* the controller step: the controller's model terms (M̂, ĥ, J, J̇q̇ from
  ``RobotModel.state``), the outer hybrid impedance law, inverse dynamics and
  the network's forward pass and update, for the 2-DOF paper arm and the
  7-DOF Panda (fingers locked, fingertip frame ``panda_hand_tcp``; the task
  built directly with the library): median and 99th percentile, µs;
* the paper's experiment per case (``configs/paper.yaml``): simulated seconds
  per wall second of the closed loop (``simulate``, with its logs, no
  figures); the set-up (scenario, and for the network its off-line training
  on an uncompensated run) is timed apart;
* the plants: one control period (``sense`` + ``advance``) of each plant on
  the paper's task with a Kelvin–Voigt wall (configs/paper_mujoco.yaml),
  replaying the torques of a closed-loop run: our Pinocchio plant (RK4, 1
  step; and the paper's Mills–Lockhorst wall) and MuJoCo (RK4 and
  implicitfast, 4 × 0.25 ms), median µs in contact and over the whole run;
* the floor: only the Pinocchio calls one control period needs (the
  controller's ``computeAllTerms`` + frame placement, Jacobian and J̇q̇; the
  plant's four RK4 right-hand sides, each a frame Jacobian and ``aba``),
  timed in a loop with nothing else. Step and floor are timed INTERLEAVED:
  repetitions alternate (a block of steps, then a block of floor calls on the
  same states) in one process, and the ratio is the median of the
  per-repetition ratios, printed with its range, so that a burst of load on
  the machine lands on both sides of a ratio;
* the cold start: ``hic-run configs/paper.yaml`` as a fresh process with an
  empty numba cache (it compiles the kernels), then with the warm cache, with
  and without its figures.

``--json FILE`` writes ``paper_realtime_factor`` {case: ×},
``controller_step_us`` {arm: {median, p99}}, ``floor_ratio`` {case: ×},
``plant_period_us`` {plant: {contact, all}} and the other figures, among them
``floor_ratio_range``, ``controller_floor_ratio_range``, ``setup_s`` {case: s}
and ``cold_start_s`` {empty_cache, warm_cache, warm_cache_no_figures}.
``--quick`` runs a few iterations only (a smoke test, not a measurement).
``--parts controller,paper`` runs only those parts (of ``controller``, ``paper``,
``plants``, ``cold``; default all): the ratios to the floor need only the first two,
and the cold start compiles every kernel anew (minutes on a loaded machine).
``--profile FILE`` profiles one with-NN run with pyinstrument and writes the
functions with the most own time. Targets are printed beside
the figures; nothing here asserts them.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # benchmark this checkout, not an installed copy

from hybrid_impedance.control.compensators import (  # noqa: E402
    NetworkWeights,
    NeuralCompensator,
    NoCompensator,
)
from hybrid_impedance.control.controller import (  # noqa: E402
    HybridImpedanceController,
    ImpedanceGains,
    NullspaceGains,
)
from hybrid_impedance.control.task import (  # noqa: E402
    SampledReference,
    TaskSpace,
    frame_from_normal,
    pose_trajectory,
    ramp,
)
from hybrid_impedance.experiment.run import build_case, make_compensator  # noqa: E402
from hybrid_impedance.plants import PinocchioPlant  # noqa: E402
from hybrid_impedance.plants.environments import MillsLockhorstWall  # noqa: E402
from hybrid_impedance.robot import Friction, example_robot_data_dir, load_urdf  # noqa: E402
from hybrid_impedance.schema.config import parse_config  # noqa: E402
from hybrid_impedance.simulation.loop import simulate  # noqa: E402

PAPER = ROOT / "configs" / "paper.yaml"
PAPER_MUJOCO = ROOT / "configs" / "paper_mujoco.yaml"
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: The parts of the benchmark (``--parts``).
PARTS = ("controller", "paper", "plants", "cold")
#: The targets: ratios to the Pinocchio floor (issue 25 item 7: the controller step per arm,
#: the full step with the network) and times of whole processes (issue 9).
TARGETS = {"floor_ratio_with_nn": 1.8, "controller_floor_ratio": {"paper_2dof": 2.5,
                                                                   "panda": 3.0},
           "setup_with_nn_s": 0.1, "hic_run_warm_s": 6.0, "hic_run_warm_no_figures_s": 3.0}


def percentiles(samples_ns: np.ndarray) -> dict:
    us = np.asarray(samples_ns, float) / 1e3
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
            "min": float(us.min()), "n": int(us.size)}


# --- the arms and their controllers ------------------------------------------


class Bench:
    """A controller with a network, replaying the states of a real closed-loop run.

    The states are those of a closed-loop run of this very controller (its
    network starting from the same weights): the controller is deterministic,
    so the replay repeats the run's computations exactly, with a physically
    consistent ε (random states would make ε huge and the weights blow up).
    Everything else is precomputed; the timed region is only
    ``est.state(q, q̇)`` and ``controller.step(...)``.
    """

    def __init__(self, name: str, plant: PinocchioPlant, controller: HybridImpedanceController,
                 reference: SampledReference, q0: np.ndarray):
        self.name, self.plant, self.controller = name, plant, controller
        self.robot = plant.robot
        log = simulate(plant, controller, reference, q0)
        if not log.completed:
            raise RuntimeError(f"{name}: the closed-loop run for the benchmark failed: "
                               f"{log.fault}")
        self.q, self.dq = log.q, log.dq
        self.refs = []
        for k in range(len(log)):
            F, _, _ = plant.contact(log.q[k], log.dq[k], log.env_state[k])
            w_e = np.zeros(6)
            w_e[:3] = -F
            self.refs.append((np.concatenate([reference.p[k], reference.v[k], reference.a[k],
                                              reference.f_d[k]]), reference.R[k], w_e))
        self.tau = log.tau
        self.contact_fraction = float(np.mean(log.f_contact > 0))

    def controller_step(self, iters: int, start: int = 0) -> np.ndarray:
        """ns per step: state (controller's model) + the control step, NN learning.

        The step as the simulation loop takes it: ``state(q, q̇, copy=False)`` and
        ``step_into`` its record (``step()`` adds a ControlOutput record of copies).
        """
        c, est = self.controller, self.controller.model
        qs, dqs, refs, k = self.q, self.dq, self.refs, len(self.q)
        out = np.empty(iters, dtype=np.int64)
        rec = np.empty(c.record_size)
        clock = time.perf_counter_ns
        for i in range(start, start + iters):
            j = i % k
            if j == 0:  # replay from the start (not timed)
                c.reset(est.state(qs[0], dqs[0]))
            q, dq = qs[j], dqs[j]
            ref, R, w_e = refs[j]
            t0 = clock()
            c.step_into(rec, est.state(q, dq, copy=False), ref, R, w_e)
            out[i - start] = clock() - t0
        return out

    def floor(self, iters: int, start: int = 0) -> dict:
        """ns per loop of the bare Pinocchio calls of one control step and one RK4 step."""
        model, fid = self.robot.model, self.robot.tool_id
        d_est, d_plant = model.createData(), model.createData()
        qs, dqs, taus, k = self.q, self.dq, self.tau, len(self.q)
        clock = time.perf_counter_ns
        ctrl = np.empty(iters, dtype=np.int64)
        rk4 = np.empty(iters, dtype=np.int64)
        both = np.empty(iters, dtype=np.int64)
        for i in range(start, start + iters):
            q, dq, tau = qs[i % k], dqs[i % k], taus[i % k]
            t0 = clock()
            pin.computeAllTerms(model, d_est, q, dq)
            pin.updateFramePlacement(model, d_est, fid)
            pin.getFrameJacobian(model, d_est, fid, LWA)
            pin.getFrameClassicalAcceleration(model, d_est, fid, LWA)
            t1 = clock()
            for _ in range(4):  # k1 (the sensor's instant) .. k4
                pin.computeFrameJacobian(model, d_plant, q, fid, LWA)
                pin.aba(model, d_plant, q, dq, tau)
            t2 = clock()
            ctrl[i - start], rk4[i - start], both[i - start] = t1 - t0, t2 - t1, t2 - t0
        return {"control": ctrl, "rk4": rk4, "step": both}

    def interleaved(self, reps: int, block: int) -> tuple[np.ndarray, dict, np.ndarray]:
        """Controller steps and floor calls in alternating blocks of the same states.

        Returns:
            (all step ns, all floor ns by part, the per-block ratio of median step
            to median controller floor).
        """
        steps, floors, ratios = [], {"control": [], "rk4": [], "step": []}, []
        for r in range(reps):
            s = self.controller_step(block, r * block)
            f = self.floor(block, r * block)
            steps.append(s)
            for key, v in f.items():
                floors[key].append(v)
            ratios.append(np.median(s) / np.median(f["control"]))
        return (np.concatenate(steps), {k: np.concatenate(v) for k, v in floors.items()},
                np.array(ratios))


def loop_floor(robot, log) -> float:
    """s for the floor of every control period of a logged run (Bench.floor's calls)."""
    model, fid = robot.model, robot.tool_id
    d_est, d_plant = model.createData(), model.createData()
    t0 = time.perf_counter()
    for q, dq, tau in zip(log.q, log.dq, log.tau):
        pin.computeAllTerms(model, d_est, q, dq)
        pin.updateFramePlacement(model, d_est, fid)
        pin.getFrameJacobian(model, d_est, fid, LWA)
        pin.getFrameClassicalAcceleration(model, d_est, fid, LWA)
        for _ in range(4):
            pin.computeFrameJacobian(model, d_plant, q, fid, LWA)
            pin.aba(model, d_plant, q, dq, tau)
    return time.perf_counter() - t0


def paper_bench(duration: float | None) -> Bench:
    """The paper's 2-DOF arm, task and with-NN controller (configs/paper.yaml: the
    network trained off-line on the uncompensated run, then learning on line)."""
    sc, nn = _paper_with_nn(duration)
    return Bench("paper_2dof", sc.plant, sc.controller(nn), sc.reference, sc.q0)


def _paper_with_nn(duration: float | None):
    """(scenario, compensator) of configs/paper.yaml's with_nn case, its network
    trained off-line as hic-run does."""
    data = yaml.safe_load(PAPER.read_text())
    if duration is not None:
        data["simulation"]["duration"] = duration
    cc = parse_config(data, PAPER.parent).cases["with_nn"]
    sc = build_case(cc)
    nn, _, _ = make_compensator(cc.compensator, sc.task.m,
                                lambda: sc.run(NoCompensator(sc.task.m)), cc.seed)
    return sc, nn


def panda_bench(rng: np.random.Generator, duration: float) -> Bench:
    """The 7-DOF Panda pressing 5 N down on a table while sliding 5 cm along it:
    force on task z, impedance on the other five axes (m = 6 < n = 7, so the
    null-space posture term is active); the controller's model 20 % off."""
    urdf = (example_robot_data_dir() / "example-robot-data" / "robots" / "panda_description"
            / "urdf" / "panda.urdf")
    robot = load_urdf(urdf, "panda_hand_tcp",
                      locked_joints=["panda_finger_joint1", "panda_finger_joint2"])
    est = robot.perturbed(1.2, 1.2, 1.2)
    q0 = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    T0 = robot.tool_pose(q0)
    table = MillsLockhorstWall(T0.translation.copy(), np.array([0.0, 0.0, 1.0]),
                               1.0e4, 1.0e4, 100.0)
    task = TaskSpace(frame_from_normal(table.normal, [1.0, 0.0, 0.0]), table.point,
                     ("z",), ("x", "y", "rx", "ry", "rz"))
    Md = np.array([2.0, 2.0, 2.0, 0.2, 0.2, 0.2])
    Kd = np.array([0.0, 400.0, 400.0, 40.0, 40.0, 40.0])
    Bd = np.where(Kd > 0, 2.0 * np.sqrt(Md * Kd), 40.0)
    gains = ImpedanceGains(Md, Bd, Kd)
    nn = NeuralCompensator(NetworkWeights.random(task.m, 10, rng), 0.08, 0.8)
    ns = NullspaceGains(q0.copy(), np.full(7, 10.0), np.full(7, 2.0))
    ctrl = HybridImpedanceController(est, task, gains, nn, 0.001, nullspace=ns)
    t = np.arange(int(round(duration / 0.001))) * 0.001
    p, R, v, a = pose_trajectory(t, T0.translation, T0.translation + [0.05, 0.0, 0.0],
                                 T0.rotation, T0.rotation, duration)
    f_d = np.zeros((len(t), task.m))
    f_d[:, 0] = ramp(t, [0.0], [5.0], duration)[:, 0]
    plant = PinocchioPlant(robot, Friction(np.full(7, 0.5), np.full(7, 0.2)), table)
    return Bench("panda", plant, ctrl, SampledReference(t, p, R, v, a, f_d), q0)


# --- the plants -------------------------------------------------------------------


def plant_periods(duration: float | None, repeats: int) -> dict:
    """µs per control period (sense + advance) of each plant, replaying the
    torques of the uncompensated MuJoCo run of configs/paper_mujoco.yaml from
    the same start (each plant follows its own, nearly equal, trajectory)."""
    from hybrid_impedance.plants import MujocoOptions, make_plant
    from hybrid_impedance.plants.environments import MillsLockhorstWall

    data = yaml.safe_load(PAPER_MUJOCO.read_text())
    if duration is not None:
        data["simulation"]["duration"] = duration
    cc = parse_config(data, PAPER_MUJOCO.parent).cases["without_nn"]
    sc = build_case(cc)
    log = sc.run(NoCompensator(sc.task.m))
    taus, dt = log.tau, sc.dt
    wall = sc.environment
    ml = MillsLockhorstWall(wall.point, wall.normal, 1e4, 1e4, 100.0)
    plants = {
        "pinocchio_rk4_kelvin_voigt": make_plant("pinocchio", sc.robot, sc.plant.friction,
                                                 wall, dt),
        "pinocchio_rk4_mills_lockhorst": make_plant("pinocchio", sc.robot,
                                                    sc.plant.friction, ml, dt),
    }
    for integ in ("rk4", "implicitfast"):
        plants[f"mujoco_{integ}_4x0.25ms"] = make_plant(
            "mujoco", sc.robot, sc.plant.friction, wall, dt,
            mujoco=MujocoOptions(timestep=2.5e-4, integrator=integ))
    clock = time.perf_counter_ns
    out = {}
    for name, plant in plants.items():
        best = None
        for _ in range(repeats):
            plant.reset(sc.q0, np.zeros(sc.robot.n))
            ns = np.empty(len(taus), dtype=np.int64)
            touch = np.zeros(len(taus), dtype=bool)
            for k, tau in enumerate(taus):
                t0 = clock()
                meas = plant.sense()
                plant.advance(tau, dt)
                ns[k] = clock() - t0
                touch[k] = meas.f_contact > 0
            best = ns if best is None else np.minimum(best, ns)
        out[name] = {"contact": float(np.median(best[touch]) / 1e3) if touch.any()
                     else float("nan"), "all": float(np.median(best) / 1e3),
                     "contact_fraction": float(touch.mean())}
    return out


# --- the paper's experiment ----------------------------------------------------


def paper_cases(duration: float | None, repeats: int) -> dict:
    """Wall times of each case of configs/paper.yaml: set-up apart, the closed loop
    (simulate with logging) as the best of `repeats` runs, each followed by the
    floor of its own control periods (the ratio per run, then the median)."""
    data = yaml.safe_load(PAPER.read_text())
    if duration is not None:
        data["simulation"]["duration"] = duration
    cfg = parse_config(data, PAPER.parent)
    out = {}
    for name, cc in cfg.cases.items():
        t0 = time.perf_counter()
        sc = build_case(cc)
        t1 = time.perf_counter()
        # the network's training data is an uncompensated run (the without_nn case's,
        # which hic-run shares): timed apart from the set-up, which is the fit itself
        training = sc.run(NoCompensator(sc.task.m))
        tb = time.perf_counter()
        comp, _, _ = make_compensator(cc.compensator, sc.task.m, lambda t=training: t, cc.seed)
        t2 = time.perf_counter()
        res = sc.run(comp)  # warm-up (kernels loaded)
        runs, cpu, floors, ratios = [], [], [], []
        for _ in range(repeats):  # the run and its floor, interleaved
            ta, ca = time.perf_counter(), time.process_time()
            res = sc.run(comp)
            runs.append(time.perf_counter() - ta)
            cpu.append(time.process_time() - ca)
            floors.append(loop_floor(sc.plant.robot, res))
            ratios.append(runs[-1] / floors[-1])
        sim_s = len(res.t) * sc.dt
        best = min(runs)
        out[name] = {"simulated_s": sim_s, "steps": len(res.t), "build_s": t1 - t0,
                     "prepare_s": t2 - tb, "training_run_s": tb - t1, "run_s": best, "runs_s": runs,
                     "cpu_share": cpu[runs.index(best)] / best,
                     "realtime_factor": sim_s / best, "step_us": best / len(res.t) * 1e6,
                     "floor_us": float(np.median(floors)) / len(res.t) * 1e6,
                     "floor_ratio": float(np.median(ratios)),
                     "floor_ratio_range": [float(min(ratios)), float(max(ratios))],
                     "completed": bool(res.completed)}
    return out


def profile_with_nn(path: Path, duration: float | None, top: int = 15) -> list[dict]:
    """Profile one with-NN closed-loop run (pyinstrument); the functions with the
    most own time, written to path as text."""
    from pyinstrument import Profiler

    sc, comp = _paper_with_nn(duration)
    # This machine's clock is slow to read (~0.2 ms): a timing thread keeps the overhead low.
    prof = Profiler(interval=0.001, use_timing_thread=True)
    prof.start()
    sc.run(comp)
    session = prof.stop()
    own: dict[tuple, float] = {}
    root = session.root_frame()

    def walk(frame):
        if frame.is_synthetic:  # '[self]' and the like: already in total_self_time
            return
        key = (frame.function, Path(frame.file_path or "?").name, frame.line_no)
        own[key] = own.get(key, 0.0) + frame.total_self_time
        for ch in frame.children:
            walk(ch)

    walk(root)
    total = root.time
    rows = sorted(own.items(), key=lambda kv: -kv[1])[:top]
    table = [{"function": f, "file": file, "line": line, "own_s": t, "share": t / total}
             for (f, file, line), t in rows]
    lines = [f"with_nn closed loop, {total:.3f} s profiled (pyinstrument, own time per function)",
             f"{'share':>7} {'own s':>8}  function (file:line)"]
    lines += [f"{r['share'] * 100:6.1f}% {r['own_s']:8.3f}  {r['function']} "
              f"({r['file']}:{r['line']})" for r in table]
    lines += ["", prof.output_text(unicode=False, color=False, show_all=False)]
    path.write_text("\n".join(lines) + "\n")
    return table


def cold_start(quick: bool) -> dict:
    """s for ``hic-run configs/paper.yaml`` as a fresh process: empty numba cache, warm cache.

    The empty cache is a fresh NUMBA_CACHE_DIR (so the kernels compile); the
    warm runs reuse it. With the figures and with ``--no-figures``.
    """
    import subprocess
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "numba"), PYTHONPATH=str(ROOT))
        cfg = PAPER
        if quick:
            data = yaml.safe_load(PAPER.read_text())
            data["simulation"]["duration"] = 0.2
            cfg = Path(tmp) / "paper.yaml"
            cfg.write_text(yaml.safe_dump(data).replace("../urdf", str(ROOT / "urdf")))
        runs = (("empty_cache", []), ("warm_cache", []), ("warm_cache_no_figures",
                                                          ["--no-figures"]))
        for name, extra in runs:
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "hybrid_impedance.cli.run", str(cfg),
                                   "--out", str(Path(tmp) / name), *extra], env=env,
                                  capture_output=True, text=True, cwd=tmp)
            out[name] = time.perf_counter() - t0
            if proc.returncode != 0:
                raise RuntimeError(f"hic-run failed in the cold-start benchmark: {proc.stderr}")
    return out


# --- main ---------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench.py", description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the figures to this JSON file")
    ap.add_argument("--quick", action="store_true", help="a few iterations (smoke test)")
    ap.add_argument("--profile", type=Path, help="profile a with-NN run into this text file")
    ap.add_argument("--parts", default=",".join(PARTS),
                    help=f"comma-separated parts to run, of {', '.join(PARTS)} (default: all)")
    args = ap.parse_args(argv)
    parts = {p.strip() for p in args.parts.split(",") if p.strip()}
    if not parts or parts - set(PARTS):
        ap.error(f"--parts: {args.parts!r}: choose among {', '.join(PARTS)}")

    iters = 300 if args.quick else 20000
    duration = 0.2 if args.quick else None
    repeats = 1 if args.quick else 3
    rng = np.random.default_rng(0)
    load0 = os.getloadavg()

    benches = [paper_bench(duration), panda_bench(rng, 0.3 if args.quick else 1.0)] \
        if "controller" in parts else []
    step, floor, ctrl_ratio = {}, {}, {}
    gc.collect()
    reps, block = (3, 100) if args.quick else (10, iters // 10)
    for b in benches:
        b.controller_step(min(iters, 500))  # warm up
        ta, ca = time.perf_counter(), time.process_time()
        s_ns, f_ns, ratios = b.interleaved(reps, block)
        step[b.name] = percentiles(s_ns)
        step[b.name]["cpu_share"] = (time.process_time() - ca) / (time.perf_counter() - ta)
        floor[b.name] = {k: percentiles(v) for k, v in f_ns.items()}
        ctrl_ratio[b.name] = ratios
    cases = paper_cases(duration, repeats) if "paper" in parts else {}
    plants = plant_periods(duration, repeats) if "plants" in parts else {}
    starts = cold_start(args.quick) if "cold" in parts else {}
    load1 = os.getloadavg()

    print(f"hybrid-impedance benchmark ({'quick, not a measurement' if args.quick else 'full'})"
          f"; python {platform.python_version()}, pinocchio {pin.__version__}, numpy "
          f"{np.__version__}, {os.cpu_count()} cores, load average {load0[0]:.2f} -> "
          f"{load1[0]:.2f}\n")
    print("controller step: model terms + outer law + inverse dynamics + NN forward and "
          "update, µs")
    print(f"{'arm':<12}{'n':>3}{'m':>3}{'median':>9}{'p99':>9}{'floor':>9}{'ratio':>8}"
          f"{'range':>13}{'target':>8}  met{'cpu/wall':>10}")
    for b in benches:
        tgt = TARGETS["controller_floor_ratio"][b.name]  # type: ignore[index]
        s, fl, r = step[b.name], floor[b.name]["control"]["median"], ctrl_ratio[b.name]
        med = float(np.median(r))
        print(f"{b.name:<12}{b.robot.n:>3}{b.controller.task.m:>3}{s['median']:>9.1f}"
              f"{s['p99']:>9.1f}{fl:>9.1f}{med:>8.2f}{f'{r.min():.2f}–{r.max():.2f}':>13}"
              f"{'≤' + str(tgt):>8}  {'yes' if med <= tgt else 'no ':<3}"
              f"{s['cpu_share']:>10.2f}")
    print("  floor: computeAllTerms + updateFramePlacement + getFrameJacobian + "
          "getFrameClassicalAcceleration only; ratio: median of the per-block ratios of "
          "interleaved blocks (range beside)\n")

    print("the floor of one control period: those calls + 4 × (computeFrameJacobian + aba), µs")
    print(f"{'arm':<12}{'control':>9}{'rk4':>9}{'step':>9}")
    for b in benches:
        f = floor[b.name]
        print(f"{b.name:<12}{f['control']['median']:>9.1f}{f['rk4']['median']:>9.1f}"
              f"{f['step']['median']:>9.1f}")
    print()
    sim = next(iter(cases.values()))["simulated_s"] if cases else 0.0
    print(f"paper experiment (configs/paper.yaml, {sim:g} s simulated, best of {repeats}; "
          "closed loop with logging, no figures)")
    print(f"{'case':<12}{'loop s':>8}{'cpu/wall':>9}{'realtime':>10}{'step µs':>9}"
          f"{'floor µs':>9}{'ratio':>7}{'range':>12}{'set-up s':>10}  targets (with NN: "
          f"ratio ≤{TARGETS['floor_ratio_with_nn']}, set-up ≤{TARGETS['setup_with_nn_s']} s)")
    for name, c in cases.items():
        lo, hi = c["floor_ratio_range"]
        setup = c["build_s"] + c["prepare_s"]
        met = "" if name != "with_nn" else (
            f"ratio {'met' if c['floor_ratio'] <= TARGETS['floor_ratio_with_nn'] else 'not met'}"
            f", set-up {'met' if setup <= TARGETS['setup_with_nn_s'] else 'not met'}")
        print(f"{name:<12}{c['run_s']:>8.3f}{c['cpu_share']:>9.2f}"
              f"{c['realtime_factor']:>9.1f}×{c['step_us']:>9.1f}"
              f"{c['floor_us']:>9.1f}{c['floor_ratio']:>7.2f}{f'{lo:.2f}–{hi:.2f}':>12}"
              f"{setup:>10.3f}  {met}")
    print("  ratio: each run over the floor of its own periods timed right after it; the "
          "median of the runs (range beside)\n  set-up: scenario (IK, references) and, for "
          "with_nn, the off-line fit (20 epochs over the uncompensated run, which is timed "
          "apart: it is the without_nn case itself)\n  cpu/wall: "
          "CPU time of this process over wall time; well below 1 means other processes "
          "took the cores")
    print("\nhic-run configs/paper.yaml as a fresh process, s"
          f"{' (0.2 s simulated: --quick)' if args.quick else ''}")
    for name, v in starts.items():
        tgt = {"warm_cache": TARGETS["hic_run_warm_s"],
               "warm_cache_no_figures": TARGETS["hic_run_warm_no_figures_s"]}.get(name)
        print(f"  {name:<24}{v:>8.2f}" + (f"   target ≤{tgt} s: "
                                          f"{'met' if v <= tgt else 'not met'}" if tgt else
                                          "   (compiles the kernels)"))

    print("\nplants: one control period (sense + advance) on configs/paper_mujoco.yaml's task, "
          "replaying one run's torques; median µs")
    print(f"{'plant':<32}{'in contact':>11}{'all':>9}")
    for name, p in plants.items():
        print(f"{name:<32}{p['contact']:>11.1f}{p['all']:>9.1f}")

    if args.profile:
        top = profile_with_nn(args.profile, duration)
        print(f"\nprofile of a with_nn run written to {args.profile}; top 5 by own time:")
        for r in top[:5]:
            print(f"  {r['share'] * 100:5.1f}%  {r['function']} ({r['file']}:{r['line']})")

    if args.json:
        out = {
            "paper_realtime_factor": {n: c["realtime_factor"] for n, c in cases.items()},
            "controller_step_us": {n: {"median": s["median"], "p99": s["p99"]}
                                   for n, s in step.items()},
            "floor_ratio": {n: c["floor_ratio"] for n, c in cases.items()},
            "floor_ratio_range": {n: c["floor_ratio_range"] for n, c in cases.items()},
            "setup_s": {n: c["build_s"] + c["prepare_s"] for n, c in cases.items()},
            "cold_start_s": starts,
            "controller_floor_ratio_range": {n: [float(r.min()), float(r.max())]
                                             for n, r in ctrl_ratio.items()},
            "full_step_us": {n: c["step_us"] for n, c in cases.items()},
            "floor_us": {n: {k: v["median"] for k, v in f.items()} for n, f in floor.items()},
            "controller_step_cpu_share": {n: s["cpu_share"] for n, s in step.items()},
            "controller_floor_ratio": {n: float(np.median(r)) for n, r in ctrl_ratio.items()},
            "paper_cases": cases,
            "plant_period_us": plants,
            "targets": TARGETS,
            "quick": args.quick,
            "machine": {"python": platform.python_version(), "pinocchio": pin.__version__,
                        "numpy": np.__version__, "cores": os.cpu_count(),
                        "loadavg_before": load0, "loadavg_after": load1},
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
