"""The load generator of the live fan-out benchmark: N WebSocket viewers of ``/api/live`` in one
process (asyncio, the ``websockets`` client), driven over stdin/stdout by
``live_fanout_bench.py``, which starts several of these processes so that the load generator is
not the bottleneck.

    python -m tests.benchmarks.live_viewers --url ws://127.0.0.1:8000/api/live --token T \\
        --viewers 25 --format binary [--max-samples-per-s 120] [--cpus 0]

Each viewer connects with the bearer token (``?token=``), subscribes to the default signals
(``{"type": "subscribe", "signals": null, "format": ..., "max_samples_per_s": ...}``; today's
console ignores the two new fields and sends JSON), and counts what arrives. The process prints
one JSON line per event on stdout:

- ``{"event": "ready", "connected": n, "failed": m, "errors": [...]}`` once every viewer has its
  hello (or gave up connecting);
- after ``start`` on stdin: the measurement window begins (counts reset);
- after ``stop`` on stdin: ``{"event": "result", "window_s", "viewers": [per viewer: batches,
  rate_hz, rows_per_s, degraded_batches, gateway_reasons, p50_ms, p99_ms, max_ms, resyncs,
  seq_gaps, disconnected, close_code, text_batches, binary_batches], "latencies_ms": [every
  batch's latency in the window, all viewers]}``, then the viewers close and the process exits.

Latency of a batch = receipt wall time (``time.time()`` when the message is read) minus the
batch's ``server_time_s`` (the server's wall clock when it encoded the batch; same host, same
clock). A JSON text batch is not parsed whole (the browser does that; this measures the server):
``seq`` and ``server_time_s`` are read from the text (``text_batch_fields``). A binary batch's
header is decoded per the live stream's frame layout (``batch_header``):

    offset 0   4 bytes  magic b"HLB1"
    offset 4   uint32   H = length of the header in bytes (little-endian)
    offset 8   H bytes  header, UTF-8 JSON: {"type": "batch", "run_id", "seq", "server_time_s",
                        "pushed_time_s", "newest_push_s", "rows_in_batch", "stride", "rows": n,
                        "signals": [k names, "time_s" first], "gateway": {...} (optional)}
               zero bytes up to the next offset that is a multiple of 8
    then       float64[k] min, float64[k] max, float64[n] time_s,
               float32[n] per other signal, column after column in "signals" order
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import re
import struct
import sys
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple
from urllib.parse import urlencode

import numpy as np

MAGIC = b"HLB1"
PREFIX = struct.Struct("<4sI")  # magic, header length H [bytes]
ALIGN_BYTES = 8
CONNECT_TIMEOUT_S = 60.0
HANDSHAKES_AT_ONCE = 16  # per process: a burst of 500 handshakes is no viewer's behaviour


def batch_header(frame: bytes) -> dict[str, Any]:
    """The JSON header of a binary batch frame (``ValueError``: not such a frame)."""
    if len(frame) < PREFIX.size:
        raise ValueError(f"frame of {len(frame)} bytes: shorter than its prefix")
    magic, length = PREFIX.unpack_from(frame, 0)
    if magic != MAGIC:
        raise ValueError(f"magic {magic!r}, expected {MAGIC!r}")
    end = PREFIX.size + length
    if end > len(frame):
        raise ValueError(f"header of {length} bytes overruns the {len(frame)}-byte frame")
    header = json.loads(frame[PREFIX.size : end].decode("utf-8"))
    if not isinstance(header, dict):
        raise ValueError("the header is not a JSON object")
    return header


def data_offset(header_bytes: int) -> int:
    """Offset of the first float64 of a frame whose header has ``header_bytes`` bytes."""
    end = PREFIX.size + header_bytes
    return -(-end // ALIGN_BYTES) * ALIGN_BYTES


def batch_arrays(frame: bytes) -> tuple[dict[str, Any], dict[str, dict[str, float]], np.ndarray]:
    """A binary batch decoded whole: ``(header, {"min": {name: v}, "max": ...}, columns)``, the
    columns a ``(k, n)`` float64 array in ``header["signals"]`` order (time_s exactly, the others
    as sent: float32). Checks that the frame's length is the layout's."""
    header = batch_header(frame)
    names: list[str] = list(header["signals"])
    k, n = len(names), int(header["rows"])
    at = data_offset(PREFIX.unpack_from(frame, 0)[1])
    expected = at + 8 * (2 * k + n) + 4 * n * (k - 1)
    if len(frame) != expected:
        raise ValueError(f"frame of {len(frame)} bytes, the layout gives {expected}")
    lo = np.frombuffer(frame, "<f8", k, at)
    hi = np.frombuffer(frame, "<f8", k, at + 8 * k)
    cols = np.empty((k, n))
    cols[0] = np.frombuffer(frame, "<f8", n, at + 16 * k)
    rest = at + 8 * (2 * k + n)
    if k > 1:
        cols[1:] = np.frombuffer(frame, "<f4", n * (k - 1), rest).reshape(k - 1, n)
    bounds = {
        "min": dict(zip(names, lo.tolist(), strict=True)),
        "max": dict(zip(names, hi.tolist(), strict=True)),
    }
    return header, bounds, cols


def latency_s(header: dict[str, Any], receipt_s: float) -> float:
    """Receipt wall time minus the batch's ``server_time_s`` [s]."""
    return receipt_s - float(header["server_time_s"])


class BatchFields(NamedTuple):
    """What a viewer counts of a batch."""

    seq: int
    server_time_s: float  # the server's wall clock when it encoded the batch [s since the epoch]
    rows_in_batch: int  # rows that arrived before striding (merged ticks: all of theirs)
    degraded: bool  # a gateway's health says it fell behind (merges ticks)


def header_fields(header: dict[str, Any]) -> BatchFields:
    """The counted fields of a batch's header (binary) or whole message (JSON)."""
    gateway = header.get("gateway") or {}
    return BatchFields(int(header["seq"]), float(header["server_time_s"]),
                       int(header["rows_in_batch"]), bool(gateway.get("degraded")))  # fmt: skip


# pydantic's model_dump_json of a LiveBatch: compact, fields in the model's order
BATCH_PREFIX = re.compile(r'\{"type":"batch","run_id":"[^"]*","seq":(\d+),"server_time_s":([^,}]+)')
ROWS_IN_BATCH = re.compile(r'"rows_in_batch":(\d+)')
LOOK_AHEAD_CHARS = 200  # from server_time_s to rows_in_batch: two timestamps


def text_batch_fields(text: str) -> BatchFields | None:
    """The counted fields of a JSON batch message (None: not a batch), read from the text
    without parsing the batch's columns; ``json.loads`` when the text is not laid out as the
    console writes it."""
    m = BATCH_PREFIX.match(text)
    if m is not None:
        rows = ROWS_IN_BATCH.search(text, m.end(), m.end() + LOOK_AHEAD_CHARS)
        if rows is not None:
            degraded = '"degraded":true' in text
            return BatchFields(int(m.group(1)), float(m.group(2)), int(rows.group(1)), degraded)
    if '"batch"' not in text[:64]:
        return None
    msg = json.loads(text)
    return header_fields(msg) if msg.get("type") == "batch" else None


@dataclass
class Viewer:
    """One connection's counts; only what arrives inside the window is counted."""

    url: str
    counting: bool = False
    batches: int = 0
    rows: int = 0  # rows_in_batch summed: the run's rows this viewer's batches covered
    degraded_batches: int = 0
    text_batches: int = 0
    binary_batches: int = 0
    resyncs: int = 0
    seq_gaps: int = 0
    last_seq: int | None = None
    connected: bool = False
    disconnected: bool = False
    close_code: int | None = None
    error: str | None = None
    latencies_ms: list[float] = field(default_factory=list)
    gateway_reasons: set[str] = field(default_factory=set)

    def reset(self) -> None:
        self.batches = self.rows = self.degraded_batches = 0
        self.text_batches = self.binary_batches = 0
        self.gateway_reasons = set()
        self.resyncs = self.seq_gaps = 0
        self.latencies_ms = []

    def on_batch(self, f: BatchFields, receipt_s: float, binary: bool) -> None:
        if self.last_seq is not None and f.seq > self.last_seq + 1 and self.counting:
            self.seq_gaps += f.seq - self.last_seq - 1
        self.last_seq = f.seq
        if not self.counting:
            return
        self.batches += 1
        self.rows += f.rows_in_batch
        self.degraded_batches += f.degraded
        self.binary_batches += binary
        self.text_batches += not binary
        self.latencies_ms.append(1e3 * (receipt_s - f.server_time_s))

    def on_message(self, msg: str | bytes, receipt_s: float) -> None:
        if isinstance(msg, bytes):
            h = batch_header(msg)
            if h.get("type") == "batch":
                self.on_batch(header_fields(h), receipt_s, True)
                reason = (h.get("gateway") or {}).get("reason")
                if reason and self.counting:
                    self.gateway_reasons.add(str(reason)[:200])
            return
        fields = text_batch_fields(msg)
        if fields is not None:
            self.on_batch(fields, receipt_s, False)
        elif msg.startswith('{"type":"resync"') and self.counting:
            self.resyncs += 1

    def summary(self, window_s: float) -> dict[str, Any]:
        lat = np.asarray(self.latencies_ms)
        pct = (lambda q: float(np.percentile(lat, q))) if len(lat) else (lambda q: None)
        return {
            "url": self.url,
            "batches": self.batches,
            "rate_hz": self.batches / window_s,
            "rows_per_s": self.rows / window_s,
            "degraded_batches": self.degraded_batches,
            "gateway_reasons": sorted(self.gateway_reasons),
            "p50_ms": pct(50),
            "p99_ms": pct(99),
            "max_ms": float(lat.max()) if len(lat) else None,
            "resyncs": self.resyncs,
            "seq_gaps": self.seq_gaps,
            "disconnected": self.disconnected,
            "close_code": self.close_code,
            "text_batches": self.text_batches,
            "binary_batches": self.binary_batches,
            "error": self.error,
        }


def viewer_url(base: str, token: str, fmt: str, max_samples_per_s: float | None) -> str:
    """The socket's URL with the token and the contract's query parameters."""
    query: dict[str, str] = {"token": token, "format": fmt}
    if max_samples_per_s is not None:
        query["max_samples_per_s"] = f"{max_samples_per_s:g}"
    return f"{base}{'&' if '?' in base else '?'}{urlencode(query)}"


async def run_viewer(
    v: Viewer,
    token: str,
    fmt: str,
    max_samples_per_s: float | None,
    compression: str,
    gate: asyncio.Semaphore,
    ready: asyncio.Event,
    stop: asyncio.Event,
) -> None:
    from websockets.asyncio.client import connect
    from websockets.exceptions import ConnectionClosed

    subscribe = {"type": "subscribe", "signals": None, "format": fmt}
    subscribe["max_samples_per_s"] = max_samples_per_s
    try:
        async with gate:
            ws = await asyncio.wait_for(
                connect(
                    viewer_url(v.url, token, fmt, max_samples_per_s),
                    max_size=2**24,
                    compression=None if compression == "none" else "deflate",
                ),
                CONNECT_TIMEOUT_S,
            )
            await ws.send(json.dumps(subscribe))
            first = await asyncio.wait_for(ws.recv(), CONNECT_TIMEOUT_S)
            v.on_message(first, time.time())
        v.connected = True
    except ConnectionClosed as exc:
        v.close_code = exc.rcvd.code if exc.rcvd else None
        v.error = f"closed at connect: {v.close_code} {exc.rcvd.reason if exc.rcvd else ''}"
        return
    except Exception as exc:  # reported in the ready line, not raised
        v.error = f"connect: {type(exc).__name__}: {exc}"
        return
    finally:
        ready.set()
    try:
        while not stop.is_set():
            msg = await ws.recv()
            v.on_message(msg, time.time())
    except ConnectionClosed as exc:
        if not stop.is_set():
            v.disconnected = True
            v.close_code = exc.rcvd.code if exc.rcvd else None
    except asyncio.CancelledError:
        pass
    except ValueError as exc:  # a frame that is not the layout: reported, the viewer stops
        v.error = f"decode: {exc}"
        v.disconnected = True
    finally:
        await ws.close()


async def _stdin_lines() -> asyncio.StreamReader:
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    return reader


def _emit(msg: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(msg) + "\n")
    sys.stdout.flush()


async def main_async(args: argparse.Namespace) -> None:
    urls: list[str] = args.url
    viewers = [Viewer(urls[i % len(urls)]) for i in range(args.viewers)]
    gate = asyncio.Semaphore(HANDSHAKES_AT_ONCE)
    stop = asyncio.Event()
    events = [asyncio.Event() for _ in viewers]
    tasks = [
        asyncio.create_task(
            run_viewer(
                v, args.token, args.format, args.max_samples_per_s, args.compression, gate, e, stop
            )
        )
        for v, e in zip(viewers, events, strict=True)
    ]
    await asyncio.gather(*(e.wait() for e in events))
    errors = sorted({v.error for v in viewers if v.error})
    _emit({"event": "ready", "connected": sum(v.connected for v in viewers),
           "failed": sum(not v.connected for v in viewers), "errors": errors[:5]})  # fmt: skip
    lines = await _stdin_lines()
    t0 = time.time()
    while (line := (await lines.readline()).decode().strip()) not in ("stop", ""):
        if line == "start":
            t0 = time.time()
            for v in viewers:
                v.reset()
                v.counting = True
    window_s = max(1e-9, time.time() - t0)
    for v in viewers:
        v.counting = False
    stop.set()
    _emit({"event": "result", "window_s": window_s,
           "viewers": [v.summary(window_s) for v in viewers],
           "latencies_ms": [round(x, 2) for v in viewers for x in v.latencies_ms]})  # fmt: skip
    for t in tasks:
        t.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", action="append", required=True, help="ws URL; several: round robin")
    ap.add_argument("--token", required=True, help="bearer token (sent as ?token=)")
    ap.add_argument("--viewers", type=int, required=True)
    ap.add_argument("--format", choices=("json", "binary"), default="json")
    ap.add_argument("--max-samples-per-s", type=float, default=None)
    ap.add_argument("--compression", choices=("deflate", "none"), default="deflate",
                    help="permessage-deflate offered (as browsers do) or not")  # fmt: skip
    ap.add_argument("--cpus", default="", help="CPUs to run on, e.g. 0 (default: unchanged)")
    ap.add_argument("--nice", type=int, default=0,
                    help="niceness added (the viewers stand for other machines: a positive "
                    "value lets the servers sharing their CPU go first)")  # fmt: skip
    args = ap.parse_args()
    if args.cpus:
        os.sched_setaffinity(0, {int(c) for c in args.cpus.split(",")})
    if args.nice:
        os.nice(args.nice)
    asyncio.run(main_async(args))


if __name__ == "__main__":
    main()
