"""``hils bench virtual``: the virtual bench as its own process, reachable on 127.0.0.1 only.

It starts a socketcand-protocol hub (the bench's "CAN bus", a child process), joins it with
python-can like any other node, starts the authenticated control socket, then prints one JSON
line on stdout::

    {"event": "listening", "host": "127.0.0.1", "can_port": 29536, "channel": "vcan0",
     "control_port": 41234, "pid": 1234, "secret_file": "/tmp/hils-bench-x/bench-secrets.json"}

so a parent (the run session, a test) learns the ports it got (port 0 = any free port). It
serves until SIGTERM or SIGINT, then disables both drives and exits 0.

Secrets: ``--secret-file`` names the per-start secret file (``bench_secrets``) its starter
wrote (or, when it does not exist, where the bench writes a new one: docker-compose's bench
shares it with the console through a volume); without one the bench writes a new one into a
private temp directory and announces its path. The hub admits only the nodes holding a hub
token (the bench and the worker), the control socket only clients holding the control token.

The bench stands in for hardware, so while a run needs it (``VirtualBench.active``) it runs
like the worker: SCHED_FIFO at the bench file's ``bench_fifo_priority`` (below the worker's),
its control thread and its hub too (a normal-priority thread holding the GIL while CPU hogs
preempt it stalled the bench past the worker's 20 ms watchdog: priority inversion, measured);
while idle all three drop back to normal priority and it publishes only every heartbeat
period. GC frozen after set-up. Memory is not locked (mlockall(MCL_FUTURE) makes every later
allocation, a thread stack, a socket buffer, fault in at once while the bench loop waits).
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from .bench_secrets import new_secret_file, open_or_create
from .bus import open_bus
from .control import ControlServer
from .faults import FaultInjector, parse_fault_spec
from .settings import load_bench
from .socketcand_server import JOIN_SETTLE_S, check_loopback
from .virtual_bench import VirtualBench

SWITCH_INTERVAL_S = 0.0002  # the control-socket thread shares the GIL: hand it over quickly
PR_SET_PDEATHSIG = 1  # prctl option: signal the child when its parent dies
HUB_START_TIMEOUT_S = 10.0
HUB_SETTLE_S = 2 * JOIN_SETTLE_S


class HubProcess:
    """The bench's CAN bus: ``python -m hils.bench.socketcand_server`` as a child process.

    Its own process, not a thread of the bench: sharing the bench's GIL (and, under SCHED_FIFO,
    its CPU) put milliseconds of handover latency on frames (measured: round trip p99 15 ms with
    the hub as a thread under FIFO, against 2.2 ms unpinned).
    """

    def __init__(self, host: str, port: int, secret_file: str) -> None:
        args = [
            sys.executable,
            "-m",
            "hils.bench.socketcand_server",
            "--host",
            host,
            "--port",
            str(port),
            "--secret-file",
            secret_file,
        ]
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, text=True, preexec_fn=_die_with_parent
        )
        assert self.proc.stdout is not None
        deadline = time.monotonic() + HUB_START_TIMEOUT_S
        for line in self.proc.stdout:
            m = re.search(r"listening on [\d.]+:(\d+)", line)
            if m:
                self.port = int(m.group(1))
                break
            if time.monotonic() > deadline:
                break
        else:
            raise RuntimeError("the socketcand hub did not start")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class BenchPriority:
    """SCHED_FIFO at ``priority`` for the bench's threads and its hub while active, normal
    priority while idle (``priority`` 0: always normal). ``refused`` keeps the last refusal."""

    def __init__(self, priority: int, thread_ids: list[int], pids: list[int]) -> None:
        self.priority = priority
        self.thread_ids = list(thread_ids)
        self.pids = list(pids)  # every thread of these processes (the hub's selector thread)
        self.active = False
        self.refused = ""

    def targets(self) -> list[int]:
        """The bench's threads and every thread of the other processes now. A scheduling
        policy is per thread: setting it on a pid alone would leave the hub's forwarding
        thread (started before) at normal priority, delayed behind any busy program."""
        from hils.timing.clock import thread_ids

        tids = list(self.thread_ids)
        for pid in self.pids:
            tids += thread_ids(pid) or [pid]
        return tids

    def set_active(self, active: bool) -> None:
        from hils.timing.clock import set_fifo_priority

        if self.priority <= 0 or active is self.active:
            return
        self.active = active
        for tid in self.targets():
            why = set_fifo_priority(tid, self.priority if active else 0)
            if why:
                self.refused = why


def _die_with_parent() -> None:
    """In the hub child before exec: SIGTERM when the bench dies (even by SIGKILL). The signal
    follows the creating *thread*: the bench starts its hub from its main thread."""
    import ctypes

    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def serve_virtual_bench(
    bench: str = "virtual-bench",
    machine: str = "excavator-20t",
    host: str = "127.0.0.1",
    port: int = 0,
    control_port: int = 0,
    fault_specs: tuple[str, ...] = (),
    models_dir: Path | None = None,
    realtime: bool = True,
    secret_file: str | None = None,
) -> int:
    import tomllib

    from hils.physics.elements.motor_params import read_inverter, read_motor
    from hils.physics.model.machine import resolve_machine

    host = check_loopback(host)
    settings = load_bench(bench, models_dir)
    mfile = resolve_machine(machine, models_dir)
    doc = tomllib.loads(Path(mfile).read_text())
    motor = read_motor(doc["motor"], str(mfile))
    inverter = read_inverter(doc["inverter"], str(mfile))
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    faults = FaultInjector()
    vb = VirtualBench(settings, motor, inverter, faults)
    vb.schedule = sorted(parse_fault_spec(s) for s in fault_specs)
    t0 = time.monotonic()
    print(
        "virtual bench: compiling or loading the stand's kernels (a cold numba cache: ~1 min)",
        file=sys.stderr,
        flush=True,
    )
    vb.stand.warm_up()
    print(
        f"virtual bench: kernels ready in {time.monotonic() - t0:.1f} s",
        file=sys.stderr,
        flush=True,
    )
    secrets = open_or_create(secret_file) if secret_file else new_secret_file()
    if realtime:
        from hils.timing.clock import keep_off_cpu

        # the bench plays hardware on another CPU than the worker's (its hub, started next,
        # inherits it): on the worker's CPU it could only wait, or hold that CPU in the kernel
        keep_off_cpu(settings.realtime.worker_cpu)
    hub = HubProcess(host, port, str(secrets.path))
    bus = open_bus(
        settings.bus,
        host=host,
        port=hub.port,
        secret_file=str(secrets.path),
        node="bench",
    )
    time.sleep(HUB_SETTLE_S)  # the hub delivers frames to a new client after its settle time
    control = ControlServer(
        faults,
        vb.status,
        secrets.control,
        host,
        control_port,
        on_session=vb.expect_session,
    ).start()
    priority = BenchPriority(
        settings.realtime.bench_fifo_priority if realtime else 0,
        [0, control.native_id or 0],
        [hub.proc.pid],
    )
    vb.on_activity = priority.set_active

    def _stop(signum: int, frame: Any) -> None:
        vb.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    announce = {
        "event": "listening",
        "host": host,
        "can_port": hub.port,
        "channel": settings.bus.channel,
        "control_port": control.port,
        "pid": os.getpid(),
        "bench": settings.name,
        "machine": machine,
        "secret_file": str(secrets.path),
        "realtime": {"fifo_priority_while_active": priority.priority},
    }
    if realtime:
        from hils.timing.clock import freeze_gc

        freeze_gc()
    print(json.dumps(announce), flush=True)
    try:
        vb.serve(bus)
    finally:
        vb.inverter.command(False, 0, False)
        vb.dyno.command(False, 0, False)
        control.close()
        bus.shutdown()
        hub.stop()
    return 0
