"""Studies on a real Dask cluster: the same numbers as the points run serially, a worker killed
mid-study, a cancelled study resumed with only its missing points, a changed design refused.

Everything on loopback with ports chosen by the OS; every process started here is killed in
its fixture's ``finally``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import hils
from hils.physics.model.machine import default_models_dir
from hils.realtime.campaign import Campaign, load_campaign
from hils.studies import results_store
from hils.studies.cluster import dask_client
from hils.studies.executor import Progress, StudyRunner
from hils.studies.point_run import run_point
from hils.studies.study_spec import Study, parse_study

STIFFNESS = "reducer.torsional_stiffness_N_m_per_rad"
DASK = Path(sys.executable).parent / "dask"


def campaign(dt_s: float) -> Campaign:
    c = load_campaign(default_models_dir() / "campaigns" / "demo-simulation.toml")
    return dataclasses.replace(c, dt_s=dt_s)


def study(n: int, seed: int = 1, per_task: int = 0, trace: bool = False) -> Study:
    return parse_study(
        {
            "study": {"name": "cluster-test", "campaign": "demo-simulation"},
            "space": {"design": "lhs", "samples": n, "seed": seed},
            "parameters": [
                {"key": STIFFNESS, "min": 2.5e7, "max": 1e8, "scale": "log"},
                {"key": "cycle.time_scale", "min": 0.8, "max": 1.25},
            ],
            "outputs": {
                "figures": [
                    "shaft_torque_peak_Nm",
                    "shaft_torque_rms_Nm",
                    "swing_energy_in_J",
                    "swing_energy_recovered_fraction",
                    "electrical_energy_drawn_J",
                ],
                "trace_signals": ["shaft_torque_Nm"] if trace else [],
                "trace_every_s": 0.1,
            },
            "execution": {"points_per_task": per_task},
        }
    )


def stored_indices(out: Path) -> list[int]:
    """Every index in every batch file (a point stored twice would appear twice)."""
    idx: list[int] = []
    for f in sorted((out / "points").glob("batch-*.parquet")):
        idx += pq.read_table(f, columns=["index"]).column("index").to_pylist()
    return sorted(idx)


@pytest.fixture(scope="module")
def local_client() -> Iterator[Any]:
    with dask_client(workers=2) as client:
        yield client


def test_a_study_on_two_workers_equals_the_points_run_serially(local_client, tmp_path):
    s, c = study(20, trace=True), campaign(0.01)
    runner = StudyRunner(s, c, tmp_path / "st")
    out = runner.run(local_client)
    assert out.state == "completed" and out.progress.done == 20 and out.progress.failed == 0
    assert out.progress.workers == 2
    rows = results_store.read_rows(tmp_path / "st")
    assert [r["index"] for r in rows] == list(range(20))
    worst = 0.0
    for r in rows:
        values = dict(zip(runner.keys, map(float, runner.points[r["index"]]), strict=True))
        serial = run_point(s, c, r["index"], values)
        assert serial["status"] == "ok" == r["status"]
        for name, v in serial["figures"].items():
            got = r[f"f:{name}"]
            assert math.isfinite(v) and math.isfinite(got)
            worst = max(worst, abs(got - v) / max(abs(v), 1e-300))
        trace = results_store.point_trace(tmp_path / "st", r["index"])
        assert trace is not None and trace["shaft_torque_Nm"] == serial["trace"]["shaft_torque_Nm"]
    assert worst <= 1e-12, worst
    print(f"worst relative difference cluster vs serial: {worst:.3g}")  # bitwise: 0


def test_a_cancelled_study_resumes_with_only_its_missing_points(local_client, tmp_path):
    n, k = 16, 5
    s, c, d = study(n, per_task=1), campaign(0.01), tmp_path / "st"
    first = StudyRunner(s, c, d)

    def stop_after_k(p: Progress) -> None:
        if p.done >= k:
            first.cancel()

    first.on_progress = stop_after_k
    out = first.run(local_client)
    assert out.state == "cancelled"
    before = results_store.done_indices(d)
    stored = len(before)
    assert k <= stored < n
    computed: list[int] = []
    second = StudyRunner(s, c, d, on_batch=lambda rs: computed.extend(r["index"] for r in rs))
    assert len(second.pending()) == n - stored
    out2 = second.run(local_client)
    assert out2.state == "completed" and out2.progress.resumed == stored
    assert sorted(computed) == sorted(set(range(n)) - before)  # only the missing points
    assert stored_indices(d) == list(range(n))  # every point once
    table = results_store.results_table(d)
    assert table.column("index").to_pylist() == list(range(n))

    with pytest.raises(results_store.StudyDirMismatch):  # the design changed: refused
        StudyRunner(study(n, seed=2, per_task=1), c, d)
    fresh = StudyRunner(study(n, seed=2, per_task=1), c, d, fresh=True)
    assert fresh.pending() == list(range(n)) and stored_indices(d) == []


# ---------------------------------------------------------------------------- external cluster
def _kill_group(p: subprocess.Popen) -> None:
    if p.poll() is None:
        with contextlib.suppress(ProcessLookupError):  # gone already
            os.killpg(p.pid, signal.SIGKILL)
    p.wait(timeout=10)


@pytest.fixture
def external_cluster(tmp_path) -> Iterator[tuple[str, list[subprocess.Popen]]]:
    """``dask scheduler`` and two ``dask worker`` processes (each with its nanny, in its own
    process group), importing ``hils`` from this checkout; yields (address, workers)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(hils.__file__).resolve().parents[1]), env.get("PYTHONPATH", "")]
    )
    sched_file = tmp_path / "scheduler.json"
    log = (tmp_path / "dask.log").open("w")
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        p = subprocess.Popen(
            [str(DASK), *args], env=env, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=True, cwd=tmp_path,
        )  # fmt: skip
        procs.append(p)
        return p

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--dashboard-address", "127.0.0.1:0",
              "--scheduler-file", str(sched_file))  # fmt: skip
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), (tmp_path / "dask.log").read_text()
        address = json.loads(sched_file.read_text())["address"]
        workers = [
            start("worker", "--nworkers", "1", "--nthreads", "1", "--no-dashboard",
                  "--host", "127.0.0.1", "--scheduler-file", str(sched_file))
            for _ in range(2)
        ]  # fmt: skip
        yield address, workers
    finally:
        for p in reversed(procs):
            _kill_group(p)
        log.close()


def test_a_worker_killed_mid_study_every_point_stored_once(external_cluster, tmp_path):
    address, workers = external_cluster
    n, kill_after = 12, 3
    s, c, d = study(n, per_task=1), campaign(0.001), tmp_path / "st"
    with dask_client(address) as client:
        client.wait_for_workers(2, timeout=60)
        killed: list[float] = []
        runner = StudyRunner(s, c, d)

        def kill_one(p: Progress) -> None:
            if p.done >= kill_after and not killed:
                os.killpg(workers[0].pid, signal.SIGKILL)  # the nanny and its worker: gone
                killed.append(time.monotonic())

        runner.on_progress = kill_one
        out = runner.run(client)
        assert killed, "the study ended before the kill"
        assert out.state == "completed", out.error
        assert out.progress.done == n and out.progress.failed == 0
        assert out.progress.workers == 1  # the killed worker did not come back
    assert stored_indices(d) == list(range(n))  # every point, each stored once
    rows = results_store.read_rows(d)
    assert all(r["status"] == "ok" for r in rows)
    assert np.isfinite([r["f:shaft_torque_peak_Nm"] for r in rows]).all()
