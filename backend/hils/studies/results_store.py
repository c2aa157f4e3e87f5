"""A study's results on disk: one Parquet file per completed batch, so that an interrupted or
cancelled study resumes with only the missing points and a reader never sees half a batch.

Layout of a study directory::

    study.json                  the study and campaign documents, the design's fingerprint
    points/batch-<first>-<last>.parquet   one row per point (``POINT_COLUMNS``, then
                                "p:<key>" values, "f:<figure>" figures, "a:<id>" measured
                                values and "r:<id>" results of a test's assessments)
    traces/batch-<first>-<last>.parquet   the points' decimated traces, long: index, time_s, signals

Each file is written to a temporary name and renamed (atomic on POSIX): a batch is there whole
or not at all. The same point index written twice (a retried task) keeps the first.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .study_spec import Study

POINT_COLUMNS = ("index", "status", "error", "wall_s", "verdict")
STUDY_FILE = "study.json"


class StudyDirMismatch(ValueError):
    """The directory holds results of other points (the design changed): start it fresh."""


def fingerprint(points: np.ndarray, keys: Sequence[str]) -> str:
    """A hash of the design (keys and every point's values, bit for bit)."""
    h = hashlib.sha256(json.dumps(list(keys)).encode())
    h.update(np.ascontiguousarray(points, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def design_fingerprint(study: Study) -> str:
    """The fingerprint of a study's points (what its stored results belong to)."""
    from .design import design_points

    return fingerprint(design_points(study), [p.key for p in study.parameters])


def prepare(out_dir: Path, header: Mapping[str, Any], fresh: bool = False) -> None:
    """Create the directory, or check that it holds this design's points (``StudyDirMismatch``
    otherwise, unless ``fresh``: then its earlier results are removed)."""
    f = out_dir / STUDY_FILE
    if f.exists():
        old = json.loads(f.read_text())
        if old.get("fingerprint") != header["fingerprint"] and not fresh:
            raise StudyDirMismatch(
                f"{out_dir} holds the results of other points (design "
                f"{old.get('fingerprint')}, this one {header['fingerprint']}): start the study "
                "fresh or use another directory"
            )
        if fresh:
            for sub in ("points", "traces"):
                for p in (out_dir / sub).glob("*.parquet"):
                    p.unlink()
    (out_dir / "points").mkdir(parents=True, exist_ok=True)
    (out_dir / "traces").mkdir(parents=True, exist_ok=True)
    _atomic_write_text(f, json.dumps(dict(header), indent=1))


def _atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _atomic_write_table(path: Path, table: pa.Table) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def point_rows(
    results: Iterable[Mapping[str, Any]], keys: Sequence[str], points: np.ndarray
) -> list[dict[str, Any]]:
    """Flat rows (the Parquet columns) of point results."""
    rows: list[dict[str, Any]] = []
    for r in results:
        i = int(r["index"])
        row: dict[str, Any] = {
            "index": i,
            "status": str(r["status"]),
            "error": str(r.get("error", "")),
            "wall_s": float(r.get("wall_s", math.nan)),
            "verdict": r.get("verdict"),
        }
        row.update({f"p:{k}": float(points[i, j]) for j, k in enumerate(keys)})
        row.update({f"f:{k}": float(v) for k, v in r.get("figures", {}).items()})
        for aid, a in (r.get("assessments") or {}).items():
            row[f"a:{aid}"] = float(a.get("measured", math.nan))
            row[f"r:{aid}"] = str(a.get("result", ""))
        rows.append(row)
    return rows


def write_batch(
    out_dir: Path, results: Sequence[Mapping[str, Any]], keys: Sequence[str], points: np.ndarray
) -> Path:
    """One completed batch: its rows, then its traces (a batch without traces writes none)."""
    first, last = min(int(r["index"]) for r in results), max(int(r["index"]) for r in results)
    name = f"batch-{first:07d}-{last:07d}.parquet"
    traces = [(int(r["index"]), r["trace"]) for r in results if r.get("trace")]
    if traces:
        cols: dict[str, list[Any]] = {"index": []}
        for i, tr in traces:
            n = len(tr["time_s"])
            cols["index"].extend([i] * n)
            for k, v in tr.items():
                cols.setdefault(k, []).extend(v)
        _atomic_write_table(out_dir / "traces" / name, pa.table(cols))
    path = out_dir / "points" / name
    _atomic_write_table(path, pa.Table.from_pylist(point_rows(results, keys, points)))
    return path


def read_rows(out_dir: Path) -> list[dict[str, Any]]:
    """Every stored point row, by index (a point stored twice: the first file's row)."""
    by_index: dict[int, dict[str, Any]] = {}
    for f in sorted((out_dir / "points").glob("batch-*.parquet")):
        for row in pq.read_table(f).to_pylist():
            by_index.setdefault(int(row["index"]), row)
    return [by_index[i] for i in sorted(by_index)]


def done_indices(out_dir: Path) -> set[int]:
    """The points already computed (what a resumed study skips)."""
    done: set[int] = set()
    for f in (out_dir / "points").glob("batch-*.parquet"):
        done.update(int(i) for i in pq.read_table(f, columns=["index"]).column("index").to_pylist())
    return done


def results_table(out_dir: Path) -> pa.Table:
    """The results as one table (rows by index; columns the union over the batches)."""
    rows = read_rows(out_dir)
    names: list[str] = list(POINT_COLUMNS)
    for r in rows:
        names += [k for k in r if k not in names]
    return (
        pa.Table.from_pylist([{k: r.get(k) for k in names} for r in rows])
        if rows
        else pa.table({k: [] for k in POINT_COLUMNS})
    )


def point_trace(out_dir: Path, index: int) -> dict[str, list[float]] | None:
    """The decimated trace of one point (None: the study records no traces or not this one)."""
    import pyarrow.compute as pc

    for f in sorted((out_dir / "traces").glob("batch-*.parquet")):
        first, last = (int(x) for x in f.stem.split("-")[1:3])
        if not first <= index <= last:
            continue
        t = pq.read_table(f)
        sel = t.filter(pc.equal(t.column("index"), index))
        if sel.num_rows:
            return {k: sel.column(k).to_pylist() for k in sel.column_names if k != "index"}
    return None
