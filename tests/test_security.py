"""What listens where: the live view on loopback only unless asked, and sweeps on a
Dask cluster over TLS.

The socket test reads the server process's listening sockets from /proc; where
it cannot read them it fails (it never skips).
"""

import ipaddress
import json
import os
from pathlib import Path

import pytest
import yaml

from hybrid_impedance import viz
from hybrid_impedance.cli.sweep import main as sweep_main
from hybrid_impedance.errors import ConfigError
from hybrid_impedance.studies.sweep import connect, security_from_files

from .conftest import PAPER
from .test_sweep import _read_csv

LISTEN = "0A"  # TCP_LISTEN in /proc/net/tcp's st column


def _hex_address(hexaddr: str) -> ipaddress._BaseAddress:
    """An address of /proc/net/tcp{,6}: 32-bit words in host (little-endian) order."""
    raw = bytes.fromhex(hexaddr)
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, len(raw), 4))
    return ipaddress.ip_address(words)


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except FileNotFoundError:  # closed since the listing: not a socket we look for
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table in ("tcp", "tcp6"):
        lines = Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]
        for line in lines:
            cols = line.split()
            local, state, inode = cols[1], cols[3], cols[9]
            if state == LISTEN and inode in inodes:
                addr, port = local.split(":")
                out.append((str(_hex_address(addr)), int(port, 16)))
    return out


def test_proc_address_decoding():
    assert str(_hex_address("0100007F")) == "127.0.0.1"
    assert str(_hex_address("00000000000000000000000001000000")) == "::1"
    assert str(_hex_address("00000000")) == "0.0.0.0"


def test_live_view_listens_on_loopback_only(capsys):
    live = viz.start_live_view()  # what hic-run --viz calls
    try:
        socks = listening_sockets(live.proc.pid)
        web = [a for a, p in socks if p == live.port]
        assert "127.0.0.1" in web  # the page is served ...
        assert socks and all(ipaddress.ip_address(a).is_loopback for a, _ in socks), socks
        assert "warning" not in capsys.readouterr().err
    finally:
        live.close()


def test_viz_host_opts_in_to_every_interface_with_a_warning(capsys):
    live = viz.start_live_view(host="0.0.0.0")
    try:
        socks = listening_sockets(live.proc.pid)
        assert ("0.0.0.0", live.port) in socks
        # the ZeroMQ socket that drives the scene stays on loopback
        assert all(ipaddress.ip_address(a).is_loopback for a, p in socks if p != live.port)
        err = capsys.readouterr().err
        assert "reachable from the network" in err and len(err.strip().splitlines()) == 1
    finally:
        live.close()


def test_viz_host_that_is_not_ours_is_a_clear_error():
    with pytest.raises(viz.VizError, match="not an address of this machine"):
        viz.LiveView(host="192.0.2.1")  # TEST-NET-1: never an address of this machine


# --- Dask over TLS ---------------------------------------------------------------

SMALL = {
    "name": "tls_small",
    "config": str(PAPER),
    "overrides": {"simulation.duration": 0.2},
    "parameters": [{"key": "wall.Ke1", "values": [1.0e4, 2.0e4]}],
}


def test_sweep_over_tls_equals_the_local_run(tmp_path):
    import distributed
    from distributed import Security

    (tmp_path / "s.yaml").write_text(yaml.safe_dump(SMALL))
    assert sweep_main([str(tmp_path / "s.yaml"), "--out", str(tmp_path / "local"),
                       "--workers", "1", "--no-progress", "--no-figure"]) == 0
    sec = Security.temporary()
    # the CLI takes files: write the temporary certificate and key out
    pem = {}
    for name, text in (("ca", sec.tls_ca_file), ("cert", sec.tls_client_cert),
                       ("key", sec.tls_client_key)):
        pem[name] = tmp_path / f"{name}.pem"
        pem[name].write_text(text)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  protocol="tls://", host="127.0.0.1", security=sec,
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tls://")
        # without the TLS files: one line that says what to set, nothing written
        with pytest.raises(ConfigError, match="no TLS files are set: pass --tls-ca-file"):
            connect(address)
        code = sweep_main([str(tmp_path / "s.yaml"), "--out", str(tmp_path / "tls"),
                           "--scheduler", address, "--tls-ca-file", str(pem["ca"]),
                           "--tls-cert", str(pem["cert"]), "--tls-key", str(pem["key"]),
                           "--no-progress", "--no-figure"])
    assert code == 0
    a, b = _read_csv(tmp_path / "local" / "results.csv"), _read_csv(tmp_path / "tls" /
                                                                      "results.csv")
    strip = [{k: v for k, v in r.items() if k != "wall_s"} for r in a]
    assert strip == [{k: v for k, v in r.items() if k != "wall_s"} for r in b]
    assert len(b) == 2 * 2
    meta = json.loads((tmp_path / "tls" / "meta.json").read_text())
    assert meta["executor"]["tls"] is True and meta["executor"]["scheduler"] == address


def test_tls_errors_are_one_line(tmp_path, capsys):
    # a tls:// address and no files: what to set, before anything is written
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(SMALL))
    out = tmp_path / "o"
    assert sweep_main([str(tmp_path / "s.yaml"), "--out", str(out),
                       "--scheduler", "tls://127.0.0.1:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "no TLS files are set" in err and len(err.splitlines()) == 1
    assert not out.exists() and not out.with_name("o.partial").exists()
    with pytest.raises(ConfigError, match="--tls-key.*needs all three"):
        security_from_files(str(tmp_path / "s.yaml"), str(tmp_path / "s.yaml"), None)
    with pytest.raises(ConfigError, match="--tls-ca-file: no such file"):
        security_from_files(str(tmp_path / "nope.pem"), str(tmp_path / "s.yaml"),
                            str(tmp_path / "s.yaml"))
    assert sweep_main([str(tmp_path / "s.yaml"), "--out", str(out),
                       "--tls-ca-file", "x"]) == 2
    assert "only apply with --scheduler" in capsys.readouterr().err
    # files given, but the address is plain tcp://: refused rather than sent in the clear
    sec = security_from_files(*(str(tmp_path / "s.yaml"),) * 3)
    with pytest.raises(ConfigError, match="is not a tls:// address"):
        connect("tcp://127.0.0.1:1", sec)
