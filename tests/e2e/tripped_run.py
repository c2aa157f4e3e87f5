"""A tripped HILS run's record made by the real safety supervisor, for the browser tests that
must not run the 1 kHz loop (no real-time worker, no bench here).

``record_tripped_run(server, run_id)`` drives ``SafetySupervisor`` with the virtual bench's
limits (models/benches/virtual-bench.toml, the default campaign limits) through arm, start and
a measured motor speed that ramps past the motor_speed trip level, until the fault ramp has
disabled the drives. What it returns and stores is what the worker would report: the first
trip (``Trip.to_dict``), the trips, the supervisor's events, the limits (``SafetyConfig.to_dict``)
and the final plant time; the trace holds the speeds and torques of the same updates. The row
goes into the console's database through ``run_store.apply_final_record``, the path a run's end
takes.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np

DT_S = 0.001  # the worker's control period [s]
ARM_AT_S = 0.010
OVERSPEED_FROM_S = 0.200  # the measured speed starts to run away here [s]
OVERSPEED_RATE_RAD_PER_S2 = 2000.0


def supervised_trip() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(final record, trace columns) of a run that trips on motor overspeed."""
    from hils.bench.settings import load_bench
    from hils.realtime.safety import RunState, SafetySupervisor
    from hils.realtime.safety_config import SafetyConfig

    bench = load_bench("virtual-bench")
    cfg = SafetyConfig.from_dict(None, bench.ratings, bench.feedback_timeout_s, bench.safety)
    sup = SafetySupervisor(cfg, DT_S)
    rows: list[tuple[float, ...]] = []
    events: list[list[Any]] = []
    k = 0
    while True:
        t = k * DT_S
        speed = 20.0 + max(0.0, t - OVERSPEED_FROM_S) * OVERSPEED_RATE_RAD_PER_S2
        cmd = sup.update(t, speed, 150.0, 150.0, 20.0, DT_S, True, False, False)
        rows.append((t, speed, 150.0, cmd.torque_Nm, cmd.speed_rad_per_s, float(sup.state)))
        if sup.state is RunState.IDLE and t >= ARM_AT_S:
            sup.arm(inverter_ready=True, dyno_ready=True)
            sup.start()
        events += [[e.t_s, e.kind, e.text] for e in sup.drain_events()]
        if sup.state is RunState.FAULTED and not sup.ramping:
            break
        k += 1
        assert t < 5.0, "the supervisor did not trip"
    trip = sup.first_trip
    assert trip is not None
    stats = {
        "state": sup.state.name.lower(),
        "first_trip": trip.to_dict(),
        "trips": [x.to_dict() for x in sup.trips],
        "plant_steps": k,
        "plant_time_s": k * DT_S,
        "periods": k + 1,
        "missed_periods": 0,
        "safety": cfg.to_dict(),
        "link_lost": False,
    }
    names = (
        "time_s",
        "speed_measured_rad_per_s",
        "shaft_torque_Nm",
        "torque_command_Nm",
        "speed_request_rad_per_s",
        "run_state",
    )
    data = np.array(rows)
    trace = {n: data[:, i] for i, n in enumerate(names)}
    trace["motor_speed_rad_per_s"] = trace["speed_measured_rad_per_s"]
    record = {
        "status": "faulted",
        "cause": trip.cause,
        "first_trip": trip.to_dict(),
        "statistics": stats,
        "events": events,
    }
    return record, trace


def record_tripped_run(data_dir: Any, run_id: str) -> dict[str, Any]:
    """Store the tripped run in the console at ``data_dir`` (its HILS_DATA_DIR); its record."""
    from sqlalchemy import create_engine
    from sqlalchemy.orm import sessionmaker

    from hils.app.core.tables import Run
    from hils.app.core.tables import utc_now as db_now
    from hils.app.runs.run_store import apply_final_record
    from hils.traces import write_trace

    record, trace = supervised_trip()
    run_dir = data_dir / "runs" / run_id
    write_trace(run_dir / "trace.parquet", trace)
    ended = datetime.now(UTC)  # the run lasted its plant time (a real-time run)
    started = ended - timedelta(seconds=record["statistics"]["plant_time_s"])
    record.update(started_at=started.isoformat(), ended_at=ended.isoformat())
    engine = create_engine(f"sqlite:///{data_dir / 'hils.db'}")
    with sessionmaker(engine)() as db:
        row = Run(
            id=run_id,
            campaign_name="demo-hils",
            document={},
            mode="hils",
            status="created",
            cause="",
            created_at=db_now(),
            run_dir=str(run_dir),
        )
        db.add(row)
        apply_final_record(db, row, record)
        db.commit()
    engine.dispose()
    return record
