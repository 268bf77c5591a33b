"""The FR3 on a simulator that is not ideal: gravity models, sensor noise, friction, free space.

Part 1 (no robot, deterministic): franky-sim's own gravity model (what it
adds to every command) and the nominal model of configs/fr3_wall.yaml (what
the plant and the wrench observer use) against the physics MuJoCo simulates
(``fr3.xml``), per joint over 500 random postures within the FR3's limits;
and the STATIC part of the wrench observer's free-space bias: the force the
nominal model's gravity error makes it report at the tool, tared at the
start posture, along configs/fr3_wall.yaml's slide and along a 0.15 m lift
(IK continuation of the references).

Part 2 (``--robot``): franky-sim with the table
(``python -m hybrid_impedance.cli.franka_sim``) under each ``--conditions``
(``ideal``; ``sensor``: ``--sensor fr3``; ``sensor+gain50``: the same
with the plant's ``observer_gain`` 50 instead of the config's 200;
``sensor+friction``: ``--sensor fr3 --friction 0.5``), and
configs/fr3_wall.yaml's cases through pylibfranka: the observer's normal
force against the simulator's true one (RMS and mean, from 0.2 s after first
contact) and SSE(f_e) of each case, and of two more observer-based
compensators (``disturbance_observer``, ``time_delay``, default gains). Then, with the
table out of reach, the free-space bias as measured: a pure-impedance copy of
the case (no force axis) slides along the same path and along the lift, and
the observer's tool force (norm, and its component along the table normal)
is what it reports with no contact at all.

    PYTHONPATH=. python benchmarks/fr3_nonideal.py [--robot] [--conditions ideal sensor]

Prints a JSON summary (forces in N, torques in N·m) with the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hybrid_impedance.control.ik import solve_ik  # noqa: E402
from hybrid_impedance.errors import SimulationFault  # noqa: E402
from hybrid_impedance.experiment.build import build_case, load_robot  # noqa: E402
from hybrid_impedance.experiment.franka import load_case, run_case  # noqa: E402
from hybrid_impedance.plants.franka_options import FR3_Q_MAX, FR3_Q_MIN  # noqa: E402
from hybrid_impedance.plants.franka_sim import gravity_models, true_force  # noqa: E402
from hybrid_impedance.robot.momentum import MomentumObserver  # noqa: E402
from hybrid_impedance.schema import PlantChoice  # noqa: E402

CONFIG = ROOT / "configs" / "fr3_wall.yaml"
TABLE = (0.5, 0.0, 0.44)           # under fr3_wall.yaml's wall (tests/test_franka.py)
FAR = (0.5, 0.0, 0.05)             # a table the free-space slides never reach
#: name: (franky-sim's options, the plant's option overrides)
CONDITIONS: dict[str, tuple[list[str], dict]] = {
    "ideal": ([], {}),
    "sensor": (["--sensor", "fr3"], {}),
    # docs/robots.md's first-run checklist lowers the observer's gain on a real arm
    "sensor+gain50": (["--sensor", "fr3"], {"observer_gain": 50.0}),
    "sensor+friction": (["--sensor", "fr3", "--friction", "0.5"], {}),
}
LIFT = np.array([0.1, 0.0, 0.15])  # m: the second free-space path, start + LIFT


#: cases beyond configs/fr3_wall.yaml's three: the other observer-based compensators, with
#: their default gains (docs/compensators.md)
EXTRA_CASES = {"disturbance_observer": {"compensator": {"type": "disturbance_observer"}},
               "time_delay": {"compensator": {"type": "time_delay"}}}


def _variant(path: Path, *, free: bool, end_offset=None, extra: bool = False) -> Path:
    """configs/fr3_wall.yaml, optionally pure impedance (free space), another end pose, or
    with :data:`EXTRA_CASES`."""
    cfg = yaml.safe_load(CONFIG.read_text())
    if extra:
        cfg["cases"].update(EXTRA_CASES)
    task = cfg["task"]
    cfg["robot"]["urdf"] = "franky-sim://fr3.urdf"
    if free:
        # every axis by impedance, each with the gain it has in the case (z: the force
        # axis, gets the translational ones, which are equal on x, y)
        axes = task["force_axes"] + task["impedance_axes"]
        md = dict(zip(axes, task["Md"], strict=True))
        kd = dict(zip(axes, task["Kd"], strict=True))
        md["z"], kd["z"] = md["x"], kd["x"]
        order = ["x", "y", "z", "rx", "ry", "rz"]
        task["force_axes"], task["impedance_axes"] = [], order
        task["Md"], task["Kd"] = [md[a] for a in order], [kd[a] for a in order]
        cfg["cases"] = {"without_nn": {}}
    if end_offset is not None:
        start = np.array(task["start"]["position"])
        task["motion"]["end"]["position"] = (start + end_offset).tolist()
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    return path


def _path_postures(cfg_path: Path, every: int = 50) -> tuple[np.ndarray, np.ndarray]:
    """(t (K,), q (K, 7)) along the case's reference by IK continuation from its start."""
    case = load_case(cfg_path, "without_nn")[0].model_copy(update={"plant": PlantChoice()})
    sc = build_case(case)
    ref = sc.reference
    q, out, ts = sc.q0, [], []
    for k in range(0, len(ref.p), every):
        q = solve_ik(sc.robot, sc.task, ref.p[k], ref.R[k], q)
        out.append(sc.robot.angles(q))
        ts.append(k * case.simulation.control_period)
    return np.array(ts), np.array(out)


def static_part() -> dict:
    """Part 1: the three gravity models and the observer's static free-space bias."""
    rng = np.random.default_rng(0)
    lo, hi = np.array(FR3_Q_MIN), np.array(FR3_Q_MAX)
    q_rand = lo + (hi - lo) * (0.1 + 0.8 * rng.random((500, 7)))
    case = load_case(CONFIG, "without_nn")[0]
    robot = load_robot(case.robot)
    nominal = robot.model
    data = nominal.createData()
    import pinocchio as pin

    def g_nom(q):
        return np.array([pin.computeGeneralizedGravity(nominal, data, robot.configuration(qk))
                         for qk in q])

    g = gravity_models(q_rand)
    out: dict = {"random_postures": len(q_rand)}
    for name, gk in (("franky_minus_mujoco", g.franky), ("nominal_minus_mujoco", g_nom(q_rand))):
        e = gk - g.mujoco
        out[name] = {"max_abs": np.abs(e).max(axis=0).round(4).tolist(),
                     "rms": np.sqrt((e ** 2).mean(axis=0)).round(4).tolist()}
    home = np.array([[0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785]])
    gh = gravity_models(home)
    out["home"] = {"franky": gh.franky[0].round(4).tolist(),
                   "mujoco": gh.mujoco[0].round(4).tolist(),
                   "nominal": g_nom(home)[0].round(4).tolist()}
    obs = MomentumObserver(robot, 1.0, 1e-3)
    normal = np.array(case.wall.normal)
    with tempfile.TemporaryDirectory() as tmp:
        for label, off in (("slide", None), ("lift", LIFT)):
            path = _variant(Path(tmp) / f"{label}.yaml", free=False, end_offset=off)
            t, qs = _path_postures(path)
            gm = gravity_models(qs).mujoco
            # at rest the observer's residual is r = g_nominal - tau_J = g_nominal - g_mujoco;
            # tared at the start (r_0), the plant reports w = -(J^T)^+ (r - r_0)
            r = g_nom(qs) - gm
            w = np.array([-obs.wrench_on_tool(robot.tool_jacobian(robot.configuration(qk)),
                                              rk - r[0]) for qk, rk in zip(qs, r, strict=True)])
            out[f"static_bias_{label}"] = {
                "max_force_norm": float(np.linalg.norm(w[:, :3], axis=1).max()),
                "max_abs_normal": float(np.abs(w[:, :3] @ -normal).max()),
                "end_force": w[-1, :3].round(4).tolist(), "samples": len(t)}
    return out


class Server:
    """franky-sim with a surface in a subprocess, on the last core (as tests/test_franka.py)."""

    def __init__(self, point, extra: list[str], log: Path):
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.log = log
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "hybrid_impedance.cli.franka_sim", "--point",
             *map(str, point), "--normal", "0", "0", "1", "--log", str(log), *extra],
            stdout=subprocess.PIPE, text=True, env=env, cwd=ROOT)
        cores = sorted(os.sched_getaffinity(0))
        if len(cores) > 1:
            os.sched_setaffinity(self.proc.pid, {cores[-1]})
        line = self.proc.stdout.readline() if self.proc.stdout is not None else ""
        if not line.startswith("ready"):
            self.proc.kill()
            raise RuntimeError("franky-sim did not start")
        # franky-sim binds the first free loopback address: another simulator on this
        # machine may hold 127.0.0.1, so the client connects to the one printed
        self.host = line.split()[1]

    def stop(self) -> dict:
        """SIGTERM (the log is written), then the log."""
        self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(60)
        return dict(np.load(self.log))


def _observer_error(rec: dict, log: dict, f_d: np.ndarray) -> dict:
    """The observer's normal force against the simulator's, and SSE(f_e) on the true force.

    ``f_d`` (K,) the run's desired normal force, N: the loop's SSE(f_e) is on
    the force the controller measured (the observer's); ``sse_fe_true`` is
    Σ (f_true − f_d)² over the same samples, the error the table really saw.
    """
    f_true = true_force(rec, log)
    touching = np.flatnonzero(f_true > 0)
    if not len(touching):
        return {"contact": False}
    after = slice(touching[0] + 200, None)
    e = rec["f_n"][after] - f_true[after]
    e = e[np.isfinite(e)]
    k = min(len(f_true), len(f_d))
    err_true = f_true[:k] - f_d[:k]
    return {"rms": float(np.sqrt(np.mean(e ** 2))), "bias": float(np.mean(e)),
            "true_mean": float(np.nanmean(f_true[after])),
            "sse_fe_true": float(np.nansum(err_true ** 2))}


def robot_part(conditions: list[str], tmp: Path) -> dict:
    """Part 2: the cases under each condition, then the free-space slides."""
    out: dict = {}
    cores = os.sched_getaffinity(0)
    if len(cores) > 1:
        os.sched_setaffinity(0, set(sorted(cores)[:-1]))
    try:
        for cond in conditions:
            extra, overrides = CONDITIONS[cond]
            srv = Server(TABLE, extra, tmp / f"{cond}.npz")
            recs, res = {}, {}
            base = None
            path = _variant(tmp / "cases.yaml", free=False, extra=True)
            try:
                for name in ("without_nn", "with_nn", "momentum_observer", *EXTRA_CASES):
                    case, options = load_case(path, name, {**overrides, "host": srv.host})
                    try:
                        run, plant = run_case(case, options, baseline=base)
                    except SimulationFault as e:  # an outcome: counted, never dropped
                        res[name] = {"completed": False, "fault": e.kind,
                                     "fault_time": float(e.time)}
                        continue
                    base = base if base is not None else run.result
                    recs[name] = (plant.record(), np.asarray(run.result.f_d)[:, 0])
                    res[name] = {"completed": bool(run.result.completed),
                                 "sse_fe": float(run.metrics["sse_fe"]),
                                 "sse_pos": float(run.metrics["sse_pos"])}
            finally:
                log = srv.stop()
            for name, (rec, f_d) in recs.items():
                res[name]["observer"] = _observer_error(rec, log, f_d)
            out[cond] = res
        for cond in ("ideal", "sensor"):
            srv = Server(FAR, CONDITIONS[cond][0], tmp / f"free_{cond}.npz")
            res = {}
            try:
                for label, off in (("slide", None), ("lift", LIFT)):
                    path = _variant(tmp / f"free_{label}.yaml", free=True, end_offset=off)
                    case, options = load_case(path, "without_nn", {"host": srv.host})
                    run, plant = run_case(case, options)
                    rec = plant.record()
                    w = rec["wrench"]
                    fn = w[:, :3] @ -np.array(case.wall.normal)
                    late = slice(len(fn) // 2, None)
                    res[label] = {"completed": bool(run.result.completed),
                                  "max_force_norm": float(np.linalg.norm(w[:, :3], axis=1).max()),
                                  "max_abs_normal": float(np.abs(fn).max()),
                                  "mean_normal_second_half": float(fn[late].mean()),
                                  "end_force": w[-1, :3].round(4).tolist()}
            finally:
                log = srv.stop()
            res["true_contact_max"] = float(np.max(log["f_n"], initial=0.0))
            out[f"free_space_{cond}"] = res
    finally:
        os.sched_setaffinity(0, cores)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", action="store_true", help="also the runs on franky-sim")
    parser.add_argument("--conditions", nargs="+", choices=list(CONDITIONS),
                        default=list(CONDITIONS))
    args = parser.parse_args(argv)
    res: dict = {"load_before": os.getloadavg(), "static": static_part()}
    if args.robot:
        t = time.monotonic()
        with tempfile.TemporaryDirectory() as tmp:
            res["robot"] = robot_part(args.conditions, Path(tmp))
        res["robot_seconds"] = round(time.monotonic() - t, 1)
    res["load_after"] = os.getloadavg()
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
