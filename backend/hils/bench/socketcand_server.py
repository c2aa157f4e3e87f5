"""A socketcand-protocol TCP server on loopback acting as a CAN bus hub (rawmode subset).

python-can's ``socketcand`` interface connects to it exactly as to a real socketcand daemon::

    server: < hi >            client: < open vcan0 >
    server: < ok >            client: < rawmode >
    server: < ok >            then frames both ways:
    client: < send 101 8 c7 cf 3 0 0 0 3 7e >     (python-can: id %03X / %08X, dlc %X, bytes %x)
    server: < frame 101 1712345678.123456 C7CF03000000037E >   (id, sec.usec, bytes %02X)

Every frame a client sends is delivered to every *other* client that opened the same channel
(a broadcast medium like CAN; never echoed to the sender). ``< echo >`` is answered in every
state; unknown commands get ``< error ... >`` before rawmode and are counted and ignored in
rawmode (python-can would turn an unexpected ``< error >`` into an exception). Only standard
(3 hex digits) and extended (8 hex digits) data frames of 0..8 bytes are forwarded.

Design: one selector thread owns every socket (non-blocking, TCP_NODELAY): a frame is parsed
once, formatted once and written with one ``send`` per receiver straight from the read handler.
A receiver whose socket buffer is full gets the rest queued (up to ``max_pending_bytes``, whole
frames only; beyond that its frames are dropped and counted, like a CAN controller overrun),
so one stalled client never stalls the bus; with the kernel buffer (``SEND_BUFFER_BYTES``) a
receiver can lag ~2,000 frames (0.5 s of bench traffic), never see older ones. A client that
disconnects, abruptly or not, is removed; the hub keeps serving the others. The hub does not
emulate bus bandwidth or arbitration: frames go through as fast as TCP carries them.

python-can 4.6.1 quirks handled here (see also ``bus.py``):

* Its handshake reads once after ``< rawmode >`` and compares the whole read with ``< ok >``;
  a frame arriving in the same read makes the constructor raise. So a client joins the bus
  (receives frames) only ``settle_s`` after its ``< ok >``; frames sent on the bus meanwhile are
  not delivered to it, as a node joining a CAN bus misses earlier frames. ``wait_for_clients``
  tells when clients have joined.
* It reads 1,024 bytes at a time. Several frames in one read are fine, and a frame split
  across two reads is parsed correctly since python-can 4.3.0 (hardbyte/python-can#1700: a
  split frame lost its ``<`` and was discarded; the project requires python-can >= 4.6). But
  every split still logs the WARNING "Got incomplete message => waiting for more data", and
  with no logging configured Python prints each one to stderr: in a burst that is one line per
  ~20 frames. So the hub pads every frame message with spaces before the closing ``>`` to
  ``FRAME_RECORD_BYTES`` = 64 bytes, a divisor of 1,024: reads then end on frame boundaries
  (except after a partial write to a congested client). The padding is legal whitespace
  between tokens; python-can ignores it (its parser splits on the first three spaces).

Standalone: ``python -m hils.bench.socketcand_server --port 29536``.
"""

from __future__ import annotations

import argparse
import contextlib
import ipaddress
import os
import selectors
import signal
import socket
import threading
import time
from types import TracebackType

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 29536  # socketcand's default port
JOIN_SETTLE_S = 0.020  # rawmode < ok > -> first frame delivered (python-can handshake, above)
FRAME_RECORD_BYTES = 64  # frame message length after padding; divides python-can's 1,024-B read
MAX_PENDING_BYTES = 65536  # hub queue per receiver: 1,024 frames, 0.25 s of 4 frames/ms
SEND_BUFFER_BYTES = 32768  # SO_SNDBUF per client (the kernel doubles it): 1,024 more frames
RECV_BYTES = 65536  # one read; a frame command is ~45 bytes
MAX_COMMAND_BYTES = 256  # an unterminated command longer than this is discarded
MAX_DLC = 8  # classic CAN
MAX_STANDARD_ID = 0x7FF
MAX_EXTENDED_ID = 0x1FFFFFFF
STANDARD_ID_DIGITS = 3
EXTENDED_ID_DIGITS = 8
MAX_BYTE_DIGITS = 2
POLL_INTERVAL_S = 0.001  # wait_for_clients polling
NS_PER_US = 1000
US_PER_S = 1_000_000
NS_PER_S = 1_000_000_000
STOP_TIMEOUT_S = 2.0

_HI = b"< hi >"
_OK = b"< ok >"
_ECHO = b"< echo >"
_CLOSE = " >"

# client states
_NO_BUS, _BCM, _RAW = "no_bus", "bcm", "raw"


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


class _Client:
    __slots__ = ("channel", "inbuf", "live_at_ns", "outbuf", "sock", "state")

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        self.inbuf = bytearray()
        self.outbuf = bytearray()
        self.state = _NO_BUS
        self.channel: str | None = None
        self.live_at_ns = 0  # receives frames from this monotonic time on (rawmode only)


def _parse_send(tokens: list[bytearray]) -> tuple[int, bool, bytes] | None:
    """(id, extended, data) of ``send ID DLC B0 .. Bn``; None if malformed."""
    if len(tokens) < 3:
        return None
    id_text, dlc_text, byte_texts = tokens[1], tokens[2], tokens[3:]
    try:
        can_id = int(id_text, 16)
        dlc = int(dlc_text, 16)
        data = bytes(int(b, 16) for b in byte_texts)
    except ValueError:
        return None
    if not 0 <= dlc <= MAX_DLC or len(byte_texts) != dlc:
        return None
    if any(len(b) > MAX_BYTE_DIGITS for b in byte_texts):
        return None
    if len(id_text) == EXTENDED_ID_DIGITS and can_id <= MAX_EXTENDED_ID:
        return can_id, True, data
    if len(id_text) <= STANDARD_ID_DIGITS and can_id <= MAX_STANDARD_ID:
        return can_id, False, data
    return None


def format_frame(can_id: int, extended: bool, data: bytes, time_ns: int) -> bytes:
    """``< frame ID SEC.USEC DATA >`` as socketcand writes it, padded to ``FRAME_RECORD_BYTES``."""
    sec, usec = divmod(time_ns // NS_PER_US, US_PER_S)
    id_text = f"{can_id:08X}" if extended else f"{can_id:03X}"
    body = f"< frame {id_text} {sec}.{usec:06d} {data.hex().upper()}"
    return (body.ljust(FRAME_RECORD_BYTES - len(_CLOSE)) + _CLOSE).encode("ascii")


class SocketcandHub:
    """CAN hub speaking the socketcand rawmode protocol on a loopback TCP port.

    ``start()`` binds (``port=0``: an ephemeral port, read ``.port`` afterwards) and runs the
    selector thread; ``stop()`` closes every socket. Also a context manager.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = 0,
        settle_s: float = JOIN_SETTLE_S,
        max_pending_bytes: int = MAX_PENDING_BYTES,
    ) -> None:
        self.host = check_loopback(host)
        self._requested_port = port
        self._settle_ns = int(settle_s * NS_PER_S)
        self._max_pending = max_pending_bytes
        self._port: int | None = None
        self._listener: socket.socket | None = None
        self._wake_r: socket.socket | None = None
        self._wake_w: socket.socket | None = None
        self._sel: selectors.BaseSelector | None = None
        self._thread: threading.Thread | None = None
        self._stopping = False
        self._clients: set[_Client] = set()
        self._channels: dict[str, tuple[_Client, ...]] = {}
        self._counters = dict.fromkeys(
            ("connections", "disconnects", "frames_in", "frames_out", "dropped", "bad_commands"),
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

    def stats(self) -> dict[str, int]:
        """Totals: connections, disconnects, frames_in/out, dropped, bad_commands, clients."""
        return dict(self._counters, clients=len(self._clients))

    # ---------------------------------------------------------------- selector thread
    def _run(self) -> None:
        assert self._sel is not None
        try:
            while not self._stopping:
                for key, mask in self._sel.select():
                    tag = key.data
                    if tag == "listen":
                        self._accept()
                    elif tag == "wake":
                        self._drain_wake()
                    else:
                        if mask & selectors.EVENT_READ and tag in self._clients:
                            self._on_readable(tag)
                        if mask & selectors.EVENT_WRITE and tag in self._clients:
                            self._on_writable(tag)
        finally:
            for c in list(self._clients):
                self._close(c, count=False)
            for s in (self._listener, self._wake_r, self._wake_w):
                if s is not None:
                    s.close()
            self._sel.close()

    def _drain_wake(self) -> None:
        assert self._wake_r is not None
        with contextlib.suppress(OSError):
            self._wake_r.recv(RECV_BYTES)

    def _accept(self) -> None:
        assert self._listener is not None and self._sel is not None
        while True:
            try:
                sock, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. a connection reset before accept: nothing to serve
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SEND_BUFFER_BYTES)
            c = _Client(sock)
            self._clients.add(c)
            self._counters["connections"] += 1
            self._sel.register(sock, selectors.EVENT_READ, c)
            self._send(c, _HI)

    def _close(self, c: _Client, count: bool = True) -> None:
        if c not in self._clients:
            return
        self._clients.discard(c)
        if c.channel is not None:
            self._channels[c.channel] = tuple(x for x in self._channels[c.channel] if x is not c)
        assert self._sel is not None
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(c.sock)
        c.sock.close()
        if count:
            self._counters["disconnects"] += 1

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

    def _on_command(self, c: _Client, tokens: list[bytearray]) -> None:
        word = tokens[0] if tokens else b""
        if c.state == _RAW and word == b"send":
            frame = _parse_send(tokens)
            if frame is None:
                self._counters["bad_commands"] += 1
            else:
                self._forward(c, *frame)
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

    def _forward(self, sender: _Client, can_id: int, extended: bool, data: bytes) -> None:
        self._counters["frames_in"] += 1
        assert sender.channel is not None
        line = format_frame(can_id, extended, data, time.time_ns())
        now = time.monotonic_ns()
        for c in self._channels[sender.channel]:
            live = c is not sender and c.state == _RAW and c.live_at_ns <= now
            if live and self._send(c, line):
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
    args = parser.parse_args(argv)
    if args.fifo_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.fifo_priority))
        except (OSError, AttributeError) as exc:
            print(f"SCHED_FIFO refused: {exc}", flush=True)
    try:
        hub = SocketcandHub(args.host, args.port).start()
    except (ValueError, OSError) as exc:
        parser.error(str(exc))
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    print(f"socketcand hub listening on {hub.host}:{hub.port}", flush=True)
    done.wait()
    hub.stop()
    print(f"socketcand hub stopped: {hub.stats()}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
