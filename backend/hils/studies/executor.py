"""Running a study's points on Dask distributed: an embedded ``LocalCluster`` or an existing
scheduler (``HILS_DASK_SCHEDULER=tcp://host:8786``), batched tasks, results stored as they come.

- **Where**: ``scheduler`` (or ``HILS_DASK_SCHEDULER``) names an existing cluster (``dask
  scheduler`` / ``dask worker`` by hand, dask-jobqueue, dask-kubernetes); without it a
  ``LocalCluster`` of ``workers`` processes (one thread each, on 127.0.0.1, no dashboard) is
  started for the study and closed after it.
- **What a worker needs**: the ``hils`` package. The model files the campaign names (machine
  directory, cycle, bench) travel with the study (``model_bundle``) and are unpacked once per
  worker by ``StudyWorkerPlugin``, which also loads the solver's numba kernels there once (a
  short run of the machine), so no point pays for them. ``models_path`` instead names a
  directory every worker reads (a shared path).
- **Batches**: points go in tasks of ``points_per_task`` (automatic: about
  ``TASKS_PER_WORKER`` tasks per worker, at most ``MAX_AUTO_BATCH`` points), so the
  scheduler's per-task cost (a few ms) stays small against the points' runs while the last
  tasks still spread over every worker (the tail of a study is at most one small task), and a
  lost worker costs only its tasks: Dask reruns them elsewhere (``retries``), and a batch
  computed twice is stored once.
- **Resume**: points already stored in the study directory are not sent again.
- **Cancel**: ``cancel()`` (any thread) or Ctrl-C stops sending and cancels the tasks not
  finished; a running batch sees its task cancelled and stops after its current point, and the
  run waits for that (``DRAIN_S`` at most) so that no worker is closed under a running point.
  What finished is stored.
- **Logs**: an embedded cluster logs warnings and errors only; its scheduler's HTTP endpoint
  (health, metrics; no dashboard) binds a free loopback port rather than trying 8787.
"""

from __future__ import annotations

import logging
import math
import os
import queue
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from distributed.worker import thread_state

from hils.realtime.campaign import Campaign

from . import results_store
from .cluster import StudyWorkerPlugin, model_bundle
from .design import design_points
from .study_spec import Study

TASKS_PER_WORKER = 24  # the tail: at most 1/24 of a worker's share waits on one task
MAX_AUTO_BATCH = 50
DRAIN_S = 30.0  # cancel: how long to wait for running batches to stop after their point
POLL_S = 0.2  # how often the run looks at cancel() while no batch completes
TASK_RETRIES = 3

log = logging.getLogger(__name__)


@dataclass
class Progress:
    """Where a study is: points done (this run and earlier), failed, rate and time left."""

    total: int
    done: int = 0
    failed: int = 0
    resumed: int = 0  # stored before this run started
    elapsed_s: float = 0.0
    workers: int = 0

    @property
    def rate_per_min(self) -> float:
        new = self.done - self.resumed
        return 60.0 * new / self.elapsed_s if self.elapsed_s > 0 and new > 0 else 0.0

    @property
    def eta_s(self) -> float | None:
        r = self.rate_per_min
        return 60.0 * (self.total - self.done) / r if r > 0 else None

    def as_dict(self) -> dict[str, Any]:
        return {
            "total": self.total,
            "done": self.done,
            "failed": self.failed,
            "resumed": self.resumed,
            "elapsed_s": round(self.elapsed_s, 3),
            "rate_per_min": round(self.rate_per_min, 2),
            "eta_s": None if self.eta_s is None else round(self.eta_s, 1),
            "workers": self.workers,
        }


@dataclass
class StudyOutcome:
    """How a study run ended: ``completed``, ``cancelled`` or ``failed`` (the cluster failed)."""

    state: str
    progress: Progress
    error: str = ""
    batches: list[Path] = field(default_factory=list)


def run_batch(
    study: Study, campaign: Campaign, batch: Sequence[tuple[int, dict[str, float]]]
) -> list[dict[str, Any]]:
    """A Dask task: the points of one batch, run one after another on this worker."""
    from distributed import get_worker

    from .point_run import run_point

    worker = get_worker()
    models = Path(worker.hils_models_dir)  # type: ignore[attr-defined]
    key = getattr(thread_state, "key", None)
    out: list[dict[str, Any]] = []
    for i, values in batch:
        ts = worker.state.tasks.get(key) if key is not None else None
        if ts is not None and ts.state == "cancelled":  # the study was cancelled: stop here
            break
        out.append(run_point(study, campaign, i, values, models))
    return out


def _running_keys(dask_worker: Any) -> list[str]:
    """The keys a worker's threads are running (cancelled ones still finishing included)."""
    return [str(ts.key) for ts in dask_worker.state.all_running_tasks]


def batch_size(n_points: int, n_workers: int, requested: int = 0) -> int:
    """Points per task: ``requested``, else about ``TASKS_PER_WORKER`` tasks per worker."""
    if requested > 0:
        return requested
    return max(1, min(MAX_AUTO_BATCH, math.ceil(n_points / max(1, n_workers * TASKS_PER_WORKER))))


def _n_workers(client: Any) -> int:
    """The workers connected now (the scheduler's count; no per-worker details fetched)."""
    return int(client.scheduler_info(n_workers=0).get("n_workers", 0))


class StudyRunner:
    """One run of a study (resuming what its directory holds) on a Dask client."""

    def __init__(
        self,
        study: Study,
        campaign: Campaign,
        out_dir: Path,
        models_dir: Path | None = None,
        models_path: str | None = None,
        on_batch: Callable[[list[dict[str, Any]]], None] | None = None,
        on_progress: Callable[[Progress], None] | None = None,
        fresh: bool = False,
        on_stage: Callable[[str], None] | None = None,
    ) -> None:
        self.study = study
        self.campaign = campaign
        self.out_dir = Path(out_dir)
        self.models_dir = models_dir
        self.models_path = models_path
        self.on_batch = on_batch
        self.on_progress = on_progress
        self.on_stage = on_stage  # a line before each stage (kernels loading, points running)
        self.points = design_points(study)
        self.keys = [p.key for p in study.parameters]
        self._cancel = threading.Event()
        header = {
            "study": study.to_dict(),
            "campaign": campaign.to_dict(),
            "fingerprint": results_store.fingerprint(self.points, self.keys),
            "points": int(len(self.points)),
        }
        results_store.prepare(self.out_dir, header, fresh=fresh)

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def pending(self) -> list[int]:
        done = results_store.done_indices(self.out_dir)
        return [i for i in range(len(self.points)) if i not in done]

    def batches(self, n_workers: int) -> list[list[tuple[int, dict[str, float]]]]:
        todo = self.pending()
        size = batch_size(len(todo), n_workers, self.study.points_per_task)
        rows = [(i, dict(zip(self.keys, map(float, self.points[i]), strict=True))) for i in todo]
        return [rows[k : k + size] for k in range(0, len(rows), size)]

    def run(self, client: Any) -> StudyOutcome:
        """Send the missing points, store each batch as it completes; blocks until the study
        is complete, cancelled (``cancel()`` or Ctrl-C), or the cluster failed."""
        t0 = time.perf_counter()
        stored = results_store.read_rows(self.out_dir)
        n_workers = max(1, _n_workers(client))
        prog = Progress(
            total=len(self.points),
            done=len(stored),
            failed=sum(r["status"] != "ok" for r in stored),
            resumed=len(stored),
            workers=n_workers,
        )
        self._report(prog)
        out = StudyOutcome("completed", prog)
        batches = self.batches(n_workers)
        if not batches:
            return out
        self._stage(f"loading the solver's kernels on {n_workers} worker(s)")
        client.register_plugin(
            StudyWorkerPlugin(
                model_bundle(self.campaign, self.models_dir), self.campaign, self.models_path
            ),
            name=StudyWorkerPlugin.name,
        )
        self._stage(f"running {sum(map(len, batches))} points in {len(batches)} tasks")
        t0 = time.perf_counter()  # the rate counts the points' runs, not the kernels' loading
        futures = client.map(
            run_batch,
            [self.study] * len(batches),
            [self.campaign] * len(batches),
            batches,
            retries=TASK_RETRIES,
            pure=False,
            key=[
                f"hils-study-{self.study.name}-{b[0][0]}-{os.getpid()}-{int(t0 * 1e3)}"
                for b in batches
            ],
        )
        try:
            self._collect(client, futures, prog, out, t0)
        except KeyboardInterrupt:  # Ctrl-C: as cancel(); what is stored stays
            self._cancel.set()
            out.state = "cancelled"
        finally:
            self._drain(client, futures)
        prog.elapsed_s = time.perf_counter() - t0
        if out.state == "completed" and self._cancel.is_set() and prog.done < prog.total:
            out.state = "cancelled"
        self._report(prog)
        return out

    def _collect(
        self, client: Any, futures: list[Any], prog: Progress, out: StudyOutcome, t0: float
    ) -> None:
        finished: queue.SimpleQueue[Any] = queue.SimpleQueue()
        for f in futures:
            f.add_done_callback(finished.put)
        pending, seen = len(futures), set[int]()
        while pending:
            if self._cancel.is_set():
                out.state = "cancelled"
                return
            try:
                fut = finished.get(timeout=POLL_S)
            except queue.Empty:
                continue
            pending -= 1
            try:
                results = fut.result()
            except Exception as exc:  # a task failed every retry: the cluster's problem
                out.state, out.error = "failed", f"{type(exc).__name__}: {exc}"
                return
            fresh = [r for r in results if r["index"] not in seen]
            seen.update(r["index"] for r in fresh)
            if not fresh:
                continue
            out.batches.append(
                results_store.write_batch(self.out_dir, fresh, self.keys, self.points)
            )
            prog.done += len(fresh)
            prog.failed += sum(r["status"] != "ok" for r in fresh)
            prog.elapsed_s = time.perf_counter() - t0
            prog.workers = max(1, _n_workers(client))
            if self.on_batch is not None:
                self.on_batch(fresh)
            self._report(prog)

    def _drain(self, client: Any, futures: list[Any]) -> None:
        """Cancel the unfinished tasks and wait (``DRAIN_S`` at most) until no worker runs one:
        a running batch stops after its current point (``run_batch``)."""
        left = [f for f in futures if not f.done()]
        if not left:
            return
        client.cancel(left)
        keys = {f.key for f in left}
        deadline = time.monotonic() + DRAIN_S
        while time.monotonic() < deadline:
            # the workers' own view: the scheduler forgets a cancelled task at once, while the
            # worker's thread still runs its current point
            running = client.run(_running_keys)
            if not any(k in keys for ks in running.values() for k in ks):
                return
            time.sleep(0.05)
        log.warning("study %s: tasks still running %.0f s after cancel", self.study.name, DRAIN_S)

    def _stage(self, text: str) -> None:
        if self.on_stage is not None:
            self.on_stage(text)

    def _report(self, prog: Progress) -> None:
        if self.on_progress is not None:
            self.on_progress(prog)
