"""Rerun what every measured table in docs/ shows and rewrite it in place.

    python docs/regenerate.py                 # rerun every table, rewrite the pages
    python docs/regenerate.py --only arms-ur5 beyond-sensing
    python docs/regenerate.py --list          # the tables: name, page, what runs
    python docs/regenerate.py --check         # recompute, exit 1 if a printed number moved
    python docs/regenerate.py --check --fast  # the subset CI runs (a few minutes at most)

Each generated table sits in its page between two HTML comments, invisible in
the rendered Markdown::

    <!-- regen:NAME -->
    ...the table (and, for some, the sentence that quotes its totals)...
    <!-- /regen -->

One generator per table; each runs the project's own commands or API (the
configs of ``configs/``, their sweep files, ``benchmarks/``) on the code of
this checkout and formats the numbers as the page prints them. ``--check``
compares the page with the recomputed text cell by cell and prints one line
per difference (page, table, row, column, the page's text and the new one);
a physics number must match to the digits printed. Timing tables (marked
``timing``) are measurement records of one machine on one date: a plain run
rewrites them, ``--check`` skips them.

Tables marked ``seeded`` report a distribution (median and range over seeds or
over perturbations of 1 part in 10^15 of the model error): their single runs
are sensitive to the last bit of the arithmetic, so a single run is not a
result. ``--fast`` leaves them out (a different CPU may round differently);
``--check`` without ``--fast`` covers them on the machine that wrote them.

Sweeps run on 2 local worker processes (``--workers``).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CONFIGS = ROOT / "configs"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# The public places only (the package's core modules are being restructured).
from hybrid_impedance.experiment import run_experiment  # noqa: E402
from hybrid_impedance.schema.config import load_config, parse_config  # noqa: E402
from hybrid_impedance.studies.sweep import parse_sweep, run_sweep, table, write_csv  # noqa: E402

WORKERS = 2
#: The "seeds" of a rounding sensitivity: estimate.mass_scale × (1 + k·10⁻¹⁵).
PERTURBATIONS = range(-3, 4)


# ----------------------------------------------------------------------------- formatting

_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _minus(s: str) -> str:
    return s.replace("-", "−")


def times10(x: float, sig: int) -> str:
    """``8.60 × 10⁻⁷``: ``sig`` significant digits, trailing zeros kept."""
    if x == 0 or not np.isfinite(x):
        return f"{x:g}"
    e = int(np.floor(np.log10(abs(x))))
    m = round(x / 10**e, sig - 1)
    if abs(m) >= 10:
        m, e = m / 10, e + 1
    return f"{m:.{sig - 1}f} × 10{str(e).translate(_SUP)}"


def hand(x: float, sig: int, lo: float = 1e-3, hi: float = 1e4) -> str:
    """Plain ``.{sig}g`` between ``lo`` and ``hi``, else :func:`times10`."""
    if lo <= abs(x) < hi:
        plain = f"{x:.{sig}g}"
        return plain if "e" not in plain else f"{x:.0f}"
    return times10(x, sig)


def short_e(x: float, sig: int) -> str:
    """``.{sig}g`` with a short exponent: ``8.411e-7``, ``2.526e4``."""
    s = f"{x:.{sig}g}"
    if "e" in s:
        m, e = s.split("e")
        s = f"{m}e{int(e)}"
    return s


def pow10(x: float) -> str:
    """10³ for 1000 (the wall stiffnesses of the stability map)."""
    e = int(round(np.log10(x)))
    return f"10{str(e).translate(_SUP)}" if np.isclose(x, 10**e) else f"{x:g}"


def rng(values: list[float], fmt: Callable[[float], str]) -> str:
    """``median (min–max)``."""
    return f"{fmt(statistics.median(values))} ({fmt(min(values))}–{fmt(max(values))})"


# ----------------------------------------------------------------------------- running

_CACHE: dict = {}


def experiment(config: str | Path, cases: tuple | None = None, **overrides) -> dict:
    """``hic-run CONFIG`` in this process: {case: CaseRun} (cached).

    ``config``: a name in configs/ or a path; ``overrides``: dotted config keys
    (``simulation.integrator="imex"``); ``cases``: a subset of the cases.
    """
    path = Path(config) if str(config).endswith(".yaml") else CONFIGS / f"{config}.yaml"
    key = (str(path), cases, json.dumps(overrides, sort_keys=True))
    if key not in _CACHE:
        raw = yaml.safe_load(path.read_text())
        raw.pop("compare", None)
        for dotted, value in overrides.items():
            d = raw
            *head, last = dotted.split(".")
            for k in head:
                d = d.setdefault(k, {})
            d[last] = value
        cfg = parse_config(raw, path.parent, name=path.stem)
        _CACHE[key] = run_experiment(cfg, list(cases) if cases else None)
    return _CACHE[key]


def sweep_rows(data: dict, name: str, out: Path | None = None) -> list[dict]:
    """Run a sweep mapping (as a sweep file holds) with the library; its rows (cached)."""
    key = ("sweep", json.dumps(data, sort_keys=True, default=str))
    if key not in _CACHE:
        sweep = parse_sweep(data, CONFIGS, name=name)
        rows = run_sweep(sweep, workers=WORKERS, progress=False)
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            cols, table_rows = table(sweep, rows)
            write_csv(out / "results.csv", cols, table_rows)
        _CACHE[key] = rows
    return _CACHE[key]


def sweep_file(name: str) -> dict:
    """A sweep file of configs/ as its mapping."""
    return yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())


def perturbed(config: str, cases: tuple = ("without_nn", "with_nn")) -> dict:
    """The config at estimate.mass_scale × (1 + k·10⁻¹⁵), k in PERTURBATIONS.

    Returns {case: [sweep row per k]} (k = 0 is the config itself).
    """
    base = load_config(CONFIGS / f"{config}.yaml")
    scale = next(iter(base.cases.values())).estimate.mass_scale
    data = {"name": f"{config}_perturbed", "config": f"{config}.yaml", "cases": list(cases),
            "method": "grid",
            "parameters": [{"name": "k", "key": "estimate.mass_scale",
                            "values": [scale * (1 + k * 1e-15) for k in PERTURBATIONS]}]}
    rows = sweep_rows(data, data["name"])
    out: dict = {c: [] for c in cases}
    for r in rows:
        if r["status"] != "ok":
            raise RuntimeError(f"{config}: a perturbed run failed: {r.get('error')}")
        out[r["case"]].append(r)
    return out


def python(*args: str, cwd: Path = ROOT, ok: tuple = (0,)) -> subprocess.CompletedProcess:
    """A project command in a subprocess (this checkout first on the path).

    ``ok``: the exit codes that are not a failure (hic-sweep exits 3 when a
    point faulted, which the stability map's unstable points do by design).
    """
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    proc = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True)
    if proc.returncode not in ok:
        raise RuntimeError(f"{' '.join(args)} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return proc


# ----------------------------------------------------------------------------- generators


@dataclasses.dataclass(frozen=True)
class Table:
    """One generated table: its marker name, page, what it runs, and how it is checked."""

    name: str
    page: str
    what: str
    make: Callable[[], str]
    fast: bool = False
    timing: bool = False
    seeded: bool = False


TABLES: list[Table] = []


def generator(name: str, page: str, what: str, **flags) -> Callable:
    """Register the decorated function as the generator of table ``name`` of ``page``."""
    def wrap(fn: Callable[[], str]) -> Callable[[], str]:
        TABLES.append(Table(name, page, what, fn, **flags))
        return fn
    return wrap


def _t1(x: float) -> str:
    """Table 1's figures: 4 digits between 0.01 and 1000, else 3 digits × 10ⁿ."""
    return f"{x:.4g}" if 1e-2 <= x < 1e3 else times10(x, 3)


def _t1_paper(x: float) -> str:
    """The paper's figures as it prints them (the config's ``compare``)."""
    return f"{x:g}" if 1e-3 <= x < 1e3 else times10(x, 3)


@generator("reproduction-table1", "reproduction.md", "hic-run configs/paper.yaml", fast=True)
def reproduction_table1() -> str:
    """Table 1 of docs/reproduction.md and the ratios under it."""
    runs = experiment("paper")
    wo, w = runs["without_nn"].metrics, runs["with_nn"].metrics
    paper = load_config(CONFIGS / "paper.yaml").compare
    rows = [("SSE(y)", "sse_pos"), ("SSE(ẏ)", "sse_vel"), ("SSE(f_e)", "sse_fe")]
    lines = ["| SSE | without NN (this) | without NN (paper) | with NN (this) | with NN (paper) |",
             "|-----|------------------:|-------------------:|---------------:|----------------:|"]
    for label, key in rows:
        lines.append(f"| {label} | {_t1(wo[key])} | {_t1_paper(paper['without_nn'][key])} | "
                     f"{_t1(w[key])} | {_t1_paper(paper['with_nn'][key])} |")
    ratio = {k: wo[k] / w[k] for k in ("sse_pos", "sse_vel", "sse_fe")}
    lines += ["", f"Ratios without/with NN: SSE(y) {times10(ratio['sse_pos'], 2)}, SSE(ẏ) "
              f"{times10(ratio['sse_vel'], 2)}, SSE(f_e) {times10(ratio['sse_fe'], 2)} (paper: "
              "3.5 × 10⁵, 1.1 × 10³, 2.5 × 10²)."]
    return "\n".join(lines)


def _without(x: float) -> str:
    """The arms' without-NN figures: 4 digits below 10⁴, else 3 digits × 10ⁿ."""
    return f"{x:.4g}" if x < 1e4 else times10(x, 3)


def _with(x: float) -> str:
    """The arms' with-NN figures: 4 digits from 1, 3 from 0.01, else 3 digits × 10ⁿ."""
    return f"{x:.4g}" if x >= 1 else f"{x:.3g}" if x >= 0.01 else times10(x, 3)


@generator("arms-ur5", "arms.md", "hic-run configs/ur5_wall.yaml, and its 7 runs with "
           "mass_scale × (1 + k·10⁻¹⁵)", seeded=True)
def arms_ur5() -> str:
    """The UR5's SSE table: hic-run's run and the with-NN spread under k·10⁻¹⁵ (chaotic)."""
    runs = experiment("ur5_wall")
    wo, w = runs["without_nn"].metrics, runs["with_nn"].metrics
    spread = perturbed("ur5_wall")
    lines = ["| SSE | without NN | with NN | ratio | with NN, median (range) of 7 runs | "
             "ratio, median (range) |", "|-----|-----------:|--------:|------:|------:|------:|"]
    for label, key in (("SSE(pos) (x, y), m²", "sse_pos"), ("SSE(vel) (x, y), (m/s)²", "sse_vel"),
                       ("SSE(f_e), N²", "sse_fe"), ("SSE(rot) (rx, ry, rz), rad²", "sse_rot")):
        ws = [r[key] for r in spread["with_nn"]]
        ratios = [r0[key] / r1[key] for r0, r1 in zip(spread["without_nn"], spread["with_nn"])]
        lines.append(f"| {label} | {_without(wo[key])} | {_with(w[key])} | "
                     f"{times10(wo[key] / w[key], 2)} | {rng(ws, _with)} | "
                     f"{rng(ratios, lambda x: times10(x, 2))} |")
    wo_spread = max(abs(r[k] / wo[k] - 1) for r in spread["without_nn"]
                    for k in ("sse_pos", "sse_vel", "sse_fe", "sse_rot"))
    lines += ["", f"Largest force error {wo['max_abs_fe_error']:.3g} N without, "
              f"{w['max_abs_fe_error']:.2g} N with the network; largest position error "
              f"{wo['max_abs_pos_error'] * 1e3:.0f} mm without, "
              f"{w['max_abs_pos_error'] * 1e6:.0f} µm with (`hic-run`). Over the 7 runs the "
              f"without-NN figures move by at most {times10(wo_spread, 1)} (relative)."]
    return "\n".join(lines)


@generator("arms-panda", "arms.md", "hic-run configs/panda_wall.yaml", fast=True)
def arms_panda() -> str:
    """The Panda's SSE table (robust: 7 runs at k·10⁻¹⁵ agree to 12 digits)."""
    runs = experiment("panda_wall")
    wo, w = runs["without_nn"].metrics, runs["with_nn"].metrics
    lines = ["| SSE | without NN | with NN | ratio |", "|-----|-----------:|--------:|------:|"]
    for label, key in (("SSE(pos), m²", "sse_pos"), ("SSE(vel), (m/s)²", "sse_vel"),
                       ("SSE(f_e), N²", "sse_fe"), ("SSE(rot), rad²", "sse_rot")):
        lines.append(f"| {label} | {_without(wo[key])} | {_with(w[key])} | "
                     f"{times10(wo[key] / w[key], 2)} |")
    key = "max_nullspace_posture_error"
    lines.append(f"| max null-space posture error, rad | {wo[key]:.2g} | {w[key]:.2g} | |")
    return "\n".join(lines)


def _events(result) -> list:
    return [(e.kind, round(e.t, 4)) for e in result.events if e.kind.startswith("contact")]


def _mujoco_pair() -> tuple[dict, dict]:
    return experiment("paper_mujoco", **{"plant.engine": "pinocchio"}), experiment("paper_mujoco")


@generator("engines-crosscheck", "engines.md", "configs/paper_mujoco.yaml on both engines "
           "(benchmarks/engines_crosscheck.py)", fast=True)
def engines_crosscheck() -> str:
    """Both engines on configs/paper_mujoco.yaml: differences, events, SSEs."""
    ours, mj = _mujoco_pair()
    lines = ["| case | max \\|q_ours − q_MuJoCo\\| | max \\|f_ours − f_MuJoCo\\| | "
             "contact events |",
             "|---|---:|---:|---|"]
    for case, label in (("without_nn", "without NN"), ("with_nn", "with NN")):
        a, b = ours[case].result, mj[case].result
        same = _events(a) == _events(b)
        made = [t for k, t in _events(a) if k == "contact_made"]
        lines.append(f"| {label} | {short_e(np.abs(a.q - b.q).max(), 3)} rad | "
                     f"{short_e(np.abs(a.f_contact - b.f_contact).max(), 2)} N | "
                     f"{'identical' if same else 'DIFFERENT'} "
                     f"(contact made at {made[0]:.3f} s) |")
    lines += ["", "| SSE | without NN, ours | without NN, MuJoCo | with NN, ours | "
              "with NN, MuJoCo |",
              "|---|---:|---:|---:|---:|"]
    for key, label in (("sse_pos", "SSE(pos)"), ("sse_vel", "SSE(vel)"), ("sse_fe", "SSE(f_e)")):
        lines.append(f"| {label} | " + " | ".join(short_e(r[c].metrics[key], 4) for c in (
            "without_nn", "with_nn") for r in (ours, mj)) + " |")
    return "\n".join(lines)


@generator("engines-mujoco", "engines.md", "hic-run configs/paper_mujoco.yaml", fast=True)
def engines_mujoco() -> str:
    """hic-run configs/paper_mujoco.yaml on MuJoCo."""
    mj = experiment("paper_mujoco")
    keys = ("sse_pos", "sse_vel", "sse_fe")
    lines = ["| case | SSE(pos) | SSE(vel) | SSE(f_e) |", "|---|---:|---:|---:|"]
    for case, label in (("without_nn", "without NN"), ("with_nn", "with NN")):
        lines.append(f"| {label} | " + " | ".join(short_e(mj[case].metrics[k], 4) for k in keys)
                     + " |")
    lines.append("| ratio | " + " | ".join(short_e(mj["without_nn"].metrics[k]
                                                   / mj["with_nn"].metrics[k], 3) for k in keys)
                 + " |")
    return "\n".join(lines)


@generator("engines-friction", "engines.md", "configs/paper_mujoco.yaml and "
           "configs/paper_friction.yaml (μ = 0.3) on MuJoCo", fast=True)
def engines_friction() -> str:
    """MuJoCo without and with surface friction (μ = 0.3)."""
    mj, fr = experiment("paper_mujoco"), experiment("paper_friction")
    lines = ["| case | SSE(pos), μ = 0 | SSE(pos), μ = 0.3 | SSE(f_e), μ = 0 | SSE(f_e), μ = 0.3 | "
             "contact events, μ = 0.3 | share of the run in contact, μ = 0.3 |",
             "|---|---:|---:|---:|---:|---:|---:|"]
    for case, label in (("without_nn", "without NN"), ("with_nn", "with NN")):
        m0, m1, r1 = mj[case].metrics, fr[case].metrics, fr[case].result
        lines.append(f"| {label} | {short_e(m0['sse_pos'], 3)} | {short_e(m1['sse_pos'], 3)} | "
                     f"{short_e(m0['sse_fe'], 4)} | {short_e(m1['sse_fe'], 4)} | "
                     f"{len(_events(r1))} | {np.mean(r1.f_contact > 0):.3f} |")
    return "\n".join(lines)


@generator("sweeps-uncertainty", "sweeps.md", "hic-sweep configs/sweep_uncertainty.yaml",
           fast=True)
def sweeps_uncertainty() -> str:
    """The model-error sweep of docs/sweeps.md."""
    rows = sweep_rows(sweep_file("sweep_uncertainty"), "sweep_uncertainty")
    by: dict = {}
    for r in rows:
        by.setdefault(r["model_scale"], {})[r["case"]] = r
    lines = ["| model scale | SSE(pos) without NN, m² | with NN | SSE(f_e) without NN, N² | "
             "with NN |",
             "|---|---:|---:|---:|---:|"]
    for s, c in sorted(by.items()):
        lines.append(f"| {s:.1f} | {c['without_nn']['sse_pos']:.3g} | {c['with_nn']['sse_pos']:.3g}"
                     f" | {c['without_nn']['sse_fe']:.3g} | {c['with_nn']['sse_fe']:.3g} |")
    return "\n".join(lines)


def _span(values: list[str]) -> str:
    if len(values) == 1:
        return values[0]
    if len(values) == 2:
        return f"{values[0]}, {values[1]}"
    return f"{values[0]} … {values[-1]}"


def _margin(m: float) -> str:
    return _minus(f"{m:+.4f}" if abs(m) < 0.1 else f"{m:+#.3g}")


@generator("stability-map", "stability.md", "hic-sweep configs/sweep_stability.yaml, then "
           "python -m hybrid_impedance.cli.stability_map")
def stability_map() -> str:
    """The measured stability map, grouped per wall and model scale into runs of equal verdict."""
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "sweep_stability"
        python("-m", "hybrid_impedance.cli.sweep", str(CONFIGS / "sweep_stability.yaml"),
               "--out", str(folder), "--workers", str(WORKERS), "--no-progress", "--no-figure",
               ok=(0, 3))
        out = python("-m", "hybrid_impedance.cli.stability_map", str(folder),
                     "--out", str(Path(tmp) / "map.png")).stdout
    points, agree = [], []
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) == 7 and re.match(r"^[0-9.e+]+$", cells[0]):
            points.append((float(cells[0]), float(cells[1]), float(cells[2]), float(cells[3]),
                           float(cells[4]), cells[5].lower(), cells[6].lower()))
        m = re.match(r"(\w+): the prediction's sign agrees with the run at (\d+) of (\d+)", line)
        if m:
            agree.append((m.group(1), int(m.group(2)), int(m.group(3))))
    groups: list[list] = []
    for p in sorted(points, key=lambda p: (p[0], p[2], p[1])):
        g = groups[-1] if groups else None
        if g and g[0][0] == p[0] and g[0][2] == p[2] and g[0][5:] == p[5:]:
            g.append(p)
        else:
            groups.append([p])
    lines = ["| Ke N/m | B_d/B_crit | scale | κ | predicted margin | without NN | with NN |",
             "|---:|---:|---:|---:|---:|---|---|"]
    for g in groups:
        ordered = [p[4] for p in g] if len(g) == 2 else sorted((p[4] for p in g), key=abs)
        margins = list(dict.fromkeys(_margin(m) for m in ordered))
        lines.append(f"| {pow10(g[0][0])} | {_span([f'{p[1]:.2g}' for p in g])} | {g[0][2]:.1f} | "
                     f"{g[0][3]:.2f} | {_span(margins) if len(margins) > 1 else margins[0]} | "
                     f"{g[0][5]} | {g[0][6]} |")
    names = {"without_nn": "without the network", "with_nn": "with it"}
    lines += ["", "**Agreement: the sign of the predicted margin matches the run at "
              + " and ".join(f"{k} of {n} points {names.get(c, c)}" for c, k, n in agree)
              + ".**"]
    return "\n".join(lines)


# The arms of "Your own arm" (as tests/test_starter.py): example-robot-data path, tool, locked.
STARTERS = {
    "UR5 (`tool0`)": ("ur_description/urdf/ur5_robot.urdf", "tool0", []),
    "Panda (`panda_hand_tcp`, fingers locked)": (
        "panda_description/urdf/panda.urdf", "panda_hand_tcp",
        ["panda_finger_joint1", "panda_finger_joint2"]),
    "Kinova j2s6s200, stock URDF (`j2s6s200_end_effector`)": (
        "kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", []),
    "z1 (`gripperStator`, gripper locked)": ("z1_description/urdf/z1.urdf", "gripperStator",
                                             ["jointGripper"]),
}


def starter(label: str) -> Path:
    """``hic-init URDF --tool FRAME --surface wall --duration 1``: the starter's path."""
    urdf, tool, lock = STARTERS[label]
    if "starters" not in _CACHE:
        _CACHE["starters"] = tempfile.TemporaryDirectory(prefix="regen_starters_")
    out = Path(_CACHE["starters"].name) / f"{Path(urdf).stem}.yaml"
    if not out.exists():
        python("-m", "hybrid_impedance.cli.init", urdf, "--tool", tool, "--surface", "wall",
               "--duration", "1", "--out", str(out), *(["--lock", *lock] if lock else []))
    return out


def _contact(result) -> str:
    """A run's contact history from its events: kept, from when, lost when."""
    ev = [(e.kind, e.t) for e in result.events if e.kind in ("contact_made", "contact_lost")]
    in_contact_at_start = bool(result.f_contact[0] > 0)
    if not ev:
        return "kept throughout" if in_contact_at_start else "never made"
    parts = []
    if not in_contact_at_start and ev[0][0] == "contact_made":
        parts.append(f"from {ev[0][1] * 1e3:.0f} ms on" if len(ev) == 1 else
                     f"made at {ev[0][1] * 1e3:.0f} ms")
        ev = ev[1:]
    for i, (kind, t) in enumerate(ev):
        if kind == "contact_lost":
            back = next((t2 for k2, t2 in ev[i + 1:] if k2 == "contact_made"), None)
            parts.append(f"lost {t:.3f}–{back:.3f} s" if back is not None else f"lost at {t:.3f} s")
    if len(parts) > 4:
        parts = parts[:2] + [f"… ({sum(k == 'contact_lost' for k, _ in ev)} losses)"]
    return ", ".join(parts)


def _ratio(x: float) -> str:
    """A gain as the arms' pages print it: 3 digits below 10³, else 2 digits × 10ⁿ."""
    return f"{x:.3g}" if x < 1e3 else times10(x, 2)


@generator("arms-own-arm", "arms.md", "hic-init URDF --tool FRAME --surface wall --duration 1, "
           "then hic-run, per example arm")
def arms_own_arm() -> str:
    """The starters' ratios and contact histories (the fifth arm's URDF is not shipped)."""
    lines = ["| arm | ratio SSE(pos) | ratio SSE(f_e) | contact (events) |",
             "|-----|---------------:|---------------:|---------|"]
    for label in STARTERS:
        runs = experiment(starter(label))
        wo, w = runs["without_nn"], runs["with_nn"]
        c_wo, c_w = _contact(wo.result), _contact(w.result)
        contact = (f"{c_w}, both cases" if c_w == c_wo else
                   f"with NN {c_w}; without NN {c_wo}")
        lines.append(f"| {label} | {_ratio(wo.metrics['sse_pos'] / w.metrics['sse_pos'])} | "
                     f"{_ratio(wo.metrics['sse_fe'] / w.metrics['sse_fe'])} | {contact} |")
    lines.append("| SO-ARM101 (`gripper_frame_link`, gripper locked; 5 joints, one rotation left "
                 "free) | 76 | 14.4 | kept throughout, both cases (measured once by hand; its URDF "
                 "is not shipped, not rerun) |")
    return "\n".join(lines)


def _change(new: dict, ref: dict, case: str, key: str) -> float:
    return 100 * (new[case].metrics[key] / ref[case].metrics[key] - 1)


def _pct(x: float) -> str:
    return _minus(f"{x:+.3f} %")


def _both(new: dict, ref: dict, key: str) -> str:
    return f"±{max(abs(_change(new, ref, c, key)) for c in ref):.3f} %"


@generator("arms-integrators", "arms.md", "the shipped configs and two starters with "
           "simulation.integrator / integration_step changed (benchmarks/compare_integrators.py, "
           "benchmarks/new_arm_steps.py)")
def arms_integrators() -> str:
    """Relative change of the SSEs between integration schemes and steps."""
    keys = ("sse_pos", "sse_vel", "sse_fe", "sse_rot")
    lines = ["| run | SSE(pos) | SSE(vel) | SSE(f_e) | SSE(rot) |",
             "|-----|---------:|---------:|---------:|---------:|"]
    paper = experiment("paper")
    for label, over in (("`imex` vs `rk4`, 1 ms", {"simulation.integrator": "imex"}),
                        ("`rk4` 0.1 ms vs `rk4` 1 ms", {"simulation.integration_step": 1e-4})):
        new = experiment("paper", **over)
        lines.append(f"| paper, both cases: {label} | "
                     + " | ".join(_both(new, paper, k) for k in keys[:3]) + " | |")
    one = ("without_nn",)
    rows = [("UR5, without NN: `rk4` 0.2 ms vs `rk4` 1 ms", "ur5_wall", one, {},
             {"simulation.integration_step": 2e-4}, "without_nn"),
            ("Panda (joint 7 stiff), without NN: `imex` vs `rk4`, 1 ms", "panda_wall", None, {},
             {"simulation.integrator": "imex"}, "without_nn"),
            ("Panda, with NN: `imex` vs `rk4`, 1 ms", "panda_wall", None, {},
             {"simulation.integrator": "imex"}, "with_nn")]
    for label, sub, h in (("Kinova", "Kinova j2s6s200, stock URDF (`j2s6s200_end_effector`)", 75),
                          ("z1", "z1 (`gripperStator`, gripper locked)", 72)):
        path = starter(sub)
        short = {"simulation.duration": 0.3}
        rows.append((f"{label} (starter), without NN, 0.3 s: `imex` 1 ms vs `rk4` "
                     f"{1e3 / h:.1f} µs", path, one,
                     {**short, "simulation.integrator": "rk4",
                      "simulation.integration_step": 1e-3 / h},
                     {**short, "simulation.integrator": "imex"}, "without_nn"))
    for label, config, cases, ref_over, new_over, case in rows:
        ref = experiment(config, cases, **ref_over)
        new = experiment(config, cases, **new_over)
        lines.append(f"| {label} | " + " | ".join(_pct(_change(new, ref, case, k)) for k in keys)
                     + " |")
    return "\n".join(lines)


ESTIMATORS = ("ideal", "finite_difference", "filtered", "kalman")
SEEDS = range(5)


def _sensing_rows() -> list[dict]:
    data = sweep_file("sweep_sensing")
    data = copy.deepcopy(data)
    data["name"] = "sweep_sensing_seeds"
    data["parameters"].append({"name": "seed", "key": "seed", "values": list(SEEDS)})
    return sweep_rows(data, data["name"], out=ROOT / "runs" / "sweep_sensing_seeds")


def _sensing_cells() -> dict:
    """{(counts, noise, estimator): {case: [row per seed]}}."""
    cells: dict = {}
    for r in _sensing_rows():
        key = (r["counts_per_rev"], r["ft_noise"], r["estimator"])
        cells.setdefault(key, {}).setdefault(r["case"], []).append(r)
    for c in cells.values():
        for rows in c.values():
            rows.sort(key=lambda r: r["seed"])
    return cells


@generator("beyond-sensing", "beyond.md", "hic-sweep configs/sweep_sensing.yaml with a seed "
           "axis (5 F/T-noise seeds per point)", seeded=True)
def beyond_sensing() -> str:
    """The sensing sweep over 5 seeds: SSE(f_e) and the gain, median (range)."""
    cells = _sensing_cells()
    counts = sorted({k[0] for k in cells})
    noises = sorted({k[1] for k in cells})
    lines = ["| counts/rev | F/T σ, N | SSE(f_e) without NN, N² | " + " | ".join(
        f"with NN, {e}: SSE; ratio" for e in ESTIMATORS) + " |", "|" + "---:|" * 7]
    for c in counts:
        for n in noises:
            wo = [r["sse_fe"] for r in cells[(c, n, "ideal")]["without_nn"]]
            out = []
            for e in ESTIMATORS:
                cell = cells[(c, n, e)]
                w = [r["sse_fe"] for r in cell["with_nn"]]
                ratios = [a["sse_fe"] / b["sse_fe"] for a, b in zip(cell["without_nn"],
                                                                   cell["with_nn"])]
                out.append(f"{statistics.median(w):.3g}; {rng(ratios, lambda x: f'{x:.3g}')}×")
            lines.append(f"| 2^{c.bit_length() - 1} | {n:g} | {rng(wo, lambda x: f'{x:.3g}')} | "
                         + " | ".join(out) + " |")
    return "\n".join(lines)


@generator("beyond-sensing-eps", "beyond.md", "the same sweep: ε's RMS and contact losses",
           seeded=True)
def beyond_sensing_eps() -> str:
    """ε's RMS without the network and the contact losses of the sensing sweep."""
    cells = _sensing_cells()
    counts = sorted({k[0] for k in cells})
    lines = ["| counts/rev | " + " | ".join(f"ε RMS, {e}" for e in ESTIMATORS) + " | "
             + " | ".join(f"contact losses, {e}" for e in ESTIMATORS) + " |",
             "|" + "---:|" * 9]
    for c in counts:
        eps = [rng([r["eps_final_rms"] for r in cells[(c, 0.01, e)]["without_nn"]],
                   lambda x: f"{x:.3g}") for e in ESTIMATORS]
        losses = [str(max(r.get("contact_losses", 0) for n in (0.01, 0.1, 1.0)
                          for r in cells[(c, n, e)]["with_nn"])) for e in ESTIMATORS]
        lines.append(f"| 2^{c.bit_length() - 1} | " + " | ".join(eps) + " | "
                     + " | ".join(losses) + " |")
    rows = _sensing_rows()
    ok = sum(r["status"] == "ok" for r in rows)
    completed = sum(bool(r.get("completed")) for r in rows)
    lines += ["", f"{len(rows)} case runs (36 points × 5 seeds × 2 cases): {ok} ok, "
              f"{completed} completed, {len(rows) - completed} faulted."]
    return "\n".join(lines)


LONG_SEEDS = range(5)


@generator("beyond-long-run", "beyond.md", "python benchmarks/long_noisy_run.py --duration 30 "
           "--radius 5 3 --seed S, S = 0 … 4", seeded=True)
def beyond_long_run() -> str:
    """The 30-s back-and-forth run under the paper's rule and the projection, over 5 seeds."""
    label = {"backprop": "paper (backprop)", "projection R=5": "projection R = 5",
             "projection R=3": "projection R = 3"}
    cycles: dict = {}
    tot: dict = {}
    keep = ROOT / "runs" / "long_noisy_run_seeds"     # the runs, for a closer look
    keep.mkdir(parents=True, exist_ok=True)
    for seed in LONG_SEEDS:
        with tempfile.TemporaryDirectory() as tmp:     # a fresh file: the script reuses one
            js = Path(tmp) / "runs.json"
            proc = python("benchmarks/long_noisy_run.py", "--duration", "30", "--radius", "5",
                          "3", "--seed", str(seed), "--json", str(js))
            (keep / f"seed{seed}.json").write_text(js.read_text())
        for line in proc.stdout.splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if line.startswith("|") and cells[0] in label:
                cycles.setdefault((cells[0], int(cells[1])), []).append(
                    [float(c) for c in cells[2:6]])
        for line in proc.stderr.splitlines():
            m = re.match(r"(\S+(?: R=\S+)?): completed (\w+), SSE\(f_e\) (\S+) N², "
                         r"SSE\(pos\) (\S+) m², ‖θ₀‖ (\S+)", line)
            if m:
                tot.setdefault(m.group(1), []).append(
                    (m.group(2) == "True", float(m.group(3)), float(m.group(4)),
                     float(m.group(5))))
    lines = ["| rule | cycle | RMS(f_d − f_e), N | RMS(e_x), m | max ‖θ − θ₀‖ | ‖θ‖ at end |",
             "|---|---:|---:|---:|---:|---:|"]
    fmts = (lambda x: f"{x:.3g}", lambda x: f"{x:.2g}", lambda x: f"{x:.3g}",
            lambda x: f"{x:.4g}")
    for (rule, cycle), per_seed in cycles.items():
        cols = list(zip(*per_seed))
        lines.append(f"| {label[rule]} | {cycle} | "
                     + " | ".join(rng(list(c), f) for c, f in zip(cols, fmts)) + " |")

    def both(k: str) -> str:
        fe = [v[1] for v in tot[k]]
        pos = [v[2] for v in tot[k]]
        return (f"{rng(fe, lambda x: hand(x, 3, hi=1e4))} N² and "
                f"{rng(pos, lambda x: hand(x, 2, hi=1e4))} m²")

    done = sum(v[0] for runs in tot.values() for v in runs)
    n = sum(len(runs) for runs in tot.values())
    norms = [v[3] for v in tot["backprop"]]
    lines += ["", f"Over the 30 s (median (min–max) over the {len(LONG_SEEDS)} seeds): SSE(f_e) "
              f"and SSE(pos) {both('backprop')} under the paper's rule, "
              f"{both('projection R=5')} under the projection at R = 5, and "
              f"{both('projection R=3')} at R = 3; {done} of {n} runs completed; "
              f"‖θ₀‖ = {min(norms):.4g}–{max(norms):.4g}."]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- pages

MARK = re.compile(r"(<!-- regen:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(\n<!-- /regen -->)", re.S)


def _blocks(text: str) -> dict[str, re.Match]:
    return {m.group("name"): m for m in MARK.finditer(text)}


def _cells(line: str) -> list[str]:
    return [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def _units(body: str) -> list[str]:
    """A block's comparable units: each table row, and each paragraph as one line."""
    units: list[str] = []
    para: list[str] = []
    for line in body.strip("\n").splitlines() + [""]:
        if line.startswith("|") or not line.strip():
            if para:
                units.append(" ".join(para))
                para = []
            if line.startswith("|"):
                units.append(line)
        else:
            para.append(line.strip())
    return units


def differences(page: str, name: str, old: str, new: str) -> list[str]:
    """One line per cell (or sentence) of ``old`` that ``new`` does not repeat."""
    out = []
    old_u, new_u = _units(old), _units(new)
    header: list[str] = []
    for i in range(max(len(old_u), len(new_u))):
        a = old_u[i] if i < len(old_u) else ""
        b = new_u[i] if i < len(new_u) else ""
        if b.startswith("|") and i + 1 < len(new_u) and re.match(r"^\|[-:| ]+\|$", new_u[i + 1]):
            header = _cells(b)
        if a.startswith("|") and b.startswith("|"):
            ca, cb = _cells(a), _cells(b)
            if ca == cb:
                continue
            if len(ca) != len(cb):
                out.append(f"docs/{page}: {name}: row {i + 1} has {len(ca)} cells on the page, "
                           f"{len(cb)} now")
                continue
            for j, (x, y) in enumerate(zip(ca, cb)):
                if x != y:
                    col = header[j] if j < len(header) else f"column {j + 1}"
                    out.append(f"docs/{page}: {name}: row '{cb[0]}', column '{col}': "
                               f"page {x!r}, now {y!r}")
        elif a != b:
            out.append(f"docs/{page}: {name}: text: page {a!r}, now {b!r}")
    return out


def _wrap(body: str) -> str:
    """Fill a generated block's paragraphs to 78 columns (tables as they are)."""
    out = []
    for line in body.splitlines():
        if line.startswith("|") or len(line) <= 78:
            out.append(line)
        else:
            out.append(textwrap.fill(line, 78, break_on_hyphens=False, break_long_words=False))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """Regenerate, list or check the tables; the exit code."""
    ap = argparse.ArgumentParser(prog="python docs/regenerate.py",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME", help="these tables only (--list)")
    ap.add_argument("--list", action="store_true", help="list the tables and exit")
    ap.add_argument("--check", action="store_true",
                    help="recompute and compare; exit 1 if a documented number no longer comes out "
                         "(timing tables excluded)")
    ap.add_argument("--fast", action="store_true",
                    help="only the quick deterministic physics tables (what CI runs)")
    ap.add_argument("--workers", type=int, default=WORKERS, help="sweep worker processes (2)")
    ap.add_argument("--docs", type=Path, default=DOCS,
                    help="the folder of the pages (default: this docs/; the tests use a copy)")
    args = ap.parse_args(argv)
    globals()["WORKERS"] = args.workers
    docs = args.docs

    if args.list:
        for t in TABLES:
            flags = [f for f in ("fast", "timing", "seeded") if getattr(t, f)]
            print(f"{t.name:22s} docs/{t.page:16s} [{', '.join(flags) or 'full'}] {t.what}")
        return 0
    chosen = TABLES
    if args.only:
        unknown = set(args.only) - {t.name for t in TABLES}
        if unknown:
            ap.error(f"unknown table(s): {', '.join(sorted(unknown))} (see --list)")
        chosen = [t for t in TABLES if t.name in args.only]
    if args.fast:
        chosen = [t for t in chosen if t.fast]
    if args.check:
        chosen = [t for t in chosen if not t.timing]

    texts = {t.page: (docs / t.page).read_text() for t in chosen}
    problems: list[str] = []
    start = time.perf_counter()
    for t in chosen:
        block = _blocks(texts[t.page]).get(t.name)
        if block is None:
            problems.append(f"docs/{t.page}: {t.name}: no <!-- regen:{t.name} --> markers")
            continue
        t0 = time.perf_counter()
        new = _wrap(t.make().strip("\n"))
        print(f"{t.name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        old = block.group("body").strip("\n")
        if args.check:
            problems += differences(t.page, t.name, old, new)
        elif old != new:
            # the page as it is now (it may have been edited while the table ran)
            text = (docs / t.page).read_text()
            now = _blocks(text).get(t.name)
            if now is None:
                problems.append(f"docs/{t.page}: {t.name}: markers gone while it ran")
                continue
            (docs / t.page).write_text(text[:now.start("body")] + "\n" + new + "\n"
                                       + text[now.end("body"):])
            print(f"rewrote docs/{t.page}: {t.name}", file=sys.stderr)
    for p in problems:
        print(p)
    print(f"{len(chosen)} table(s) in {time.perf_counter() - start:.0f} s; "
          f"{len(problems)} difference(s)" if args.check else
          f"{len(chosen)} table(s) in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
