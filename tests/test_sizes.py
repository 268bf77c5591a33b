"""The size rule (docs/design.md "Sizes"): modules ≤ 400 lines, functions ≤ 60 lines.

A module is counted as ``wc -l`` counts it (newlines); a function from its ``def`` line to
its last line, docstring included (nested functions and methods are counted on their own,
by qualified name, and inside their parent too). What is over is named in ALLOWED with its
reason; an entry that is no longer over fails as well, so the list only shrinks.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "hybrid_impedance"
MAX_MODULE_LINES = 400
MAX_FUNCTION_LINES = 60

PARALLEL = ("not split this round: edited by this round's parallel branches (issues 25-28) "
            "until they merged, and a split must keep every result bit-identical; split next")
KERNEL = ("a numba kernel kept as one function: numba inlines nothing across calls, so a "
          "split costs a call per sample, and its equation reads as one block; kernels/ is "
          "was edited in parallel this round")

#: "module" or "module:qualified.function" -> why it stays over the limit.
ALLOWED: dict[str, str] = {
    # modules
    "hybrid_impedance.control.controller": PARALLEL,
    "hybrid_impedance.control.passivity": PARALLEL,
    "hybrid_impedance.experiment.run": PARALLEL,
    "hybrid_impedance.kernels.control": PARALLEL,
    "hybrid_impedance.plants.franka.plant": PARALLEL,
    "hybrid_impedance.plants.franka_sim": PARALLEL,
    "hybrid_impedance.robot.model": PARALLEL,
    "hybrid_impedance.studies.bench.grid": PARALLEL,
    "hybrid_impedance.studies.sweep.points": PARALLEL,
    "hybrid_impedance.registry": (
        "the registry core at layer 1 (docs/design.md): Registry, Entry, the per-registry "
        "context records and the seven registries with their signatures read together, and "
        "the top level is capped at 8 modules, so it is not split into two top-level ones"),
    "hybrid_impedance.plants.mujoco": (
        "the MuJoCo plant: building the model from the URDF and stepping it share one "
        "model/data pair and its index maps; being edited in parallel (contact laws); split "
        "next"),
    "hybrid_impedance.experiment.build": (
        "the one builder (a case into a BuiltCase); its factory call sites are being edited "
        "in parallel (registries); split next"),
    "hybrid_impedance.experiment.starter.config": (
        "hic-init's config writer: one rule per section of the config it writes "
        "(docs/arms.md); split next along those sections"),
    "hybrid_impedance.plants.pinocchio": (
        "the Pinocchio plant and its module-level integrators, which read the plant's "
        "private workspace: moving them to plants/integrators.py waits for the plant to "
        "expose it (issue 25 item 4's private reaches); split then"),
    "hybrid_impedance.simulation.loop": (
        "the one loop: simulate() and its two periods share the record's layout; split "
        "next with simulate()"),
    # functions
    "hybrid_impedance.control.controller:HybridImpedanceController.__init__": PARALLEL,
    "hybrid_impedance.plants.franka.plant:FrankaPlant._start": PARALLEL,
    "hybrid_impedance.plants.franka_options:FrankaOptions.__post_init__": PARALLEL,
    "hybrid_impedance.studies.bench.grid:build_grid": PARALLEL,
    "hybrid_impedance.studies.bench.tune:tune": PARALLEL,
    "hybrid_impedance.studies.sweep.execute:run_payloads": PARALLEL,
    "hybrid_impedance.kernels.adaptive:adapt": (
        KERNEL + " (one normalised step of Craig's adaptive law)"),
    "hybrid_impedance.kernels.control:outer_law": KERNEL + " (eq 11–14 and ε)",
    "hybrid_impedance.kernels.control:inverse_dynamics": KERNEL + " (eq 15 with the null space)",
    "hybrid_impedance.kernels.linalg:row_svd_into": (
        KERNEL + " (thin SVD by one-sided Jacobi rotations, into preallocated scratch)"),
    "hybrid_impedance.kernels.franka:sense_step": (
        KERNEL + " (the FR3 cycle's sense: observer, tare, wrench (Jᵀ)⁺r and envelope in one "
        "call per cycle, which is what keeps the cycle's p99.9 in budget, docs/robots.md)"),
    "hybrid_impedance.kernels.franka:command_step": (
        KERNEL + " (the FR3 cycle's advance: τ − g, the blend, low-pass, rate limit and "
        "limits in one call per cycle)"),
    "hybrid_impedance.plants.franka.plant:FrankaPlant.__init__": PARALLEL,
    "hybrid_impedance.kernels.rnea:rnea": KERNEL + " (the recursive Newton–Euler passes)",
    "hybrid_impedance.simulation.loop:simulate": (
        "one computation read top to bottom (the record, the period, the loop, the last ε, "
        "the events; design.md) under a 45-line docstring that is the loop's contract; "
        "split next: the record and the events into helpers"),
    "hybrid_impedance.simulation.metrics:compute_metrics": (
        "the figures of merit, one equation each, read top to bottom; metrics.py is being "
        "edited in parallel (new keys), and a split must keep every metric bit-identical "
        "(checked against the baselines); split next"),
}


def _modname(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def sizes(source: str) -> tuple[int, dict[str, int]]:
    """(the module's lines, {qualified function name: its lines}) of one module's source."""
    out: dict[str, int] = {}

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out[prefix + child.name] = child.end_lineno - child.lineno + 1
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return source.count("\n"), out


def _over() -> dict[str, int]:
    over = {}
    for path in sorted(PKG.rglob("*.py")):
        mod = _modname(path)
        lines, functions = sizes(path.read_text())
        if lines > MAX_MODULE_LINES:
            over[mod] = lines
        over.update({f"{mod}:{name}": n for name, n in functions.items()
                     if n > MAX_FUNCTION_LINES})
    return over


OVER = _over()


def test_the_counter_counts_what_it_says():
    src = ("def f():\n    '''Doc.'''\n    return 1\n\n\nclass A:\n    def g(self):\n"
           "        def h():\n            pass\n        return h\n")
    assert sizes(src) == (10, {"f": 3, "A.g": 4, "A.g.h": 2})


@pytest.mark.parametrize("name", sorted(OVER))
def test_what_is_over_the_limit_is_allowed_with_a_reason(name):
    limit = MAX_FUNCTION_LINES if ":" in name else MAX_MODULE_LINES
    assert name in ALLOWED, (f"{name} is {OVER[name]} lines (limit {limit}): split it, or "
                             f"name it in tests/test_sizes.py's ALLOWED with its reason")


@pytest.mark.parametrize("name", sorted(ALLOWED))
def test_every_allowed_entry_is_still_over_and_says_why(name):
    assert name in OVER, f"{name} is within the limit now: remove it from ALLOWED"
    assert len(ALLOWED[name]) > 20, name
