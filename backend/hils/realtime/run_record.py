"""The run directory and its record: what a run was, how it went, where its files are.

A run directory holds::

    run.json        the record (below), rewritten atomically (temp file + rename) at every change
    trace.arrow     the crash-safe trace while the run goes (Arrow IPC stream, flushed >= 5 Hz)
    trace.parquet   the finalized trace (HILS: converted from trace.arrow; simulation: written)
    worker.log      the worker's stderr and any traceback (readable after a crash)
    bench.log       the virtual bench's stderr, when the run started one

Record fields: ``id``, ``campaign`` (the campaign document, frozen at start), ``mode``,
``status`` (``STATUSES``), ``cause`` (why it ended, the first trip for a faulted run),
``created_at``/``started_at``/``ended_at`` (ISO 8601 UTC), ``events`` ([t_s, kind, text]),
``first_trip``, ``statistics`` (worker timing and CAN counters, trace summary), ``realtime``
(what the OS granted), ``files``, ``host``, ``software``.

Status: ``created`` -> ``starting`` -> ``running`` -> one of ``completed`` (the cycle ran to its
end), ``stopped`` (an operator stop), ``faulted`` (a trip or an e-stop), ``aborted`` (a process
died: the worker or the supervisor; the trace holds what was flushed), ``failed`` (set-up error).
"""

from __future__ import annotations

import json
import math
import os
import platform
import socket
import tempfile
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

STATUSES = (
    "created",
    "starting",
    "running",
    "completed",
    "stopped",
    "faulted",
    "aborted",
    "failed",
)
FINAL_STATUSES = ("completed", "stopped", "faulted", "aborted", "failed")
RECORD_FILE = "run.json"
TRACE_ARROW = "trace.arrow"
TRACE_PARQUET = "trace.parquet"
WORKER_LOG = "worker.log"
BENCH_LOG = "bench.log"


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")


def new_record(run_id: str, campaign: dict[str, Any]) -> dict[str, Any]:
    from hils import __version__

    return {
        "id": run_id,
        "campaign": campaign,
        "mode": campaign["campaign"]["mode"],
        "status": "created",
        "cause": "",
        "created_at": utc_now(),
        "started_at": None,
        "ended_at": None,
        "events": [],
        "first_trip": None,
        "statistics": {},
        "realtime": {},
        "files": {},
        "host": socket.gethostname(),
        "software": {"hils": __version__, "python": platform.python_version()},
    }


def simulation_end(final: dict[str, Any]) -> tuple[str, str]:
    """(status, cause) of a simulation-mode run from its final statistics: a test's offline
    loop that tripped is ``faulted`` with the trip's cause, a run to the cycle's end
    ``completed``, anything else ``faulted`` with the plant's error (the solver diverged)."""
    trip = final.get("first_trip")
    if final.get("state") == "faulted" and trip:
        return "faulted", str(trip.get("cause", "trip"))
    if final.get("completed"):
        return "completed", "end of cycle"
    return "faulted", str(final.get("plant_error") or "solver diverged")


def write_record(run_dir: Path, record: dict[str, Any]) -> None:
    """Write run.json atomically: a reader sees the old record or the new one, never half."""
    run_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".run-", suffix=".json", dir=run_dir)
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(clean_json(record), f, indent=1, allow_nan=False, default=_jsonable)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, run_dir / RECORD_FILE)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_record(run_dir: Path) -> dict[str, Any]:
    return json.loads((Path(run_dir) / RECORD_FILE).read_text())


def clean_json(x: Any) -> Any:
    """Non-finite floats become None (JSON has no NaN); containers are walked."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): clean_json(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [clean_json(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, str):
        return clean_json(x.item())
    return x


def _jsonable(x: Any) -> Any:
    if hasattr(x, "item"):
        return x.item()
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serializable: {type(x).__name__}")
