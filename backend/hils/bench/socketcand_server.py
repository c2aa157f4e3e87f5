"""A socketcand-protocol TCP server on loopback acting as a CAN bus hub (rawmode subset).

Clients connect exactly as to a real socketcand daemon (python-can's ``socketcand`` interface,
the project's ``hils_socketcand`` bus, a hand-written client); the records are those of
``socketcand_wire`` (classic ``send``/``frame`` and CAN FD ``fdsend``/``fdframe``)::

    server: < hi >            client: < auth worker 3f9a... >     (only with a secret file)
    server: < ok >            client: < open vcan0 >
    server: < ok >            client: < rawmode >
    server: < ok >            then frames both ways (the hub timestamps them).

Every frame a client sends is delivered to every *other* client that opened the same channel
(a broadcast medium like CAN; never echoed to the sender). ``< echo >`` is answered in every
state after authentication; unknown commands get ``< error ... >`` before rawmode and are
counted and ignored in rawmode (python-can would turn an unexpected ``< error >`` into an
exception). Forwarded: standard (3 hex digits) and extended (8 hex digits) data frames of 0..8
bytes, and CAN FD frames of 0..8, 12, 16, 20, 24, 32, 48 or 64 bytes (FD flags: 0x01 bit rate
switch, 0x02 error state indicator). The hub does not emulate bit timing, arbitration or bus
load (``busload.py`` computes what the real bus would carry).

Authentication: started with a secret file (``bench_secrets``; ``--secret-file``), the hub
accepts only clients that send ``< auth NODE TOKEN >`` as their first command, with a node
named in the file's ``hub`` table and its token (compared with ``hmac.compare_digest``), and at
most one live connection per node. A listen-only node (``bench_secrets.LISTEN_ONLY_NODES``:
``monitor``, a bus trace tool) receives every frame; what it sends is dropped and counted
(``refused_listen_only``). A client that sends anything else first, a wrong token, an
unknown node, a second connection of a node already connected, or nothing within
``AUTH_TIMEOUT_S`` gets ``< error ... >`` and is closed; it never sees or injects a frame. Each
refusal is counted in ``stats()`` (``refused_unauthenticated``, ``refused_bad_token``,
``refused_duplicate_node``). Without a secret file the hub is open (tests of third-party
clients; bind it to an ephemeral port).

Design: one selector thread owns every socket (non-blocking, TCP_NODELAY). The records of all
frames found in one read from a sender are formatted once and written to each receiver with
ONE ``send`` (the worker's two commands of a period reach the bench in one segment). A receiver
whose socket buffer is full gets the rest queued (up to ``max_pending_bytes``, whole records
only; beyond that its frames are dropped and counted, like a CAN controller overrun), so one
stalled client never stalls the bus. A client that disconnects, abruptly or not, is removed.

python-can 4.6.1 quirks: it reads 1,024 bytes at a time and logs a WARNING for every record
split across two reads, so every record is padded to a multiple of 64 bytes
(``socketcand_wire.pad``). Its handshake compares the whole first read after ``< rawmode >``
with ``< ok >``, so a client joins the bus (receives frames) only ``settle_s`` after its
``< ok >``, as a node joining a CAN bus misses earlier frames.

Local nodes can also connect over a Unix socket (``unix_path``/``--unix-socket``, mode 0600,
the same protocol and authentication): a send to a sleeping receiver costs about half of one
over TCP loopback (measured here: 13 against 25 us), and a period has four of them.

Standalone: ``python -m hils.bench.socketcand_server --port 29536 [--secret-file F]
[--unix-socket PATH]``.
"""

from __future__ import annotations

import argparse
import contextlib
import hmac
import ipaddress
import os
import selectors
import signal
import socket
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Any

from .bench_secrets import LISTEN_ONLY_NODES
from .socketcand_wire import format_frame, parse_fdsend, parse_send

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 29536  # socketcand's default port
JOIN_SETTLE_S = 0.020  # rawmode < ok > -> first frame delivered (python-can handshake, above)
MAX_PENDING_BYTES = 65536  # hub queue per receiver: 1,024 records, 0.25 s of 4 frames/ms
SEND_BUFFER_BYTES = 32768  # SO_SNDBUF per client (the kernel doubles it): 1,024 more records
RECV_BYTES = 65536  # one read; a send command is ~45 bytes
MAX_COMMAND_BYTES = 512  # an unterminated command longer than this is discarded
AUTH_TIMEOUT_S = 5.0  # a connection that has not authenticated by then is closed
SWEEP_INTERVAL_S = 0.5  # selector wake-up to close connections past AUTH_TIMEOUT_S
POLL_INTERVAL_S = 0.001  # wait_for_clients polling
NS_PER_S = 1_000_000_000
STOP_TIMEOUT_S = 2.0

_HI = b"< hi >"
_OK = b"< ok >"
_ECHO = b"< echo >"

# client states
_AUTH, _NO_BUS, _BCM, _RAW = "auth", "no_bus", "bcm", "raw"


def check_loopback(host: str) -> str:
    """The IPv4 address to bind for ``host``; ValueError unless it is a loopback address."""
    addr = DEFAULT_HOST if host == "localhost" else host
    try:
        ip = ipaddress.IPv4Address(addr)
    except ValueError:
        raise ValueError(f"hub host must be an IPv4 loopback address (got {host!r})") from None
    if not ip.is_loopback:
        raise ValueError(f"hub refuses to bind a non-loopback address (got {host!r})")
    return addr


def _unix_listener(path: Path) -> socket.socket:
    """A listening Unix socket at ``path``, mode 0600 (a stale socket file is replaced)."""
    if path.is_socket():
        path.unlink()
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    old = os.umask(0o177)  # the socket file is created 0600: no window for other users
    try:
        s.bind(str(path))
    finally:
        os.umask(old)
    s.listen()
    s.setblocking(False)
    return s


class _Client:
    __slots__ = ("channel", "inbuf", "live_at_ns", "node", "opened_ns", "outbuf", "sock", "state")

    def __init__(self, sock: socket.socket, state: str) -> None:
        self.sock = sock
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.state = state
        self.channel: str | None = None
        self.node: str | None = None
        self.opened_ns = time.monotonic_ns()
        self.live_at_ns = 0  # receives frames from this monotonic time on (rawmode only)


class SocketcandHub:
    """CAN hub speaking the socketcand rawmode protocol on a loopback TCP port.

    ``start()`` binds (``port=0``: an ephemeral port, read ``.port`` afterwards) and runs the
    selector thread; ``stop()`` closes every socket. Also a context manager. ``secrets``
    (``bench_secrets.BenchSecrets``) switches authentication on (module docstring).
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = 0,
        settle_s: float = JOIN_SETTLE_S,
        max_pending_bytes: int = MAX_PENDING_BYTES,
        secrets: Any = None,
        auth_timeout_s: float = AUTH_TIMEOUT_S,
        unix_path: str | Path | None = None,
    ) -> None:
        self.host = check_loopback(host)
        self.unix_path = Path(unix_path) if unix_path is not None else None
        self._requested_port = port
        self._settle_ns = int(settle_s * NS_PER_S)
        self._max_pending = max_pending_bytes
        self._tokens: dict[str, bytes] | None = (
            None if secrets is None else {n: t.encode() for n, t in secrets.hub.items()}
        )
        self._auth_timeout_ns = int(auth_timeout_s * NS_PER_S)
        self._port: int | None = None
        self._listener: socket.socket | None = None
        self._unix_listener: socket.socket | None = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._sel: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._clients: set[_Client] = set()
        self._nodes: dict[str, _Client] = {}
        self._channels: dict[str, tuple[_Client, ...]] = {}
        self._out: list[bytes] = []  # records of the read being handled
        self._now_ns = 0  # wall-clock time of that read
        self._counters = dict.fromkeys(
            (
                "connections",
                "disconnects",
                "frames_in",
                "frames_out",
                "dropped",
                "bad_commands",
                "refused_unauthenticated",
                "refused_bad_token",
                "refused_duplicate_node",
                "refused_listen_only",
            ),
            0,
        )

    # ---------------------------------------------------------------- lifecycle
    @property
    def port(self) -> int:
        if self._port is None:
            raise RuntimeError("hub not started")
        return self._port

    def start(self) -> SocketcandHub:
        if self._thread is not None:
            raise RuntimeError("hub already started")
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        listener.bind((self.host, self._requested_port))
        listener.listen()
        listener.setblocking(False)
        self._listener = listener
        self._port = listener.getsockname()[1]
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(listener, selectors.EVENT_READ, "listen")
        if self.unix_path is not None:
            self._unix_listener = _unix_listener(self.unix_path)
            self._sel.register(self._unix_listener, selectors.EVENT_READ, "listen-unix")
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._thread = threading.Thread(target=self._run, name="socketcand-hub", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        if self._thread is None:
            return
        self._stopping = True
        assert self._wake_w is not None
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        self._thread.join(timeout_s)
        self._thread = None

    def __enter__(self) -> SocketcandHub:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    # ---------------------------------------------------------------- observation
    def live_clients(self, channel: str | None = None) -> int:
        """Clients in rawmode past their settle time (on ``channel``, or on any)."""
        now = time.monotonic_ns()
        groups = [self._channels.get(channel, ())] if channel else list(self._channels.values())
        return sum(1 for g in groups for c in g if c.state == _RAW and c.live_at_ns <= now)

    def wait_for_clients(
        self, count: int, channel: str | None = None, timeout_s: float = 5.0
    ) -> bool:
        """True once at least ``count`` clients receive frames; False after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while self.live_clients(channel) < count:
            if time.monotonic() > deadline:
                return False
            time.sleep(POLL_INTERVAL_S)
        return True

    def nodes(self) -> list[str]:
        """Authenticated nodes connected now."""
        return sorted(self._nodes)

    def stats(self) -> dict[str, int]:
        """Totals: connections, disconnects, frames_in/out, dropped, bad_commands, the three
        refusal counts, and the clients connected now."""
        return dict(self._counters, clients=len(self._clients))

    # ---------------------------------------------------------------- selector thread
    def _run(self) -> None:
        assert self._sel is not None
        timeout = SWEEP_INTERVAL_S if self._tokens is not None else None
        try:
            while not self._stopping:
                for key, mask in self._sel.select(timeout):
                    tag = key.data
                    if tag == "listen":
                        self._accept(self._listener)
                    elif tag == "listen-unix":
                        self._accept(self._unix_listener)
                    elif tag == "wake":
                        self._drain_wake()
                    else:
                        if mask & selectors.EVENT_READ and tag in self._clients:
                            self._on_readable(tag)
                        if mask & selectors.EVENT_WRITE and tag in self._clients:
                            self._on_writable(tag)
                if timeout is not None:
                    self._sweep_unauthenticated()
        finally:
            for c in list(self._clients):
                self._close(c, count=False)
            for s in (self._listener, self._unix_listener, self._wake_r, self._wake_w):
                if s is not None:
                    s.close()
            if self._unix_listener is not None and self.unix_path is not None:
                with contextlib.suppress(OSError):
                    self.unix_path.unlink()
            self._sel.close()

    def _drain_wake(self) -> None:
        assert self._wake_r is not None
        with contextlib.suppress(OSError):
            self._wake_r.recv(RECV_BYTES)

    def _sweep_unauthenticated(self) -> None:
        now = time.monotonic_ns()
        for c in [c for c in self._clients if c.state == _AUTH]:
            if now - c.opened_ns > self._auth_timeout_ns:
                self._refuse(c, "refused_unauthenticated", b"authentication timed out")

    def _accept(self, listener: socket.socket | None) -> None:
        assert listener is not None and self._sel is not None
        while True:
            try:
                sock, _ = listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. a connection reset before accept: nothing to serve
            sock.setblocking(False)
            if sock.family == socket.AF_INET:
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
            c = _Client(sock, _AUTH if self._tokens is not None else _NO_BUS)
            self._clients.add(c)
            self._counters["connections"] += 1
            self._sel.register(sock, selectors.EVENT_READ, c)
            self._send(c, _HI)

    def _close(self, c: _Client, count: bool = True) -> None:
        if c not in self._clients:
            return
        self._clients.discard(c)
        if c.node is not None and self._nodes.get(c.node) is c:
            del self._nodes[c.node]
        if c.channel is not None:
            self._channels[c.channel] = tuple(x for x in self._channels[c.channel] if x is not c)
        assert self._sel is not None
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(c.sock)
        c.sock.close()
        if count:
            self._counters["disconnects"] += 1

    def _refuse(self, c: _Client, counter: str, reason: bytes) -> None:
        """``< error reason >``, close, count (never a frame to or from ``c``)."""
        self._counters[counter] += 1
        with contextlib.suppress(OSError):
            c.sock.send(b"< error " + reason + b" >")
        self._close(c)

    def _on_readable(self, c: _Client) -> None:
        try:
            data = c.sock.recv(RECV_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""  # connection reset: same as an orderly close
        if not data:
            self._close(c)
            return
        buf = c.inbuf
        buf += data
        pos = 0
        out = self._out
        self._now_ns = time.time_ns()  # the frames' timestamp: when their segment arrived
        while c in self._clients:
            start = buf.find(b"<", pos)
            if start < 0:
                pos = len(buf)  # no command starts in the rest: garbage
                break
            end = buf.find(b">", start)
            if end < 0:
                pos = start
                if len(buf) - start > MAX_COMMAND_BYTES:
                    self._counters["bad_commands"] += 1
                    pos = len(buf)
                break
            self._on_command(c, buf[start + 1 : end].split())
            pos = end + 1
        del buf[:pos]
        if out:
            if c.node in LISTEN_ONLY_NODES:
                self._counters["refused_listen_only"] += len(out)
            elif c in self._clients:
                self._forward(c, out)
            out.clear()

    def _on_command(self, c: _Client, tokens: list[bytearray]) -> None:
        word = tokens[0] if tokens else b""
        if c.state == _RAW and word == b"send":
            frame = parse_send(tokens)
            if frame is None:
                self._counters["bad_commands"] += 1
            else:
                self._out.append(format_frame(*frame, self._now_ns))
        elif c.state == _RAW and word == b"fdsend":
            fd = parse_fdsend(tokens)
            if fd is None:
                self._counters["bad_commands"] += 1
            else:
                can_id, extended, flags, data = fd
                self._out.append(format_frame(can_id, extended, data, self._now_ns, flags))
        elif c.state == _AUTH:
            self._on_auth(c, tokens)
        elif word == b"echo" and len(tokens) == 1:
            self._send(c, _ECHO)
        elif c.state == _NO_BUS and word == b"open" and len(tokens) == 2:
            c.channel = tokens[1].decode("ascii", "replace")
            self._channels[c.channel] = (*self._channels.get(c.channel, ()), c)
            c.state = _BCM
            self._send(c, _OK)
        elif c.state == _BCM and word == b"rawmode" and len(tokens) == 1:
            c.state = _RAW
            c.live_at_ns = time.monotonic_ns() + self._settle_ns
            self._send(c, _OK)
        else:
            self._counters["bad_commands"] += 1
            if c.state != _RAW:
                self._send(c, b"< error unsupported command in state " + c.state.encode() + b" >")

    def _on_auth(self, c: _Client, tokens: list[bytearray]) -> None:
        assert self._tokens is not None
        if len(tokens) != 3 or tokens[0] != b"auth":
            self._refuse(c, "refused_unauthenticated", b"authentication required")
            return
        node = tokens[1].decode("ascii", "replace")
        expected = self._tokens.get(node)
        # compare in constant time, against a dummy of the same kind for an unknown node
        ok = hmac.compare_digest(bytes(tokens[2]), expected or b"\x00" * 64) and expected
        if not ok:
            self._refuse(c, "refused_bad_token", b"authentication failed")
            return
        if node in self._nodes:
            self._refuse(c, "refused_duplicate_node", b"node " + tokens[1] + b" already connected")
            return
        c.node = node
        self._nodes[node] = c
        c.state = _NO_BUS
        self._send(c, _OK)

    def _forward(self, sender: _Client, records: list[bytes]) -> None:
        """Deliver the records of one read to every other live client of the channel."""
        n = len(records)
        self._counters["frames_in"] += n
        assert sender.channel is not None
        blob = records[0] if n == 1 else b"".join(records)
        now = time.monotonic_ns()
        for c in self._channels[sender.channel]:
            if c is sender or c.state != _RAW or c.live_at_ns > now:
                continue
            if not c.outbuf and self._send(c, blob):
                self._counters["frames_out"] += n
            else:
                for rec in records:  # queue whole records while they fit
                    if c in self._clients and self._send(c, rec):
                        self._counters["frames_out"] += 1

    def _send(self, c: _Client, line: bytes) -> bool:
        """Write or queue ``line`` for ``c``; False when dropped (queue full or client gone)."""
        if c.outbuf:
            if len(c.outbuf) + len(line) > self._max_pending:
                self._counters["dropped"] += 1
                return False
            c.outbuf += line
            return True
        try:
            n = c.sock.send(line)
        except (BlockingIOError, InterruptedError):
            n = 0
        except OSError:
            self._close(c)
            return False
        if n < len(line):
            c.outbuf += line[n:]
            assert self._sel is not None
            self._sel.modify(c.sock, selectors.EVENT_READ | selectors.EVENT_WRITE, c)
        return True

    def _on_writable(self, c: _Client) -> None:
        try:
            n = c.sock.send(c.outbuf)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._close(c)
            return
        del c.outbuf[:n]
        if not c.outbuf:
            assert self._sel is not None
            self._sel.modify(c.sock, selectors.EVENT_READ, c)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m hils.bench.socketcand_server",
        description="socketcand-protocol CAN hub on a loopback TCP port",
    )
    parser.add_argument("--host", default=DEFAULT_HOST, help="loopback address to bind")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (0: any free)")
    parser.add_argument(
        "--fifo-priority", type=int, default=0, help="SCHED_FIFO priority where permitted (0: none)"
    )
    parser.add_argument(
        "--unix-socket",
        type=Path,
        default=None,
        help="also listen on this Unix socket (mode 0600; cheaper than TCP for local nodes)",
    )
    parser.add_argument(
        "--secret-file",
        type=Path,
        default=None,
        help="bench secret file (JSON, mode 0600): only its hub nodes may connect",
    )
    args = parser.parse_args(argv)
    secrets = None
    if args.secret_file is not None:
        from .bench_secrets import SecretFileError, load_secret_file

        try:
            secrets = load_secret_file(args.secret_file)
        except SecretFileError as exc:
            parser.error(str(exc))
    if args.fifo_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo_priority))
        except (OSError, AttributeError) as exc:
            print(f"SCHED_FIFO refused: {exc}", flush=True)
    try:
        hub = SocketcandHub(
            args.host, args.port, secrets=secrets, unix_path=args.unix_socket
        ).start()
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    mode = f"nodes {', '.join(sorted(secrets.hub))}" if secrets else "open, no authentication"
    unix = f" and {hub.unix_path}" if hub.unix_path else ""
    print(f"socketcand hub listening on {hub.host}:{hub.port}{unix} ({mode})", flush=True)
    done.wait()
    hub.stop()
    print(f"socketcand hub stopped: {hub.stats()}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
