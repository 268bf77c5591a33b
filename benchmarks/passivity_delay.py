"""Each compensator with and without the passivity layers under a sensing delay.

    python benchmarks/passivity_delay.py [ARM_CONFIG] [comp1,comp2,...]

The arm config (default configs/paper.yaml) with ``sensors: {delay: d,
acceleration: {estimator: finite_difference}}`` for d = 0 … 3, the benchmark's
gains (studies/bench/gains.yaml), the config's own estimate and seed; per case one line:
SSE(f_e), contact losses, impact overshoot and the fault, if any
(docs/passivity.md quotes its output).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hybrid_impedance.experiment.run import run_case  # noqa: E402
from hybrid_impedance.schema.config import merge, parse_config  # noqa: E402
from hybrid_impedance.schema.yaml import load_yaml  # noqa: E402
from hybrid_impedance.studies.bench.grid import gains_section, load_gains  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAYERS = {"": {}, "+tank": {"controller": {"passivity": {"type": "energy_tank"}}},
          "+guard": {"controller": {"guard": {"type": "oscillation"}}},
          "+tank+guard": {"controller": {"passivity": {"type": "energy_tank"},
                                         "guard": {"type": "oscillation"}}}}


def main() -> None:
    arm = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "configs" / "paper.yaml"
    comps = sys.argv[2].split(",") if len(sys.argv) > 2 else [
        "none", "nn", "time_delay", "momentum_observer", "disturbance_observer"]
    gains, raw = load_gains(), load_yaml(arm)
    for d in range(4):
        data = {k: v for k, v in raw.items() if k not in ("cases", "compare")}
        if d:
            data["sensors"] = {"delay": d, "acceleration": {"estimator": "finite_difference"}}
        data["cases"] = {c + sfx: merge({"compensator": gains_section(c, gains)}, over)
                         for c in comps for sfx, over in LAYERS.items()}
        cache: dict = {}
        for name, case in parse_config(data, str(arm.parent)).cases.items():
            m = run_case(case, cache=cache).metrics
            f, ov = m.get("fault"), m["impact_overshoot"]
            print(f"delay {d} {name:32s} sse_fe {m['sse_fe']:10.4g} losses "
                  f"{m['contact_losses']:3d} overshoot {'-' if ov is None else f'{ov:.3g}'} "
                  f"{'FAULT ' + f['kind'] + ' at ' + format(f['t'], '.3f') if f else 'ok'}",
                  flush=True)


if __name__ == "__main__":
    main()
