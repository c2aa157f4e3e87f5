"""Where a study's points run: the Dask client (an embedded ``LocalCluster`` with mutual TLS,
or an existing scheduler named by ``HILS_DASK_SCHEDULER``) and what each Dask worker gets once
(the model files, the loaded kernels: ``StudyWorkerPlugin``). ``executor.py`` sends the points.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from hils.realtime.campaign import Campaign

SCHEDULER_ENV = "HILS_DASK_SCHEDULER"
WARM_UP_S = 0.05  # the plugin's run of the machine: enough to load every kernel

log = logging.getLogger(__name__)


def model_bundle(c: Campaign, models_dir: Path | None) -> dict[str, bytes]:
    """The model files the campaign names, relative to the models directory: its machine's
    directory, its cycle (CSV and sidecar) and, for a test, its bench (TOML and DBC)."""
    from hils.physics.model.cycle import default_models_dir, resolve_cycle
    from hils.physics.model.machine import resolve_machine

    root = Path(models_dir) if models_dir else default_models_dir()
    files: list[Path] = []
    machine = resolve_machine(c.machine, models_dir)
    files += [p for p in machine.parent.iterdir() if p.is_file() and p.suffix in (".toml", ".csv")]
    cycle = resolve_cycle(c.cycle, models_dir)
    files += [cycle, cycle.with_suffix(".toml")]
    if c.is_test:
        files += [root / "benches" / f"{c.bench.name}{s}" for s in (".toml", ".dbc")]
    out: dict[str, bytes] = {}
    for f in files:
        if f.is_file():
            with contextlib.suppress(ValueError):  # a file outside the models dir: not bundled
                out[str(f.resolve().relative_to(root.resolve()))] = f.read_bytes()
    return out


class StudyWorkerPlugin(WorkerPlugin):
    """Once per Dask worker: the study's model files unpacked, the numba kernels loaded."""

    name = "hils-study"

    def __init__(
        self, bundle: Mapping[str, bytes], campaign: Campaign, models_path: str | None
    ) -> None:
        self.bundle = dict(bundle)
        self.campaign = campaign
        self.models_path = models_path

    async def setup(self, worker: Any) -> None:
        # in a thread: a cold numba cache compiles for minutes, and the worker's event loop
        # must keep answering the scheduler's heartbeats meanwhile
        await asyncio.get_running_loop().run_in_executor(None, self._setup, worker)

    def _setup(self, worker: Any) -> None:
        if self.models_path:
            models = Path(self.models_path)
        else:
            models = Path(tempfile.mkdtemp(prefix="hils-study-models-"))
            for rel, data in self.bundle.items():
                p = models / rel
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
        worker.hils_models_dir = str(models)
        _warm(self.campaign, models)


def _warm(c: Campaign, models: Path) -> None:
    """Load the kernels a point of ``c`` runs (numba's cache; a cold one compiles here)."""
    from hils.physics.model.cycle import load_cycle
    from hils.physics.model.machine import load_machine
    from hils.physics.simulation import Simulation
    from hils.physics.solver.newmark import NewmarkSettings

    t0 = time.perf_counter()
    m = load_machine(c.machine, models, mode="simulation", overrides=c.machine_overrides)
    cycle = load_cycle(c.cycle, models)
    Simulation(m, NewmarkSettings(dt_s=c.dt_s), cycle=cycle).run(WARM_UP_S)
    log.info("hils study worker: kernels loaded in %.1f s", time.perf_counter() - t0)


def default_workers() -> int:
    """Worker processes of an embedded cluster: one per CPU this process may use."""
    return (
        len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    )


def cluster_security() -> Any:
    """The TLS settings of a connection to an existing cluster: ``HILS_DASK_TLS_CA_FILE``,
    ``HILS_DASK_TLS_CERT_FILE`` and ``HILS_DASK_TLS_KEY_FILE`` (mutual TLS, encryption
    required); none set: None (a plain ``tcp://`` cluster, the operator's choice)."""
    from distributed.security import Security

    files = {k: os.environ.get(f"HILS_DASK_TLS_{k.upper()}_FILE") for k in ("ca", "cert", "key")}
    if not any(files.values()):
        return None
    return Security(
        tls_ca_file=files["ca"],
        tls_client_cert=files["cert"],
        tls_client_key=files["key"],
        require_encryption=True,
    )


@contextlib.contextmanager
def _interrupts_here_only() -> Iterator[None]:
    """SIGINT ignored while the embedded cluster spawns its worker processes: they inherit
    it, so a Ctrl-C (sent to the whole foreground process group) reaches this process only,
    which cancels the study and closes the workers, instead of a traceback from each worker."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A client of the named scheduler (or ``HILS_DASK_SCHEDULER``), else of a fresh
    ``LocalCluster`` of ``workers`` processes on loopback, closed on exit.

    The embedded cluster speaks mutual TLS with a certificate made for it alone
    (``Security.temporary()``, in memory): a Dask scheduler runs any function a client sends,
    so another local process must not be able to connect to it (plain ``tcp://`` would let
    any local user run code as the console)."""
    from distributed import Client, LocalCluster
    from distributed.security import Security

    address = scheduler or os.environ.get(SCHEDULER_ENV) or None
    if address:
        security = cluster_security()
        if security is None and address.startswith("tcp://"):
            log.warning(
                "studies: %s is a plain tcp:// Dask scheduler: anyone who reaches it runs code "
                "on its workers; set HILS_DASK_TLS_*_FILE for a TLS cluster",
                address,
            )
        client = Client(address, timeout=30, set_as_default=False, security=security)
        try:
            yield client
        finally:
            client.close()
        return
    security = Security.temporary()
    with _interrupts_here_only():
        cluster = LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics) start even without a dashboard: on a
            # free loopback port, not 8787 (a UserWarning when another cluster holds it)
            scheduler_kwargs={"dashboard": False, "dashboard_address": "127.0.0.1:0"},
            silence_logs=logging.WARNING,
            security=security,
        )
    client = Client(cluster, set_as_default=False, security=security)
    try:
        yield client
    finally:
        client.close()
        cluster.close()
