"""A recorded run as the 3D scene replays it: the pose signals of its trace, at any time.

``ReplayTrace.load(path)`` reads ``time_s`` and the pose signals (``scene_geometry.SIGNALS``)
from a run directory (``trace.parquet``, else the ``trace.arrow`` of a running or crashed run,
through ``hils.app.traces.trace_store``) or from a trace file. A signal the trace lacks (a
simulation trace without the linkage, say) stays at the machine's initial pose and is listed in
``missing``. The run's machine and overrides come from its ``run.json`` when there is one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from hils.app.scene.scene_geometry import (
    CYLINDERS,
    SIGNALS,
    MachineGeometry,
    plane_pose,
)
from hils.app.traces import trace_store
from hils.realtime.run_record import RECORD_FILE, read_record

TIME = trace_store.TIME_COLUMN
MAX_PATH_POINTS = 1500


class TraceUnusable(ValueError):
    """The trace cannot be replayed (no file, no time axis, no rows); ``reason`` says why."""


def _read_file(path: Path, wanted: list[str]) -> dict[str, np.ndarray]:
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        names = set(pq.read_schema(path).names)
        table = pq.read_table(path, columns=[n for n in wanted if n in names])
    elif path.suffix == ".arrow":
        from hils.realtime.recorder import read_ipc_stream

        table = read_ipc_stream(path)
    else:
        raise TraceUnusable(f"{path.name}: not a trace file (.parquet or .arrow)")
    return {n: table.column(n).to_numpy() for n in wanted if n in table.column_names}


def _read(path: Path) -> dict[str, np.ndarray]:
    wanted = [TIME, *SIGNALS]
    if path.is_dir():
        try:
            known = set(trace_store.trace_columns(path))
        except trace_store.TraceNotFound as exc:
            raise TraceUnusable(str(exc)) from exc
        present = [n for n in SIGNALS if n in known]
        if TIME not in known:
            raise TraceUnusable(f"the trace has no {TIME} column")
        return trace_store.read_trace_columns(path, present)
    if not path.is_file():
        raise TraceUnusable(f"{path}: no such trace")
    return _read_file(path, wanted)


def run_machine(path: Path) -> tuple[str | None, dict[str, float]]:
    """(machine name, machine_overrides) of the run whose directory holds ``path``."""
    run_dir = path if path.is_dir() else path.parent
    if not (run_dir / RECORD_FILE).is_file():
        return None, {}
    try:
        doc = read_record(run_dir).get("campaign") or {}
    except (OSError, ValueError):
        return None, {}
    machine = (doc.get("campaign") or {}).get("machine")
    return (str(machine) if machine else None), dict(doc.get("machine_overrides") or {})


@dataclass
class ReplayTrace:
    """Time axis and pose signals of one trace (float64 arrays, time ascending)."""

    path: Path
    time_s: np.ndarray
    signals: dict[str, np.ndarray]  # only those present in the trace
    missing: list[str]
    machine: str | None = None
    overrides: dict[str, float] = field(default_factory=dict)
    mtime_ns: int = 0

    @classmethod
    def load(cls, path: str | Path) -> ReplayTrace:
        p = Path(path)
        try:
            cols = _read(p)
        except (OSError, pa.ArrowException, trace_store.UnknownSignal) as exc:
            raise TraceUnusable(f"cannot read the trace: {exc}") from exc
        t = np.asarray(cols.pop(TIME, np.empty(0)), dtype=np.float64)
        if t.size == 0:
            raise TraceUnusable("the trace has no rows yet")
        ok = np.isfinite(t)
        signals = {n: np.asarray(v, dtype=np.float64)[ok] for n, v in cols.items()}
        machine, overrides = run_machine(p)
        stamp = p / trace_store.trace_file(p).name if p.is_dir() else p
        return cls(
            path=p,
            time_s=t[ok],
            signals=signals,
            missing=[n for n in SIGNALS if n not in signals],
            machine=machine,
            overrides=overrides,
            mtime_ns=stamp.stat().st_mtime_ns,
        )

    def is_current(self) -> bool:
        """False once the file on disk changed (a running trace grew, or was finalized)."""
        try:
            stamp = (
                self.path / trace_store.trace_file(self.path).name
                if self.path.is_dir()
                else self.path
            )
            return stamp.stat().st_mtime_ns == self.mtime_ns
        except (OSError, trace_store.TraceNotFound):
            return False

    @property
    def t_start_s(self) -> float:
        return float(self.time_s[0])

    @property
    def t_end_s(self) -> float:
        return float(self.time_s[-1])

    def clip_time(self, t_s: float) -> float:
        return min(max(float(t_s), self.t_start_s), self.t_end_s)

    def values_at(self, t_s: float, mg: MachineGeometry) -> tuple[list[float], float]:
        """(strokes [m] boom/arm/bucket, swing angle [rad]) at ``t_s`` (clipped to the trace),
        interpolated linearly; missing or non-finite signals from the machine's initial pose."""
        t = self.clip_time(t_s)
        default = dict(
            zip(SIGNALS, (mg.initial_swing_angle_rad, *mg.initial_strokes_m), strict=True)
        )
        out = {}
        for name in SIGNALS:
            y = self.signals.get(name)
            v = float(np.interp(t, self.time_s, y)) if y is not None else default[name]
            out[name] = v if math.isfinite(v) else default[name]
        return [out[f"{c}_stroke_m"] for c in CYLINDERS], out["swing_angle_rad"]

    def tip_path(self, mg: MachineGeometry, max_points: int = MAX_PATH_POINTS) -> np.ndarray:
        """Tooth-tip positions in the world frame, shape (n, 3), n <= max_points."""
        idx = np.unique(np.linspace(0, len(self.time_s) - 1, max_points).astype(np.int64))
        pts = np.empty((len(idx), 3))
        for k, i in enumerate(idx):
            strokes, psi = self.values_at(float(self.time_s[i]), mg)
            x, z = plane_pose(mg, strokes, psi).pin("tooth_tip")
            pts[k] = (x * math.cos(psi), x * math.sin(psi), z)
        return pts

    def summary(self) -> dict[str, Any]:
        return {
            "path": str(self.path),
            "t_start_s": self.t_start_s,
            "t_end_s": self.t_end_s,
            "rows": int(self.time_s.size),
            "missing_signals": list(self.missing),
            "machine": self.machine,
        }
