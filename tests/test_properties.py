"""Property-based: mutate the paper config's values (hypothesis) and run hic-run.

Whatever the mutation, the outcome is a valid run (exit 0), a typed bad-input
error (exit 2) or a fault during the run (exit 3), each with at most one line
on stderr — never an uncaught exception (exit 1), a traceback or a numpy
warning. Runs are shortened to 50 control samples (``max_samples`` caps a
mutated duration) to keep each example fast.

``HYPOTHESIS_PROFILE=explore python -m pytest tests/test_properties.py`` runs
2000 random examples instead of CI's 60 fixed ones.
"""

import io
import json
import math
import os
import shutil
import tempfile
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from hybrid_impedance.cli import main

from .conftest import PAPER, PUMA

settings.register_profile("ci", max_examples=60, derandomize=True, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("explore", max_examples=2000, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow])
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")

SAMPLES = 50


def base_config() -> dict:
    cfg = yaml.safe_load(PAPER.read_text())
    cfg["robot"]["urdf"] = str(PUMA)
    cfg["simulation"]["duration"] = SAMPLES * cfg["simulation"]["control_period"]
    cfg["simulation"]["max_samples"] = 4 * SAMPLES
    cfg["cases"]["with_nn"]["compensator"]["init"]["epochs"] = 3
    return cfg


def leaves(node, prefix=()):
    """Paths to every scalar of a nested config (list items included)."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from leaves(v, prefix + (k,))
    elif isinstance(node, list):
        yield prefix
        for i, v in enumerate(node):
            yield from leaves(v, prefix + (i,))
    else:
        yield prefix


# Values a user might mistype, plus anything at all.
NASTY = st.one_of(
    st.sampled_from([0, 0.0, -1.0, 1e-12, 1e12, 1e300, -1e300, float("nan"), float("inf"),
                     True, None, "", "x", [], [1.0], [0.0, 0.0], [1.0, 2.0, 3.0], {},
                     {"a": 1}]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-3, 30),
    st.text(max_size=5),
    st.lists(st.floats(-10, 10), max_size=4),
)

# Keys whose plausible values are also expensive (they scale the work done).
EXPENSIVE = {("cases", "with_nn", "compensator", "init", "epochs"),
             ("cases", "with_nn", "compensator", "hidden"), ("simulation", "max_samples")}

PATHS = [p for p in leaves(base_config()) if p and p not in EXPENSIVE
         and p[0] not in ("compare", "name") and p != ("robot", "urdf")]


@st.composite
def mutation(draw):
    path = draw(st.sampled_from(PATHS))
    kind = draw(st.sampled_from(["replace", "scale", "delete"]))
    if kind == "replace":
        return path, "replace", draw(NASTY)
    if kind == "scale":  # a plausible mistake: a value off by a factor or a sign
        return path, "scale", draw(st.sampled_from([-1.0, 0.0, 0.5, 2.0, 10.0, 1e3, 1e-3]))
    return path, "delete", None


def apply(cfg: dict, path, kind, value) -> None:
    node = cfg
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if kind == "delete":
        node.pop(last) if isinstance(node, dict) else node.pop(last)
    elif kind == "scale":
        old = node[last]
        if isinstance(old, (int, float)) and not isinstance(old, bool):
            node[last] = old * value
        elif isinstance(old, list) and all(isinstance(v, (int, float)) for v in old):
            node[last] = [v * value for v in old]
    else:
        node[last] = value


def run_cli(cfg: dict) -> tuple[int, str, Path]:
    tmp = Path(tempfile.mkdtemp(prefix="hic-prop-"))
    path = tmp / "cfg.yaml"
    path.write_text(yaml.safe_dump(cfg, sort_keys=False))
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err), warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        code = main([str(path), "--out", str(tmp / "run"), "--no-figures"])
    # a warning would reach the user's terminal as two more lines of stderr
    shown = [f"{x.category.__name__}: {x.message} ({x.filename}:{x.lineno})" for x in w]
    return code, err.getvalue() + "".join(f"warning: {x}\n" for x in shown), tmp / "run"


def check_outcome(code: int, err: str, out: Path) -> None:
    assert code in (0, 2, 3), f"exit {code}: {err}"
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 0:
        assert err == "", err
    else:
        assert err.startswith("hic-run: error: ") and err.count("\n") == 1, err
    if code in (0, 3):  # a run folder, complete, with strict JSON metrics
        assert not (out / "PARTIAL").exists()

        def refuse(c):
            raise AssertionError(f"non-strict JSON constant {c}")

        meta = json.loads((out / "metrics.json").read_text(), parse_constant=refuse)
        done = [m["completed"] for m in meta["cases"].values()]
        assert all(done) if code == 0 else not all(done)
        for m in meta["cases"].values():
            assert 0 <= m["samples"] <= 4 * SAMPLES
            assert m["sse_pos"] is None or math.isfinite(m["sse_pos"])


@settings(settings.get_profile(PROFILE))
@given(st.lists(mutation(), min_size=1, max_size=3))
def test_mutated_paper_config_is_a_run_or_a_typed_error(mutations):
    cfg = base_config()
    for m in mutations:
        try:
            apply(cfg, *m)
        except (KeyError, IndexError, TypeError, AttributeError):
            pass  # an earlier mutation removed or retyped this key's parent
    code, err, out = run_cli(cfg)
    event(f"exit {code}")  # pytest --hypothesis-show-statistics shows the mix
    try:
        check_outcome(code, err, out)
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)


def test_the_unmutated_base_runs():
    code, err, out = run_cli(base_config())
    assert code == 0, err
    check_outcome(code, err, out)
    shutil.rmtree(out.parent)


# Physical parameters over many orders of magnitude: these configs mostly pass
# validation, so the simulation itself is exercised (stable runs and faults).
PHYSICAL = [("task", "Md", 0), ("task", "Md", 1), ("task", "Kd", 0), ("task", "Kd", 1),
            ("wall", "Ke1"), ("wall", "Ke2"), ("wall", "Be"), ("estimate", "mass_scale"),
            ("estimate", "inertia_scale"), ("robot", "friction", "viscous", 0),
            ("robot", "friction", "coulomb", 1), ("task", "force", "end"),
            ("task", "force", "duration"), ("task", "motion", "duration"),
            ("task", "start", "standoff"), ("cases", "with_nn", "compensator", "eta"),
            ("cases", "with_nn", "compensator", "init", "scale")]


@settings(settings.get_profile(PROFILE))
@given(st.lists(st.tuples(st.sampled_from(PHYSICAL), st.floats(-6, 7)), min_size=1,
                max_size=4))
def test_physical_parameters_give_a_run_or_a_fault(changes):
    cfg = base_config()
    for path, log10 in changes:
        node = cfg
        for k in path[:-1]:
            node = node.setdefault(k, {})
        node[path[-1]] = 10.0 ** log10 if path[-1] != "standoff" else 10.0 ** (log10 - 5)
    code, err, out = run_cli(cfg)
    event(f"exit {code}")
    try:
        check_outcome(code, err, out)
    finally:
        shutil.rmtree(out.parent, ignore_errors=True)
