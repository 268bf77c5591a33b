"""``python -m hybrid_impedance.cli.franka_sim --point X Y Z``: franky-sim with a surface.

Starts :func:`hybrid_impedance.plants.franka_sim.serve` (libfranka's protocol on
127.0.0.1, the experiment's surface in its scene, the true contact force logged
with ``--log FILE.npz``), prints ``ready <host>`` once it listens and runs until
SIGINT or SIGTERM. What the log holds and what is not ideal are in
:mod:`hybrid_impedance.plants.franka_sim` and docs/robots.md.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from ..plants.franka_sim import FR3_SENSOR, TorqueSensor, serve

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """The command: franky-sim with a surface, logging its true contact force."""
    parser = argparse.ArgumentParser(
        prog="python -m hybrid_impedance.cli.franka_sim",
        description="franky-sim (libfranka's protocol on 127.0.0.1) with a surface; logs "
                    "the surface's true contact normal force.")
    parser.add_argument("--point", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"),
                        help="a point of the surface, world frame, m")
    parser.add_argument("--normal", nargs=3, type=float, default=[0.0, 0.0, 1.0],
                        metavar=("NX", "NY", "NZ"), help="its outward normal (default +z: a table)")
    parser.add_argument("--log", metavar="FILE.npz", help="the contact log")
    parser.add_argument("--q0", nargs=7, type=float, metavar="Q",
                        help="initial joint angles, rad")
    parser.add_argument("--tau-j", choices=("link", "applied"), default="link",
                        help="what the state's tau_J is: the link-side torque an FR3's "
                             "sensors measure (default) or franky-sim's applied torque")
    parser.add_argument("--solref", nargs=2, type=float, metavar=("TIMECONST", "DAMPRATIO"),
                        help="the surface's MuJoCo contact softness (default 0.02 s, 1)")
    parser.add_argument("--friction", type=float, default=0.0, metavar="MU",
                        help="the surface's sliding friction (default 0: frictionless, as the "
                             "experiment's wall model)")
    parser.add_argument("--sensor", choices=("ideal", "fr3"), default="ideal",
                        help="tau_J's sensor: exact (default) or with an FR3 torque sensor's "
                             "noise and offset (FR3_SENSOR; docs/robots.md)")
    parser.add_argument("--tau-noise", nargs="+", type=float, metavar="SIGMA",
                        help="white noise on tau_J, N·m per 1 ms sample (one value, or 7); "
                             "replaces --sensor's")
    parser.add_argument("--tau-offset", nargs=7, type=float, metavar="B",
                        help="constant offset on tau_J, N·m per joint; replaces --sensor's")
    parser.add_argument("--seed", type=int, default=0, help="of the sensor noise")
    args = parser.parse_args(argv)
    base = FR3_SENSOR if args.sensor == "fr3" else TorqueSensor()
    noise = base.noise if args.tau_noise is None else tuple(
        args.tau_noise * 7 if len(args.tau_noise) == 1 else args.tau_noise)
    try:
        sensor = TorqueSensor(noise=tuple(noise), offset=tuple(args.tau_offset or base.offset),
                              seed=args.seed)
    except ValueError as e:
        parser.error(str(e))
    stop = threading.Event()

    def _stop(signum, frame):
        stop.set()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    serve(args.point, args.normal, args.log,
          ready=lambda host: print(f"ready {host}", flush=True), stop=stop,
          initial_q=args.q0, tau_j=args.tau_j, solref=args.solref, friction=args.friction,
          sensor=sensor)
    return 0


if __name__ == "__main__":
    sys.exit(main())
