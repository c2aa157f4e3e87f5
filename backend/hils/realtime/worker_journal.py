"""The worker's own durable record of a run: what it knew survives any other process dying.

The parent (``RunSession`` in ``hils run`` or in the web server) keeps the run record and the
trace, fed over the pipe and the telemetry ring. If the parent dies, the worker still trips,
ramps the torque to zero and disables the drives; this journal makes sure the *story* survives
too. In the run directory the worker writes, itself:

``worker-events.jsonl``
    every event as it happens (state changes, trips with the first cause, refused commands,
    e-stops with who pressed them, link loss): one JSON object per line
    ``{"t_s", "kind", "text", "monotonic_ns", "utc"}``, appended with one ``write`` to a file
    opened ``O_APPEND`` (the bytes are the OS's once the call returns: a later SIGKILL of any
    process keeps them; a power loss may not, there is no fsync in the loop).
``worker-final.json``
    the worker's final statistics (the ``final`` message), written atomically at its end.
``trace-tail.arrow``
    only when the parent was lost: the rows the recorder had not yet made durable (the ring's
    ``durable`` mark to the last period), as an Arrow IPC stream with the trace's columns.

``read_journal`` / ``merge_tail`` are used by the recovery of a stale run
(``run_recovery.recover_stale_run``): the record's events, first trip and statistics are rebuilt
from the journal and the trace is the recorder's file followed by the tail's newer rows.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Iterable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from .run_record import clean_json

EVENTS_JOURNAL = "worker-events.jsonl"
WORKER_FINAL = "worker-final.json"
TRACE_TAIL = "trace-tail.arrow"
LOOP_TIME_COLUMN = "loop_time_s"
RECORDING_COLUMN = "recording"


class WorkerJournal:
    """Append-only event journal and final statistics of one worker (opened at set-up)."""

    def __init__(self, run_dir: str | Path) -> None:
        self.run_dir = Path(run_dir)
        self._fd = os.open(
            self.run_dir / EVENTS_JOURNAL, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644
        )

    def events(self, events: Iterable[tuple[float, str, str]], now_ns: int) -> None:
        """Append events (one ``write`` for the batch); never raises into the loop."""
        utc = datetime.now(UTC).isoformat(timespec="milliseconds")
        lines = [
            json.dumps(
                clean_json({"t_s": t, "kind": k, "text": x, "monotonic_ns": now_ns, "utc": utc})
            )
            for t, k, x in events
        ]
        if not lines:
            return
        with contextlib.suppress(OSError):  # never into the loop: a lost line is the lesser harm
            os.write(self._fd, ("\n".join(lines) + "\n").encode())

    def final(self, stats: dict[str, Any]) -> None:
        """The final statistics, atomically (temp file + rename)."""
        tmp = self.run_dir / (WORKER_FINAL + ".partial")
        tmp.write_text(json.dumps(clean_json(stats), allow_nan=False))
        os.replace(tmp, self.run_dir / WORKER_FINAL)

    def close(self) -> None:
        os.close(self._fd)


def write_tail(run_dir: str | Path, rows: np.ndarray, columns: Sequence[str]) -> int:
    """Write the recorded rows (``recording`` > 0.5) of ``rows`` to ``trace-tail.arrow``;
    returns how many. Called by the worker after the parent was lost."""
    from .recorder import TraceRecorder

    keep = rows[rows[:, list(columns).index(RECORDING_COLUMN)] > 0.5] if len(rows) else rows
    path = Path(run_dir) / TRACE_TAIL
    with TraceRecorder(path, columns, {"tail": True}, flush_interval_s=0.0, overwrite=True) as r:
        r.append(keep.reshape(-1, len(columns)))
    return len(keep)


def read_journal(run_dir: str | Path) -> tuple[list[list[Any]], dict[str, Any] | None]:
    """(events as ``[t_s, kind, text]``, final statistics or None) of a run directory; a
    truncated last line (a write cut short) is skipped."""
    run_dir = Path(run_dir)
    events: list[list[Any]] = []
    path = run_dir / EVENTS_JOURNAL
    if path.exists():
        for line in path.read_text(errors="replace").splitlines():
            try:
                e = json.loads(line)
            except ValueError:
                continue
            events.append([e.get("t_s"), e.get("kind", ""), e.get("text", "")])
    final = None
    fpath = run_dir / WORKER_FINAL
    if fpath.exists():
        try:
            final = json.loads(fpath.read_text())
        except ValueError:
            final = None
    return events, final


def merge_tail(arrow_path: Path, tail_path: Path, out_arrow: Path) -> int:
    """The recorder's stream followed by the tail's rows newer than its last ``loop_time_s``,
    into ``out_arrow``; returns the tail rows added."""
    import pyarrow as pa
    import pyarrow.compute as pc

    from .recorder import iter_ipc_batches

    tables = []
    last = -np.inf
    schema = None
    if arrow_path.exists():
        schema, batches = iter_ipc_batches(arrow_path)
        t = pa.Table.from_batches(list(batches), schema=schema)
        if t.num_rows:
            last = float(t.column(LOOP_TIME_COLUMN).to_numpy()[-1])
        tables.append(t)
    tail_schema, tail_batches = iter_ipc_batches(tail_path)
    tail = pa.Table.from_batches(list(tail_batches), schema=tail_schema)
    if tail.num_rows:
        newer = tail.filter(pc.greater(tail.column(LOOP_TIME_COLUMN), last))
    else:
        newer = tail
    schema = schema or tail_schema
    tables.append(newer.cast(pa.schema(list(schema), metadata=schema.metadata)))
    merged = pa.concat_tables(tables)
    with pa.OSFile(str(out_arrow), "wb") as sink, pa.ipc.new_stream(sink, schema) as w:
        w.write_table(merged)
    return newer.num_rows
