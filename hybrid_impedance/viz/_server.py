"""The meshcat server of ``hic-run --viz``: meshcat's own, bound where we say.

``python -m hybrid_impedance.viz._server [--host H] [--port P]`` prints
``zmq_url=...`` and ``web_url=...`` (as ``meshcat-server`` does) and serves
until terminated. With no port it takes the first free one from 7000; with a
port that is in use it prints ``port_in_use`` on stderr and exits with code 98.

meshcat's ``ZMQWebSocketBridge`` uses its ``host`` only for the ZeroMQ socket
and the printed URL: its tornado ``app.listen(port)`` binds every interface.
:class:`BoundBridge` binds the web server's sockets to the given addresses
instead; the ZeroMQ socket (which drives the scene) always stays on IPv4
loopback, since only the local ``hic-run`` process talks to it.
"""

from __future__ import annotations

import argparse
import errno
import ipaddress
import socket
import sys

from meshcat.servers.zmqserver import ZMQWebSocketBridge

#: The default: IPv4 and IPv6 loopback (IPv6 where the machine has it).
LOOPBACK = ("127.0.0.1", "::1")


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or ``localhost``) names this machine's loopback only."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def web_addresses(host: str) -> tuple[str, ...]:
    """The addresses the web server listens on for ``--host``.

    Both loopbacks for the IPv4 loopback default or ``localhost``, else exactly
    the address given.
    """
    return LOOPBACK if host in ("127.0.0.1", "localhost") else (host,)


class BoundBridge(ZMQWebSocketBridge):
    """meshcat's bridge whose web server listens only on ``addresses``.

    Args:
        addresses: interface addresses for the page and websocket. An IPv6
            loopback the machine does not have is left out; any other bind
            failure (a port in use) closes what was bound and is raised.
        port: web port (None: the first free one from 7000).
    """

    def __init__(self, addresses: tuple[str, ...], port: int | None = None):
        self._addresses = addresses
        super().__init__(host="127.0.0.1", port=port)
        shown = addresses[0] if len(addresses) == 1 else "127.0.0.1"
        shown = f"[{shown}]" if ":" in shown else shown
        self.web_url = f"http://{shown}:{self.fileserver_port}/static/"

    def make_app(self):
        """Meshcat's tornado app, with a ``listen`` that binds only our addresses."""
        import tornado.httpserver
        import tornado.netutil

        app = super().make_app()

        def listen(port: int, **kwargs):
            socks: list[socket.socket] = []
            try:
                for addr in self._addresses:
                    try:
                        socks += tornado.netutil.bind_sockets(port, address=addr)
                    except OSError as exc:
                        # no IPv6 on this machine: serve IPv4 loopback alone
                        if addr == "::1" and exc.errno in (errno.EADDRNOTAVAIL,
                                                           errno.EAFNOSUPPORT):
                            continue
                        raise
            except OSError:
                for s in socks:
                    s.close()
                raise
            server = tornado.httpserver.HTTPServer(app, **kwargs)
            server.add_sockets(socks)
            return server

        app.listen = listen
        return app


def check_address(host: str) -> None:
    """Raise OSError unless ``host`` is an address of this machine that a server can bind.

    Checked once up front: meshcat's search for a free port would read any bind
    failure as "port in use" and try a thousand ports.
    """
    for addr in web_addresses(host):
        try:
            with socket.create_server((addr, 0), family=socket.AF_INET6 if ":" in addr
                                      else socket.AF_INET):
                pass
        except OSError as exc:
            if addr == "::1" and exc.errno in (errno.EADDRNOTAVAIL, errno.EAFNOSUPPORT):
                continue
            raise


def main(argv: list[str] | None = None) -> int:
    """Serve until terminated; see the module docstring."""
    parser = argparse.ArgumentParser(prog="python -m hybrid_impedance.viz._server")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=None)
    args = parser.parse_args(argv)
    try:
        check_address(args.host)
    except (OSError, ValueError) as exc:
        print(f"cannot_bind: {args.host}: {exc}", file=sys.stderr, flush=True)
        return 99
    try:
        bridge = BoundBridge(web_addresses(args.host), port=args.port)
    except OSError as exc:
        if exc.errno == errno.EADDRINUSE:
            print(f"port_in_use: {args.host}:{args.port}: {exc}", file=sys.stderr, flush=True)
            return 98
        print(f"cannot_bind: {args.host}: {exc}", file=sys.stderr, flush=True)
        return 99
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
