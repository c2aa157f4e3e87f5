"""Trace recorder durability: a spawned recorder killed with SIGKILL at random instants always
leaves a readable file holding every row it reported flushed; no row waits longer than the flush
interval; truncation at every byte keeps exactly the complete batches; Parquet finalization keeps
rows and metadata.

Rows carry their sequence number (column ``j`` of row ``seq`` = ``seq + j * COLUMN_STEP``) so the
content and order of what survives is checked exactly. No timing assertions on the machine's
speed: the writer reports its own counts and ages through a pipe."""

from __future__ import annotations

import multiprocessing as mp
import os
import random
import signal
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from hils.realtime.recorder import (
    TEMP_SUFFIX,
    TraceRecorder,
    decode_metadata,
    finalize_to_parquet,
    iter_ipc_batches,
    read_ipc_stream,
)

N_COLUMNS = 12
COLUMN_STEP = 1e7  # column offset in the row pattern (> any seq used here)
COLUMNS = [f"signal_{j}" for j in range(N_COLUMNS)]
METADATA = {"campaign": "demo-hils", "dt_s": 0.001, "limits": {"motor_speed_trip_rad_per_s": 200}}
FLUSH_INTERVAL_S = 0.03  # short: many flushes per run, the kill lands at every phase
CHUNK_ROWS = 7  # rows per append (not a divisor of anything: batches of odd sizes)
APPEND_PAUSE_S = 0.001  # the feeding loop's pause between appends (like a 1 ms ring poll)
N_KILLS = 12
MAX_KILL_DELAY_S = 0.4  # kills land uniformly within this time after the writer is ready
CHILD_TIMEOUT_S = 120.0  # generous: spawn + import pyarrow on a loaded machine


def pattern(first_seq: int, n_rows: int) -> np.ndarray:
    seq = np.arange(first_seq, first_seq + n_rows, dtype=np.float64)
    return seq[:, None] + COLUMN_STEP * np.arange(N_COLUMNS)[None, :]


def assert_rows_are_the_sequence(table: pa.Table) -> None:
    values = np.column_stack([table.column(n).to_numpy() for n in COLUMNS])
    assert table.column_names == COLUMNS
    assert np.array_equal(values, pattern(0, table.num_rows))


# --- recorder killed at random instants ---------------------------------------------------------
def _record_until_killed(path: str, conn) -> None:
    """Append CHUNK_ROWS rows per step forever; after every append report
    ``(rows_appended, rows_flushed, age of the oldest row not yet flushed [s])``."""
    rec = TraceRecorder(path, COLUMNS, METADATA, flush_interval_s=FLUSH_INTERVAL_S)
    conn.send("ready")
    appended_at_s: list[float] = []
    seq = 0
    while True:
        before_s = time.monotonic()  # <= the recorder's own flush-decision time in this append
        rec.append(pattern(seq, CHUNK_ROWS))
        appended_at_s.extend([before_s] * CHUNK_ROWS)
        seq += CHUNK_ROWS
        pending = rec.rows_appended - rec.rows_flushed
        oldest_age_s = before_s - appended_at_s[rec.rows_flushed] if pending else 0.0
        conn.send((rec.rows_appended, rec.rows_flushed, oldest_age_s))
        time.sleep(APPEND_PAUSE_S)


def _drain(conn) -> list:
    reports = []
    while conn.poll():
        try:
            reports.append(conn.recv())
        except (EOFError, OSError):
            break  # the kill cut the last message short
    return reports


def test_recorder_killed_at_random_instants_keeps_every_flushed_row(tmp_path):
    ctx = mp.get_context("spawn")
    rng = random.Random(20240604)
    summary = []
    for k in range(N_KILLS):
        path = tmp_path / f"run{k}.arrow"
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_record_until_killed, args=(str(path), child))
        proc.start()
        child.close()
        try:
            assert parent.poll(CHILD_TIMEOUT_S) and parent.recv() == "ready"
            assert path.exists()  # the schema is on disk before "ready"
            time.sleep(rng.uniform(0.0, MAX_KILL_DELAY_S))
            os.kill(proc.pid, signal.SIGKILL)
            proc.join(CHILD_TIMEOUT_S)
        finally:
            if proc.is_alive():
                proc.kill()
        assert proc.exitcode == -signal.SIGKILL
        reports = _drain(parent)
        parent.close()
        last_appended, last_flushed, _ = reports[-1] if reports else (0, 0, 0.0)
        table = read_ipc_stream(path)  # always readable
        assert decode_metadata(table.schema.metadata) == METADATA
        assert_rows_are_the_sequence(table)  # in order, exact, nothing spurious
        assert table.num_rows >= last_flushed  # every row reported flushed survived
        assert table.num_rows <= last_appended + CHUNK_ROWS  # at most one unreported append
        assert all(age < FLUSH_INTERVAL_S for _, _, age in reports)  # nothing buffered longer
        summary.append((table.num_rows, last_flushed, last_appended))
    print("\nkilled recorder (rows readable, reported flushed, reported appended):", summary)
    assert any(rows > 0 for rows, _, _ in summary)


# --- truncated files ----------------------------------------------------------------------------
def test_every_truncation_keeps_exactly_the_complete_batches(tmp_path):
    path = tmp_path / "full.arrow"
    batch_rows = [3, 1, 5, 2]
    rec = TraceRecorder(path, COLUMNS, METADATA, flush_interval_s=3600.0)
    boundaries = [path.stat().st_size]  # file size after the schema (+ empty batch)
    seq = 0
    for n in batch_rows:
        rec.append(pattern(seq, n))
        rec.flush()
        seq += n
        boundaries.append(path.stat().st_size)
    rec.close()
    data = path.read_bytes()
    cut_path = tmp_path / "cut.arrow"
    for size in range(boundaries[0], len(data) + 1):
        cut_path.write_bytes(data[:size])
        complete = sum(1 for b in boundaries[1:] if b <= size)
        table = read_ipc_stream(cut_path)
        assert table.num_rows == sum(batch_rows[:complete]), size
        assert_rows_are_the_sequence(table)
    cut_path.write_bytes(data[: boundaries[0] // 2])  # schema itself cut: an error, not a guess
    with pytest.raises(pa.ArrowInvalid):
        read_ipc_stream(cut_path)


def test_empty_run_is_readable_without_close(tmp_path):
    path = tmp_path / "empty.arrow"
    rec = TraceRecorder(path, COLUMNS, METADATA)  # never closed, like a writer killed at once
    table = read_ipc_stream(path)
    assert table.num_rows == 0 and table.column_names == COLUMNS
    assert decode_metadata(table.schema.metadata) == METADATA
    assert not path.with_name(path.name + TEMP_SUFFIX).exists()
    rec.close()


def test_rows_stay_buffered_until_the_interval_or_an_explicit_flush(tmp_path):
    path = tmp_path / "buffered.arrow"
    rec = TraceRecorder(path, COLUMNS, METADATA, flush_interval_s=3600.0)
    rec.append(pattern(0, 4))
    rec.append(pattern(4, 1)[0])  # a single row is accepted too
    assert (rec.rows_appended, rec.rows_flushed, rec.rows_pending) == (5, 0, 5)
    assert read_ipc_stream(path).num_rows == 0
    assert not rec.flush_if_due()
    rec.flush()
    assert rec.rows_flushed == 5 and read_ipc_stream(path).num_rows == 5
    with pytest.raises(ValueError, match="expected"):
        rec.append(np.zeros((2, N_COLUMNS + 1)))
    rec.close()
    rec.close()  # idempotent
    with pytest.raises(ValueError, match="closed"):
        rec.append(pattern(5, 1))
    with pytest.raises(ValueError, match="unique"):
        TraceRecorder(tmp_path / "dup.arrow", ["a", "a"], {})
    with pytest.raises(FileExistsError, match="overwrite=True"):
        TraceRecorder(path, COLUMNS, METADATA)
    TraceRecorder(path, COLUMNS, {}, overwrite=True).close()
    assert read_ipc_stream(path).num_rows == 0


# --- Parquet finalization -----------------------------------------------------------------------
def test_finalize_to_parquet_keeps_rows_order_and_metadata(tmp_path, monkeypatch):
    import hils.realtime.recorder as recorder_module

    monkeypatch.setattr(recorder_module, "PARQUET_ROW_GROUP_ROWS", 50)  # several row groups
    arrow_path, parquet_path = tmp_path / "run.arrow", tmp_path / "run.parquet"
    rec = TraceRecorder(arrow_path, COLUMNS, METADATA, flush_interval_s=0.0)
    n_rows = 0
    for n in range(1, 30):  # 435 rows in 29 batches
        rec.append(pattern(n_rows, n))
        n_rows += n
    # not closed: finalize must also accept a stream without its end marker
    assert finalize_to_parquet(arrow_path, parquet_path) == n_rows
    table = pq.read_table(parquet_path)
    assert_rows_are_the_sequence(table)
    assert table.num_rows == n_rows
    assert decode_metadata(table.schema.metadata) == METADATA
    assert pq.ParquetFile(parquet_path).metadata.num_row_groups >= n_rows // 50
    rec.close()
    schema, batches = iter_ipc_batches(arrow_path)
    assert schema.names == COLUMNS and sum(b.num_rows for b in batches) == n_rows
    empty_arrow = tmp_path / "empty.arrow"
    TraceRecorder(empty_arrow, COLUMNS, METADATA).close()
    assert finalize_to_parquet(empty_arrow, tmp_path / "empty.parquet") == 0
    assert pq.read_table(tmp_path / "empty.parquet").column_names == COLUMNS
