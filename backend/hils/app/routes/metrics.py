"""GET /metrics: Prometheus text exposition (``prometheus_client``, a registry of its own).

Login required like every route: a scraper sends ``Authorization: Bearer <token>`` of any
role (Prometheus: ``authorization: {credentials: ...}`` in the scrape config; a viewer
account is enough). Values are read at scrape time from the run manager and the database:

    hils_run_state                  safety state code of the active HILS run (0 when none)
    hils_runs_active{mode}          runs going now
    hils_run_steps                  control periods of the active HILS run so far
    hils_steps_total                HILS telemetry rows polled since the server started
    hils_run_missed_periods         deadline misses (skipped periods) of the active HILS run
    hils_missed_periods_total       deadline misses of every HILS run since the server started
    hils_step_time_p99_us           step time p99 over the last ~1 s of the active HILS run
    hils_lateness_p99_us            release lateness p99, same window
    hils_can_rx_rejected            frames rejected (CRC, counter, length, id), active run
    hils_can_tx_errors              send failures, active run
    hils_live_viewers               WebSocket viewers connected
    hils_live_dropped_total         times a slow viewer was reset to the latest state
    hils_virtual_bench_up           1 while the server's virtual bench process lives
    hils_runs_total{status}         runs in the database by status
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from fastapi import APIRouter, Request, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily, Metric
from sqlalchemy import func, select

from hils.app.core.deps import ViewerUser
from hils.app.core.tables import Run

router = APIRouter(tags=["metrics"])
NAN = float("nan")


class ConsoleCollector:
    def __init__(self, manager: Any, session_factory: Any) -> None:
        self.manager = manager
        self.session_factory = session_factory

    def collect(self) -> Iterator[Metric]:
        m = self.manager
        hils = m.hils_run() if m is not None else None
        health = hils.health.health() if hils is not None and hils.health is not None else {}
        last = hils.health.last if hils is not None and hils.health is not None else {}

        def gauge(name: str, doc: str, value: Any) -> GaugeMetricFamily:
            return GaugeMetricFamily(name, doc, value=NAN if value is None else float(value))

        yield gauge(
            "hils_run_state", "safety state code of the active HILS run", last.get("run_state", 0)
        )
        active = GaugeMetricFamily("hils_runs_active", "runs going now", labels=["mode"])
        runs = list(m.active.values()) if m is not None else []
        for mode in ("hils", "simulation"):
            active.add_metric([mode], sum(r.mode == mode for r in runs))
        yield active
        yield gauge(
            "hils_run_steps", "control periods of the active HILS run", health.get("steps", 0)
        )
        steps = m.steps_total if m is not None else 0
        yield CounterMetricFamily("hils_steps", "HILS telemetry rows polled", value=steps)
        missed = last.get("missed_periods", 0) or 0
        yield gauge("hils_run_missed_periods", "deadline misses of the active HILS run", missed)
        done = m.missed_periods_total if m is not None else 0
        yield CounterMetricFamily("hils_missed_periods", "deadline misses", value=done + missed)
        yield gauge(
            "hils_step_time_p99_us", "step time p99, last ~1 s", health.get("step_time_p99_us")
        )
        yield gauge(
            "hils_lateness_p99_us", "lateness p99, last ~1 s", health.get("lateness_p99_us")
        )
        yield gauge(
            "hils_can_rx_rejected",
            "CAN frames rejected, active run",
            last.get("can_rx_rejected", 0),
        )
        yield gauge(
            "hils_can_tx_errors", "CAN send failures, active run", last.get("can_tx_errors", 0)
        )
        hub = m.hub if m is not None else None
        yield gauge("hils_live_viewers", "WebSocket viewers", len(hub.clients) if hub else 0)
        dropped = hub.dropped_total if hub else 0
        yield CounterMetricFamily("hils_live_dropped", "slow viewers reset", value=dropped)
        up = m is not None and m.bench.running()
        yield gauge("hils_virtual_bench_up", "virtual bench process alive", int(up))
        by_status = CounterMetricFamily("hils_runs", "runs by status", labels=["status"])
        with self.session_factory() as db:
            for status, n in db.execute(select(Run.status, func.count()).group_by(Run.status)):
                by_status.add_metric([status], n)
        yield by_status


@router.get("/metrics", response_class=Response, responses={200: {"content": {"text/plain": {}}}})
def metrics(request: Request, _user: ViewerUser) -> Response:
    registry = CollectorRegistry(auto_describe=False)
    state = request.app.state
    registry.register(ConsoleCollector(getattr(state, "run_manager", None), state.session_factory))
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
