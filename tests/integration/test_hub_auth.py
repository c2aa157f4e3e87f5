"""Authenticated nodes at the socketcand hub, the secret file, and the link's behaviour when the
hub goes away (BenchLinkLost turned into ``BenchLink.lost``, nothing raised into the loop).

Every refused client is a plain TCP client or python-can: it must never see a frame of the bus
nor get one onto it.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import can
import pytest

from hils.bench import protocol as p
from hils.bench.bench_link import BenchLink
from hils.bench.bench_secrets import (
    SecretFileError,
    generate_secrets,
    load_secret_file,
    write_secret_file,
)
from hils.bench.bus import open_bus
from hils.bench.settings import load_bench
from hils.bench.socketcand_client import BenchLinkLost, HilsSocketcandBus
from hils.bench.socketcand_server import SocketcandHub

RECV_S = 2.0
QUIET_S = 0.2
SESSION = 0x4242


@pytest.fixture
def secret_file(tmp_path):
    path = tmp_path / "bench-secrets.json"
    write_secret_file(path)
    return path


@pytest.fixture
def hub(secret_file):
    h = SocketcandHub(secrets=load_secret_file(secret_file), auth_timeout_s=0.5).start()
    yield h
    h.stop()


def _node(hub, secret_file, node):
    return HilsSocketcandBus(port=hub.port, node=node, secret_file=secret_file)


def _raw(port: int) -> socket.socket:
    s = socket.create_connection(("127.0.0.1", port))
    s.settimeout(RECV_S)
    assert s.recv(64) == b"< hi >"
    return s


def _read_all(s: socket.socket, quiet_s: float = QUIET_S) -> bytes:
    s.settimeout(quiet_s)
    out = b""
    try:
        while chunk := s.recv(4096):
            out += chunk
    except (TimeoutError, ConnectionResetError):
        pass
    return out


def _frame(k: int) -> can.Message:
    return can.Message(arbitration_id=0x102, is_extended_id=False, data=bytes([k] * 8))


def test_refused_clients_never_see_or_inject_frames(hub, secret_file):
    worker = _node(hub, secret_file, "worker")
    bench = _node(hub, secret_file, "bench")
    tokens = json.loads(secret_file.read_text())["hub"]
    attempts = {
        "no auth": b"< open vcan0 >< rawmode >< send 102 1 ff >",
        "wrong token": b"< auth worker " + b"0" * 64 + b" >< open vcan0 >< rawmode >",
        "unknown node": b"< auth console " + tokens["worker"].encode() + b" >< open vcan0 >",
        "other node's token": b"< auth worker " + tokens["bench"].encode() + b" >",
    }
    replies = {}
    socks = []
    try:
        assert hub.wait_for_clients(2, "vcan0")
        for name, lines in attempts.items():
            s = _raw(hub.port)
            s.sendall(lines)
            socks.append((name, s))
        for k in range(20):  # traffic the refused clients must not see
            worker.send(_frame(k))
        for name, s in socks:
            replies[name] = _read_all(s)
        assert replies["no auth"] == b"< error authentication required >"
        for name in ("wrong token", "unknown node", "other node's token"):
            assert replies[name] == b"< error authentication failed >", name
        got = [bench.recv(RECV_S) for _ in range(20)]
        assert [m.data[0] for m in got] == list(range(20))
        assert bench.recv(QUIET_S) is None  # the "no auth" client's send never arrived
        st = hub.stats()
        assert st["refused_unauthenticated"] == 1 and st["refused_bad_token"] == 3
        assert hub.nodes() == ["bench", "worker"]
        # python-can's stock client has no authentication: refused at its handshake
        with pytest.raises(can.CanError, match="authentication required"):
            can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=hub.port)
        # and so is the project's client without a token
        with pytest.raises(can.CanError, match="authentication required"):
            HilsSocketcandBus(port=hub.port)
        assert hub.stats()["refused_unauthenticated"] == 3
    finally:
        for _, s in socks:
            s.close()
        worker.shutdown()
        bench.shutdown()


def test_one_live_connection_per_node(hub, secret_file):
    worker = _node(hub, secret_file, "worker")
    try:
        with pytest.raises(can.CanError, match="node worker already connected"):
            _node(hub, secret_file, "worker")
        assert hub.stats()["refused_duplicate_node"] == 1
    finally:
        worker.shutdown()
    deadline = time.monotonic() + RECV_S
    while "worker" in hub.nodes() and time.monotonic() < deadline:
        time.sleep(0.01)
    second = _node(hub, secret_file, "worker")  # the node is free again once the first left
    second.shutdown()


def test_the_monitor_node_hears_the_bus_and_cannot_talk_on_it(hub, secret_file):
    worker, bench, monitor = (_node(hub, secret_file, n) for n in ("worker", "bench", "monitor"))
    try:
        time.sleep(QUIET_S)  # past the hub's settle time for new receivers
        worker.send(can.Message(arbitration_id=0x101, data=b"\x01" * 8, is_extended_id=False))
        heard = monitor.recv(RECV_S)
        assert heard is not None and heard.arbitration_id == 0x101
        assert bench.recv(RECV_S) is not None
        for _ in range(5):
            monitor.send(can.Message(arbitration_id=0x102, data=b"\x02" * 8, is_extended_id=False))
        assert bench.recv(QUIET_S) is None and worker.recv(QUIET_S) is None
        assert hub.stats()["refused_listen_only"] == 5
    finally:
        for b in (worker, bench, monitor):
            b.shutdown()


def test_silent_connection_is_closed_after_the_auth_timeout(hub):
    s = _raw(hub.port)
    t0 = time.monotonic()
    assert _read_all(s, quiet_s=3.0) == b"< error authentication timed out >"
    assert 0.4 < time.monotonic() - t0 < 2.5
    assert hub.stats()["refused_unauthenticated"] == 1


def test_secret_file_checks(tmp_path):
    path = tmp_path / "s.json"
    written = write_secret_file(path)
    assert (os.stat(path).st_mode & 0o777) == 0o600
    assert load_secret_file(path) == written
    assert set(written.hub) == {"worker", "bench", "monitor"} and len(written.control) == 64
    os.chmod(path, 0o644)
    with pytest.raises(SecretFileError, match="0644: must be 0600"):
        load_secret_file(path)
    bad = tmp_path / "bad.json"
    for doc, field in (
        ({"version": 2, "hub": {"worker": "ab" * 16}, "control": "ab" * 16}, "version"),
        ({"version": 1, "hub": {"worker": "xyz"}, "control": "ab" * 16}, "hub.worker"),
        ({"version": 1, "hub": {"worker": "ab" * 4}, "control": "ab" * 16}, "hub.worker"),
        ({"version": 1, "hub": {}, "control": "ab" * 16}, "hub"),
        ({"version": 1, "hub": {"worker": "ab" * 16}}, "control"),
        ({"version": 1, "hub": {"worker": "ab" * 16}, "control": "ab" * 16, "x": 1}, "x"),
    ):
        bad.unlink(missing_ok=True)
        fd = os.open(bad, os.O_WRONLY | os.O_CREAT, 0o600)
        os.write(fd, json.dumps(doc).encode())
        os.close(fd)
        with pytest.raises(SecretFileError, match=field):
            load_secret_file(bad)
    # the hub refuses to start on a readable file
    proc = subprocess.run(
        [sys.executable, "-m", "hils.bench.socketcand_server", "--secret-file", str(path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode != 0 and "must be 0600" in proc.stderr


def test_open_bus_authenticates_from_the_bench_file(hub, secret_file):
    settings = load_bench("virtual-bench").bus
    worker = open_bus(settings, port=hub.port, secret_file=secret_file, node="worker")
    bench = open_bus(settings, port=hub.port, secret_file=str(secret_file), node="bench")
    try:
        assert isinstance(worker, HilsSocketcandBus) and worker.node == "worker"
        assert hub.wait_for_clients(2, "vcan0")
        worker.send(_frame(7))
        assert bench.recv(RECV_S).data == bytes([7] * 8)
        token = generate_secrets().hub["bench"]  # a token of another bench instance
        with pytest.raises(can.CanError, match="authentication failed"):
            open_bus(settings, port=hub.port, node="bench", token=token)
    finally:
        worker.shutdown()
        bench.shutdown()


def test_lost_hub_sets_link_lost_and_raises_nothing_into_the_loop(secret_file):
    """A BenchLink on the lean path: the hub dies mid-run; every loop method keeps working."""
    settings = load_bench("virtual-bench")
    db = p.load_database(settings.dbc_path)
    hub = SocketcandHub(secrets=load_secret_file(secret_file)).start()
    worker = open_bus(settings.bus, port=hub.port, secret_file=secret_file, node="worker")
    bench = open_bus(settings.bus, port=hub.port, secret_file=secret_file, node="bench")
    try:
        link = BenchLink(worker, settings, SESSION)
        assert hub.wait_for_clients(2, "vcan0")
        rx = p.Receiver(db, p.COMMAND_MESSAGES, session=SESSION)
        fb = [p.Transmitter(db, n, SESSION) for n in (p.INVERTER_FEEDBACK, p.DYNO_FEEDBACK)]
        for k in range(5):
            link.send_commands(10.0 + k, 100.0, True, 0)
            cmds = [bench.recv(RECV_S) for _ in range(2)]
            got = [rx.accept(m) for m in cmds]
            assert got[0] == (
                p.HILS_INVERTER_CMD,
                {"SpeedTarget": 10.0 + k, "Enable": 1, "Mode": 1},
            )
            echo = cmds[1].data[6] & 0x0F
            common = {"Ready": 1, "Enabled": 1, "Fault": 0, "FaultCode": 0, "CommandEcho": echo}
            bench.send(fb[0].frame({"SpeedMeasured": 20.0 + k, **common}))
            bench.send(fb[1].frame({"TorqueMeasured": 99.5, **common}))
            link.receive_until(time.monotonic_ns() + 200_000_000)
        assert link.speed_measured_rad_per_s == pytest.approx(24.0)
        assert link.round_trip_us.count == 5 and link.lost is None
        hub.stop()  # the bus is gone
        for _ in range(3):  # nothing raises; lost takes the cause
            link.receive_until(time.monotonic_ns() + 50_000_000)
            link.poll()
            link.send_commands(0.0, 0.0, False, 0)
            link.send_heartbeat_if_due(5, time.monotonic_ns())
        assert link.lost and "bench link lost" in link.lost
        assert link.counters()["link_lost"] == 1
        assert not link.link_alive(time.monotonic_ns())
        assert link.feedback_age_s(time.monotonic_ns()) > 0.0
        with pytest.raises(BenchLinkLost):
            worker.send(_frame(1))  # the bus itself keeps saying so
    finally:
        hub.stop()
        worker.shutdown()
        bench.shutdown()


def test_unix_socket_nodes_share_the_bus_with_tcp_nodes(tmp_path, secret_file):
    path = tmp_path / "hub.sock"
    hub = SocketcandHub(secrets=load_secret_file(secret_file), unix_path=path).start()
    try:
        assert path.is_socket() and (os.stat(path).st_mode & 0o777) == 0o600
        worker = HilsSocketcandBus(unix_path=path, node="worker", secret_file=secret_file)
        bench = _node(hub, secret_file, "bench")  # over TCP
        try:
            assert hub.wait_for_clients(2, "vcan0")
            worker.send(_frame(3))
            assert bench.recv(RECV_S).data == bytes([3] * 8)
            bench.send(_frame(4))
            assert worker.recv(RECV_S).data == bytes([4] * 8)
            with pytest.raises(can.CanError, match="authentication required"):
                HilsSocketcandBus(unix_path=path)  # the Unix socket authenticates too
        finally:
            worker.shutdown()
            bench.shutdown()
    finally:
        hub.stop()
    assert not path.exists()  # removed when the hub stops
