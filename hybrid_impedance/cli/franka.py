"""``python -m hybrid_impedance.cli.franka CONFIG --case with_nn``: a config's case on an FR3.

Runs one case of a franka config on the robot through
:func:`hybrid_impedance.experiment.franka.run_case` (the kernels warmed up before the
arm moves, the plant closed whatever happens), prints its timing and writes the
per-cycle record (``--record FILE.npz``); exit 3 on a fault (docs/robots.md).
"""

from __future__ import annotations

import argparse
import logging
import sys
from dataclasses import replace

import numpy as np

from ..errors import HybridImpedanceError, SimulationFault
from ..experiment.franka import load_case, run_case

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Run a case of a franka config on the robot; write the per-cycle record; exit 3 on a fault."""
    parser = argparse.ArgumentParser(prog="python -m hybrid_impedance.cli.franka",
                                     description="Run a franka config's case on the robot.")
    parser.add_argument("config")
    parser.add_argument("--case", default="without_nn")
    parser.add_argument("--host", help="override plant.franka.host")
    parser.add_argument("--mode", choices=("torque", "shadow"),
                        help="override plant.franka.mode (shadow: held, nothing sent)")
    parser.add_argument("--record", metavar="FILE.npz", help="the per-cycle record")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(message)s")
    try:
        case, options = load_case(args.config, args.case)
        if args.host:
            options = replace(options, host=args.host)
        if args.mode:
            options = replace(options, mode=args.mode)
        plant = None
        try:
            run, plant = run_case(case, options)
            print(f"completed: {run.result.completed}; " + ", ".join(
                f"{k} {v:.4g}" for k, v in plant.timing().items()), flush=True)
            return 0
        except SimulationFault as exc:
            plant = getattr(exc, "plant", None)
            print(f"fault: {exc}", file=sys.stderr, flush=True)
            return exc.exit_code
        finally:
            if args.record and plant is not None:
                np.savez(args.record, **plant.record())
    except HybridImpedanceError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
