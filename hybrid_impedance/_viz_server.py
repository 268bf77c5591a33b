"""The meshcat server of ``hic-run --viz``: meshcat's own, on a port that can be chosen.

``python -m hybrid_impedance._viz_server [--host H] [--port P]`` prints
``zmq_url=...`` and ``web_url=...`` (as ``meshcat-server`` does) and serves
until terminated. With no port it takes the first free one from 7000; with a
port that is in use it prints ``port_in_use`` on stderr and exits with code 98.
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_impedance._viz_server")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=None)
    args = parser.parse_args(argv)
    from meshcat.servers.zmqserver import ZMQWebSocketBridge

    try:
        bridge = ZMQWebSocketBridge(host=args.host, port=args.port)
    except OSError as exc:
        print(f"port_in_use: {args.host}:{args.port}: {exc}", file=sys.stderr, flush=True)
        return 98
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
