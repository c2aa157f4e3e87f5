"""Measured logs uploaded for import: ``<data_dir>/imports/<id>/`` (mode 0700).

Each upload is a directory named by its id (32 random hex digits) holding the file as
``log.<suffix>`` and ``upload.json`` (file name, format, size, SHA-256, who and when, the
channel listing). An upload is deleted on ``DELETE`` or once it is older than ``MAX_AGE_S``
(24 h; ``purge_expired`` runs at every upload and look-up). Ids are only ever matched against
``ID_RE`` before they become a path.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import secrets
import shutil
import threading
import time
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hils.fielddata.log_reader import LogData, LogReadError, log_format, read_log

MAX_AGE_S = 24 * 3600.0
ID_RE = re.compile(r"^[0-9a-f]{32}$")
META_FILE = "upload.json"
SUFFIXES = (".mf4", ".mf3", ".csv", ".parquet")
_cache_lock = threading.Lock()
_cache: dict[tuple[str, str | None, str | None], LogData] = {}  # the last log read


class UnknownUpload(LookupError):
    pass


@dataclass
class Upload:
    id: str
    dir: Path
    meta: dict[str, Any]

    @property
    def log_path(self) -> Path:
        return self.dir / self.meta["stored_as"]


def imports_dir(data_dir: Path) -> Path:
    d = Path(data_dir) / "imports"
    d.mkdir(mode=0o700, parents=True, exist_ok=True)
    return d


def check_filename(filename: str) -> str:
    """The format of ``filename`` (``LogReadError`` with field ``filename`` otherwise)."""
    name = Path(filename).name
    if not name or name != filename.replace("\\", "/").split("/")[-1] or "\x00" in name:
        raise LogReadError("a plain file name, without a directory", "filename")
    if Path(name).suffix.lower() not in SUFFIXES:
        raise LogReadError(
            f"unsupported suffix {Path(name).suffix or '(none)'!r} (use {', '.join(SUFFIXES)})",
            "filename",
        )
    return log_format(name)


def channel_listing(log: LogData) -> list[dict[str, Any]]:
    out = []
    for ch in log.channels.values():
        finite = ch.values[np.isfinite(ch.values)]
        out.append(
            {
                "name": ch.name,
                "unit": ch.unit,
                "samples": ch.samples,
                "rate_hz": _finite(ch.rate_hz),
                "start_s": _finite(float(ch.time_s[0])) if ch.samples else 0.0,
                "end_s": _finite(float(ch.time_s[-1])) if ch.samples else 0.0,
                "min": float(finite.min()) if finite.size else None,
                "max": float(finite.max()) if finite.size else None,
            }
        )
    return out


def _finite(x: float) -> float:
    return x if math.isfinite(x) else 0.0


async def store_upload(
    data_dir: Path, filename: str, chunks: AsyncIterator[bytes], username: str
) -> Upload:
    """Stream ``chunks`` into a new upload directory, then read its channels; the directory is
    removed again if anything fails (``LogReadError`` for an unreadable log)."""
    from starlette.concurrency import run_in_threadpool

    fmt = check_filename(filename)
    purge_expired(data_dir)
    uid = secrets.token_hex(16)
    d = imports_dir(data_dir) / uid
    d.mkdir(mode=0o700)
    stored = "log" + Path(filename).suffix.lower()
    h = hashlib.sha256()
    size = 0
    try:
        fd = os.open(d / stored, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as fh:
            async for chunk in chunks:
                if chunk:
                    h.update(chunk)
                    size += len(chunk)
                    await run_in_threadpool(fh.write, chunk)
        if size == 0:
            raise LogReadError("empty body: send the log's bytes")
        log = await run_in_threadpool(read_log, d / stored)
        meta = {
            "id": uid,
            "filename": Path(filename).name,
            "format": fmt,
            "stored_as": stored,
            "size_bytes": size,
            "sha256": h.hexdigest(),
            "uploaded_by": username,
            "uploaded_at_s": time.time(),
            "duration_s": max(0.0, log.end_s - log.start_s) if log.channels else 0.0,
            "time_channel": log.time_channel,
            "channels": channel_listing(log),
        }
        (d / META_FILE).write_text(json.dumps(meta))
    except BaseException:
        shutil.rmtree(d, ignore_errors=True)
        raise
    return Upload(uid, d, meta)


def get_upload(data_dir: Path, uid: str) -> Upload:
    if not ID_RE.fullmatch(uid):
        raise UnknownUpload(f"no upload {uid!r}")
    purge_expired(data_dir)
    d = imports_dir(data_dir) / uid
    try:
        meta = json.loads((d / META_FILE).read_text())
    except (OSError, ValueError) as exc:
        raise UnknownUpload(f"no upload {uid!r} (deleted, or older than 24 h)") from exc
    return Upload(uid, d, meta)


def delete_upload(data_dir: Path, uid: str) -> Upload:
    up = get_upload(data_dir, uid)
    shutil.rmtree(up.dir, ignore_errors=True)
    with _cache_lock:
        for key in [k for k in _cache if k[0] == uid]:
            del _cache[key]
    return up


def purge_expired(data_dir: Path, now_s: float | None = None) -> list[str]:
    """Remove uploads older than ``MAX_AGE_S`` (by their directory's time); their ids."""
    now = time.time() if now_s is None else now_s
    gone = []
    for d in imports_dir(data_dir).iterdir():
        try:
            if d.is_dir() and now - d.stat().st_mtime > MAX_AGE_S:
                shutil.rmtree(d, ignore_errors=True)
                gone.append(d.name)
        except OSError:
            continue
    return gone


def read_upload_log(up: Upload, time_channel: str | None, time_unit: str | None) -> LogData:
    """The upload's log read with the mapping's time column (the last one read is kept)."""
    key = (up.id, time_channel, time_unit)
    with _cache_lock:
        if key in _cache:
            return _cache[key]
    log = read_log(up.log_path, time_channel, time_unit)
    with _cache_lock:
        _cache.clear()
        _cache[key] = log
    return log
