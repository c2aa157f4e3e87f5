"""``hils bench virtual``: the virtual bench as its own process, reachable on 127.0.0.1 only.

It starts a socketcand-protocol hub (the bench's "CAN bus"), joins it with python-can like any
other node, starts the fault-injection control socket, then prints one JSON line on stdout::

    {"event": "listening", "host": "127.0.0.1", "can_port": 29536, "channel": "vcan0",
     "control_port": 41234, "pid": 1234}

so a parent (the run session, a test) learns the ports it got (port 0 = any free port). It
serves until SIGTERM or SIGINT, then disables both drives and exits 0.

The bench stands in for hardware, so by default it runs like the worker: GC frozen after
set-up, SCHED_FIFO (priority 70, below the worker's 80) on CPU 0, memory locked, each where the
OS permits (what was granted is in the announce line's "realtime"). Measured before this: a
21 ms stall of the bench process under load tripped the worker's 20 ms feedback watchdog.
"""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path
from typing import Any

from .bus import open_bus
from .faults import ControlServer, FaultInjector, parse_fault_spec
from .settings import load_bench
from .socketcand_server import SocketcandHub, check_loopback
from .virtual_bench import VirtualBench

SWITCH_INTERVAL_S = 0.0002  # hub thread and bench loop share the GIL: hand it over quickly
JOIN_TIMEOUT_S = 5.0
BENCH_CPU = 0  # the HILS worker takes CPU 1 by default (campaign [realtime] cpu)
BENCH_FIFO_PRIORITY = 70  # below the worker's 80: the loop under test comes first


def serve_virtual_bench(
    bench: str = "virtual-bench",
    machine: str = "excavator-20t",
    host: str = "127.0.0.1",
    port: int = 0,
    control_port: int = 0,
    fault_specs: tuple[str, ...] = (),
    models_dir: Path | None = None,
    realtime: bool = True,
) -> int:
    import tomllib

    from hils.physics.machine import resolve_machine
    from hils.physics.motor_params import read_inverter, read_motor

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
    hub = SocketcandHub(host, port).start()
    bus = open_bus(settings.bus, host=host, port=hub.port)
    hub.wait_for_clients(1, timeout_s=JOIN_TIMEOUT_S)
    control = ControlServer(faults, vb.status, host, control_port).start()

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
    }
    if realtime:
        # the bench plays hardware: it must not be starved by the console's other processes
        from hils.realtime.clock import apply_realtime_policy, freeze_gc

        announce["realtime"] = apply_realtime_policy(BENCH_CPU, BENCH_FIFO_PRIORITY, True)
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
