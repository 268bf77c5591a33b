"""SSE(f_e) of configs/paper.yaml's two cases under each variant of the realism scenarios.

    python benchmarks/realism_paper.py        # a Markdown table on stdout (about 1 min)

Each row is the paper's experiment (``hic-run configs/paper.yaml``: the network fitted off-line
on the uncompensated run of the same row, the paper's procedure) with one variant's overrides
of the ``delay``, ``actuator``, ``torque_noise`` or ``rate`` scenario merged on its base
(docs/beyond.md, "Actuators between the command and the joints").
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

from hybrid_impedance.experiment.run import run_case
from hybrid_impedance.schema.config import merge, parse_config
from hybrid_impedance.studies.bench.scenarios import arm_facts, scenario_spec, variants

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.yaml"


def main() -> None:
    """Print one row per variant: SSE(f_e) without and with the network, N²."""
    raw = yaml.safe_load(PAPER.read_text())
    facts = arm_facts(parse_config(raw, PAPER.parent).base)
    rows: list[tuple[str, str, dict]] = [("none (ideal plant)", "", {})]
    for name in ("delay", "actuator", "torque_noise", "rate"):
        rows += [(name, v.label, v.overrides) for v in variants(scenario_spec(name), facts)]
    print("| scenario | variant | SSE(f_e) without_nn, N² | with_nn |")
    print("|---|---|---:|---:|")
    for name, label, over in rows:
        cfg = parse_config(merge(copy.deepcopy(raw), over), PAPER.parent)
        cache: dict = {}
        cells = []
        for case in ("without_nn", "with_nn"):
            run = run_case(cfg.cases[case], cache=cache)
            m = run.metrics
            cells.append(f"{m['sse_fe']:.4g}" + ("" if m["completed"]
                                                   else f" ({m['fault']['kind']})"))
        print(f"| {name} | {label} | {cells[0]} | {cells[1]} |", flush=True)


if __name__ == "__main__":
    main()
