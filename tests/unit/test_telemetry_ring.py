"""Shared-memory telemetry ring: layout, overwrite accounting, a reader and a writer in spawned
processes (every row, in order, never torn), and segment lifetime across attaching processes.

Rows carry their own sequence number: column ``j`` of row ``seq`` holds ``seq + j * COLUMN_STEP``,
so a row copied while the writer overwrote it (torn) or a row out of order is detected exactly.
No timing assertions: the machine may be loaded."""

from __future__ import annotations

import multiprocessing as mp
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hils.realtime.ring import (
    DATA_OFFSET_BYTES,
    STATUS_SLOTS,
    RingReader,
    TelemetryRing,
)

N_COLUMNS = 100  # ~ the worker's row width
COLUMN_STEP = 1e6  # column offset in the row pattern (> any seq used here: columns stay distinct)
CHILD_TIMEOUT_S = 120.0  # generous: spawn + import on a loaded machine
SHM_DIR = Path("/dev/shm")  # where Linux keeps POSIX shared memory segments


def pattern(first_seq: int, n_rows: int, n_columns: int = N_COLUMNS) -> np.ndarray:
    seq = np.arange(first_seq, first_seq + n_rows, dtype=np.float64)
    return seq[:, None] + COLUMN_STEP * np.arange(n_columns)[None, :]


@pytest.fixture
def ring():
    r = TelemetryRing.create(N_COLUMNS, 16)
    yield r
    r.close()
    r.unlink()


# --- layout and in-process behaviour ------------------------------------------------------------
def test_layout_size_and_header(ring):
    assert TelemetryRing.nbytes_for(N_COLUMNS, 16) == DATA_OFFSET_BYTES + N_COLUMNS * 16 * 8
    assert DATA_OFFSET_BYTES % 64 == 0  # data starts on a cache line
    assert ring.nbytes == TelemetryRing.nbytes_for(N_COLUMNS, 16)
    other = TelemetryRing.attach(ring.name)
    try:
        assert (other.n_columns, other.capacity, other.written) == (N_COLUMNS, 16, 0)
        assert other.heartbeat_ns == 0 and other.writer_pid == 0
        assert other.heartbeat_age_ns() is None
        assert not other.is_owner and ring.is_owner
        with pytest.raises(PermissionError):
            other.unlink()
    finally:
        other.close()


def test_overwritten_rows_are_counted_lost_and_the_rest_returned_in_order(ring):
    reader = RingReader(ring)
    rows_in = pattern(0, 100)
    for row in rows_in:
        ring.write(row)
    rows, first_seq, lost = reader.read_new()
    assert (first_seq, lost, len(rows)) == (85, 85, 15)  # capacity 16 keeps 15 safe rows
    assert np.array_equal(rows, rows_in[85:])
    for row in pattern(100, 5):
        ring.write(row)
    rows, first_seq, lost = reader.read_new()
    assert (first_seq, lost) == (100, 0)
    assert np.array_equal(rows, pattern(100, 5))
    rows, first_seq, lost = reader.read_new()
    assert rows.shape == (0, N_COLUMNS) and (first_seq, lost) == (105, 0)
    assert (reader.rows_read, reader.rows_lost, reader.cursor) == (20, 85, 105)


def test_reader_start_latest_skips_history_and_wrap_copy_is_exact(ring):
    for row in pattern(0, 10):
        ring.write(row)
    reader = RingReader(ring, start="latest")
    assert reader.read_new()[0].shape[0] == 0
    for row in pattern(10, 12):  # wraps around the 16 slots
        ring.write(row)
    rows, first_seq, lost = reader.read_new()
    assert (first_seq, lost) == (10, 0)
    assert np.array_equal(rows, pattern(10, 12))


def test_writer_fields_status_block_and_argument_checks(ring):
    ring.write(pattern(0, 1)[0], heartbeat_ns=123)
    assert ring.writer_pid == os.getpid() and ring.heartbeat_ns == 123
    ring.beat(456)
    assert ring.heartbeat_age_ns(now_ns=1456) == 1000
    ring.write_status(np.arange(5.0))
    assert np.array_equal(ring.read_status()[:6], [0, 1, 2, 3, 4, 0])
    ring.write_status(np.full(STATUS_SLOTS, 7.0))
    assert np.all(ring.read_status() == 7.0)
    with pytest.raises(ValueError, match="block has 32 slots"):
        ring.write_status(np.zeros(STATUS_SLOTS + 1))
    with pytest.raises(ValueError, match="columns"):
        ring.write(np.zeros(N_COLUMNS - 1))
    with pytest.raises(ValueError, match="capacity_rows"):
        TelemetryRing.create(N_COLUMNS, 1)


def test_attach_refuses_a_foreign_segment():
    from multiprocessing import resource_tracker, shared_memory

    foreign = shared_memory.SharedMemory(create=True, size=DATA_OFFSET_BYTES)
    try:
        with pytest.raises(ValueError, match="not a telemetry ring"):
            TelemetryRing.attach(foreign.name)
    finally:
        # attach cannot tell whose tracker registered a foreign segment, so it unregistered it
        # (never unlink someone else's segment); put the registration back before unlinking
        resource_tracker.register(foreign._name, "shared_memory")
        foreign.close()
        foreign.unlink()


# --- reader in a spawned process: every row, in order -------------------------------------------
def _read_every_row(name: str, n_rows: int, conn) -> None:
    ring = TelemetryRing.attach(name)
    reader = RingReader(ring)
    conn.send("ready")
    got, lost_total, in_order, exact, first_seen = 0, 0, True, True, None
    while got + lost_total < n_rows:
        rows, first_seq, lost = reader.read_new()
        if first_seen is None and len(rows):
            first_seen = first_seq
        in_order &= first_seq == got + lost_total + lost
        exact &= bool(np.array_equal(rows, pattern(first_seq, len(rows))))
        got += len(rows)
        lost_total += lost
    conn.send(
        {
            "got": got,
            "lost": lost_total,
            "in_order": in_order,
            "exact": exact,
            "first_seq": first_seen,
            "writer_pid": ring.writer_pid,
            "heartbeat_ns": ring.heartbeat_ns,
        }
    )
    ring.close()


def test_reader_in_spawned_process_sees_every_row_in_order():
    n_rows = 20_000
    ring = TelemetryRing.create(N_COLUMNS, n_rows + 1)  # room for all: no loss is allowed
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_read_every_row, args=(ring.name, n_rows, child))
    try:
        proc.start()
        assert parent.poll(CHILD_TIMEOUT_S) and parent.recv() == "ready"
        rows = pattern(0, n_rows)
        for i, row in enumerate(rows):
            ring.write(row)
            if i % 500 == 0:
                os.sched_yield()  # let the reader interleave with the writer
        assert parent.poll(CHILD_TIMEOUT_S), "reader did not finish"
        report = parent.recv()
        proc.join(CHILD_TIMEOUT_S)
    finally:
        if proc.is_alive():
            proc.kill()
        ring.close()
        ring.unlink()
    assert proc.exitcode == 0
    assert report["got"] == n_rows and report["lost"] == 0 and report["first_seq"] == 0
    assert report["in_order"] and report["exact"]
    assert report["writer_pid"] == os.getpid() and report["heartbeat_ns"] > 0


# --- writer in a spawned process, small ring: losses counted, never a torn row ------------------
def _write_fast(name: str, n_rows: int, conn) -> None:
    ring = TelemetryRing.attach(name)
    rows = pattern(0, n_rows, ring.n_columns)
    conn.send("ready")
    conn.recv()  # go
    for row in rows:
        ring.write(row)
    conn.send(os.getpid())
    ring.close()


def test_concurrent_overwrite_is_detected_and_accounted_exactly():
    n_rows, capacity, n_columns = 200_000, 64, 16
    ring = TelemetryRing.create(n_columns, capacity)
    reader = RingReader(ring)
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=_write_fast, args=(ring.name, n_rows, child))
    got, lost_total, n_reads, torn = 0, 0, 0, 0
    try:
        proc.start()
        assert parent.poll(CHILD_TIMEOUT_S) and parent.recv() == "ready"
        parent.send("go")
        while reader.cursor < n_rows:
            rows, first_seq, lost = reader.read_new()
            n_reads += 1
            assert first_seq == got + lost_total + lost  # contiguous accounting
            torn += int(not np.array_equal(rows, pattern(first_seq, len(rows), n_columns)))
            got += len(rows)
            lost_total += lost
        assert parent.poll(CHILD_TIMEOUT_S)
        writer_pid = parent.recv()
        proc.join(CHILD_TIMEOUT_S)
    finally:
        if proc.is_alive():
            proc.kill()
        ring.close()
        ring.unlink()
    print(f"\nconcurrent ring: {n_reads} reads, {got} rows read, {lost_total} lost")
    assert torn == 0
    assert got + lost_total == n_rows
    assert got >= capacity - 1  # at least the final ring content
    assert writer_pid == proc.pid


# --- segment lifetime across attaching processes ------------------------------------------------
def _attach_write_exit(name: str) -> None:
    ring = TelemetryRing.attach(name)
    ring.write(pattern(7, 1)[0])
    ring.close()


ATTACH_SCRIPT = textwrap.dedent(
    """
    import sys
    import numpy as np
    from hils.realtime.ring import TelemetryRing
    ring = TelemetryRing.attach(sys.argv[1])
    ring.write(np.full(ring.n_columns, 9.0))
    ring.close()
    """
)


def test_attached_processes_exiting_never_unlink_the_segment(ring):
    ctx = mp.get_context("spawn")
    proc = ctx.Process(target=_attach_write_exit, args=(ring.name,))
    proc.start()
    proc.join(CHILD_TIMEOUT_S)
    assert proc.exitcode == 0
    independent = subprocess.run(
        [sys.executable, "-c", ATTACH_SCRIPT, ring.name],
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT_S,
    )
    assert independent.returncode == 0, independent.stderr
    assert "leaked" not in independent.stderr and "Traceback" not in independent.stderr
    assert (SHM_DIR / ring.name).exists()
    again = TelemetryRing.attach(ring.name)  # still there, with both rows
    reader = RingReader(again)
    rows, first_seq, _ = reader.read_new()
    again.close()
    assert first_seq == 0 and rows[0, 0] == 7.0 and np.all(rows[1] == 9.0)


OWNER_SCRIPT = textwrap.dedent(
    """
    import multiprocessing as mp, subprocess, sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    from test_telemetry_ring import ATTACH_SCRIPT, N_COLUMNS, _attach_write_exit
    from hils.realtime.ring import TelemetryRing

    if __name__ == "__main__":
        ring = TelemetryRing.create(N_COLUMNS, 8)
        proc = mp.get_context("spawn").Process(target=_attach_write_exit, args=(ring.name,))
        proc.start(); proc.join()
        subprocess.run([sys.executable, "-c", ATTACH_SCRIPT, ring.name], check=True)
        assert ring.written == 2, ring.written
        name = ring.name
        ring.close(); ring.unlink()
        assert not (Path("/dev/shm") / name).exists()
        print("owner ok")
    """
)


def test_owner_lifecycle_leaves_no_tracker_warnings_and_no_segment(tmp_path):
    """Whole lifecycle in a fresh owner process, so the resource trackers' own stderr (leak
    warnings, KeyError on a double unregister) is captured too."""
    script = tmp_path / "owner.py"
    script.write_text(OWNER_SCRIPT)
    result = subprocess.run(
        [sys.executable, str(script), str(Path(__file__).parent)],
        capture_output=True,
        text=True,
        timeout=CHILD_TIMEOUT_S,
    )
    assert result.returncode == 0, result.stderr
    assert "owner ok" in result.stdout
    for symptom in ("leaked", "Traceback", "KeyError", "Warning"):
        assert symptom not in result.stderr, result.stderr
