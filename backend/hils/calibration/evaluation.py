"""One evaluation of a calibration: the cycle simulated with a set of parameter values, sampled
at the window's reference times; in this process (``SerialEvaluator``) or many at once on the
study engine's Dask cluster (``DaskEvaluator``).

An evaluation runs as a study point does (``studies.point_run``): the campaign with the values
over its ``machine_overrides`` in simulation mode (``point_campaign``), the monolithic solver of
``realtime.simulation_run.simulation_of`` over the cycle (read once per process,
``cached_cycle``), but only up to the window's end. Its result is plain data::

    {"ok": True, "error": "", "wall_s": 0.4, "signals": {"boom_stroke_m": [...], ...}}

The workers get the model files and load the kernels once (``StudyWorkerPlugin``, the studies'
own). ``cancel`` (any thread) stops an evaluator between evaluations: the batch waiting is
cancelled and ``Cancelled`` raised.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hils.realtime.campaign import Campaign

POLL_S = 0.2  # how often a waiting batch looks at the cancel flag [s]
TASK_RETRIES = 2


class Cancelled(RuntimeError):
    """The calibration was cancelled between evaluations."""


def simulate_window(
    campaign: Campaign,
    values: Mapping[str, float],
    times_s: Sequence[float] | np.ndarray,
    signals: Sequence[str],
    models_dir: Path | None,
) -> dict[str, Any]:
    """The campaign with ``values`` simulated up to ``times_s[-1]``, ``signals`` interpolated at
    ``times_s``; a failed run is ``ok: False`` with the reason, never raised."""
    from hils.realtime.simulation_run import simulation_of
    from hils.studies.point_run import cached_cycle, point_campaign

    t0 = time.perf_counter()
    t = np.asarray(times_s, dtype=np.float64)
    out: dict[str, Any] = {"ok": True, "error": "", "signals": {}}
    try:
        c, _scale = point_campaign(campaign, values)
        cycle = cached_cycle(c.cycle, models_dir)
        duration = min(cycle.duration_s, float(t[-1]) + 2.0 * c.dt_s)
        trace = simulation_of(c, cycle, models_dir).run(duration)
        sig = trace.as_dict()
        if not trace.completed:
            out["ok"], out["error"] = False, "the solver diverged in the window"
        else:
            out["signals"] = {s: np.interp(t, sig["time_s"], sig[s]) for s in signals}
    except Exception as exc:  # recorded: the optimizer sees a failed point and steps back
        out["ok"], out["error"] = False, f"{type(exc).__name__}: {exc}"
    out["wall_s"] = time.perf_counter() - t0
    return out


def evaluate_task(
    campaign: Campaign,
    values: Mapping[str, float],
    times_s: np.ndarray,
    signals: Sequence[str],
) -> dict[str, Any]:
    """A Dask task: one evaluation on a worker, with the model files its plugin unpacked."""
    from distributed import get_worker

    models = Path(get_worker().hils_models_dir)  # type: ignore[attr-defined]
    return simulate_window(campaign, values, times_s, signals, models)


class Evaluator(Protocol):
    """Runs evaluations; ``evaluate`` keeps the order of ``points``."""

    workers: int

    def evaluate(self, points: Sequence[Mapping[str, float]]) -> list[dict[str, Any]]: ...

    def cancel(self) -> None: ...


class SerialEvaluator:
    """Every evaluation in this process, one after another (tests, the benchmark's peer)."""

    workers = 1

    def __init__(
        self, campaign: Campaign, times_s: np.ndarray, signals: Sequence[str], models_dir: Any
    ) -> None:
        self.campaign, self.times_s, self.signals = campaign, times_s, tuple(signals)
        self.models_dir = Path(models_dir) if models_dir else None
        self._cancel = threading.Event()

    def cancel(self) -> None:
        self._cancel.set()

    def evaluate(self, points: Sequence[Mapping[str, float]]) -> list[dict[str, Any]]:
        out = []
        for values in points:
            if self._cancel.is_set():
                raise Cancelled("cancelled")
            out.append(
                simulate_window(self.campaign, values, self.times_s, self.signals, self.models_dir)
            )
        return out


class DaskEvaluator:
    """Evaluations as Dask tasks (one each: a Jacobian's n columns run at once)."""

    def __init__(
        self,
        client: Any,
        campaign: Campaign,
        times_s: np.ndarray,
        signals: Sequence[str],
        models_dir: Path | None,
        models_path: str | None = None,
    ) -> None:
        from hils.studies.cluster import StudyWorkerPlugin, model_bundle

        self.client = client
        self.campaign, self.signals = campaign, tuple(signals)
        self._cancel = threading.Event()
        self._count = 0
        self._prefix = f"hils-calibration-{os.getpid()}-{int(time.time() * 1e3)}"
        client.register_plugin(
            StudyWorkerPlugin(model_bundle(campaign, models_dir), campaign, models_path),
            name=StudyWorkerPlugin.name,
        )
        # the window's times once on the cluster, not pickled into every task
        self.times_future = client.scatter(np.asarray(times_s, dtype=np.float64), broadcast=True)
        self.workers = max(1, int(client.scheduler_info(n_workers=0).get("n_workers", 1)))

    def cancel(self) -> None:
        self._cancel.set()

    def evaluate(self, points: Sequence[Mapping[str, float]]) -> list[dict[str, Any]]:
        if self._cancel.is_set():
            raise Cancelled("cancelled")
        keys = [f"{self._prefix}-{self._count + i}" for i in range(len(points))]
        self._count += len(points)
        futures = [
            self.client.submit(
                evaluate_task,
                self.campaign,
                dict(v),
                self.times_future,
                self.signals,
                key=k,
                pure=False,
                retries=TASK_RETRIES,
            )
            for k, v in zip(keys, points, strict=True)
        ]
        finished = threading.Semaphore(0)
        for f in futures:
            f.add_done_callback(lambda _f: finished.release())
        left = len(futures)
        while left:
            if self._cancel.is_set():
                self.client.cancel(futures)
                raise Cancelled("cancelled")
            if finished.acquire(timeout=POLL_S):
                left -= 1
        return [f.result() for f in futures]
