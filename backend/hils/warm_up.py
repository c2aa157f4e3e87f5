"""Compile the numba kernels into the cache before anyone waits for them (``hils compile``).

A cold numba cache compiles the solver's kernels on their first call: a minute or more on a
2-core machine, which a user would otherwise spend in silence in front of a "starting" run, a
bench that does not answer, or a ``hils simulate`` that prints nothing. ``make run`` and
``make test`` call this first; from a warm cache it only loads (a few seconds).

What it calls, each once on the demo machine (every model shares these signatures):
the monolithic step in simulation mode, the hils-plant step the real-time worker runs, the
co-simulation baseline, and the virtual bench's motor stand. Each step prints its name and the
seconds it took, so the wait is never silent.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

NOTICE_AFTER_S = 3.0  # a warm cache loads a step's kernels in about a second
NOTICE_EVERY_S = 20.0
DEMO_MACHINE = "excavator-20t"
DEMO_CYCLE = "digging-90deg"


def _steps(models_dir: Path | None) -> list[tuple[str, Callable[[], object]]]:
    import tomllib

    from hils.bench.motor_stand import DynoParams, MotorStand
    from hils.physics.elements.motor_params import read_inverter, read_motor
    from hils.physics.model.cycle import load_cycle
    from hils.physics.model.machine import load_machine, resolve_machine
    from hils.physics.simulation import Simulation
    from hils.physics.solver.newmark import NewmarkSettings

    def plant(mode: str) -> Callable[[], object]:
        def run() -> object:
            machine = load_machine(DEMO_MACHINE, models_dir, mode=mode)
            cycle = load_cycle(DEMO_CYCLE, models_dir)
            sim = Simulation(machine, NewmarkSettings(0.001), cycle=cycle)
            return sim.run(0.005)

        return run

    def cosim() -> object:
        from hils.physics.verification.cosim import CoSimulation

        machine = load_machine(DEMO_MACHINE, models_dir, mode="simulation")
        cycle = load_cycle(DEMO_CYCLE, models_dir)
        return CoSimulation(machine, NewmarkSettings(0.001), cycle=cycle).run(0.005)

    def stand() -> object:
        doc = tomllib.loads(Path(resolve_machine(DEMO_MACHINE, models_dir)).read_text())
        motor, inverter = read_motor(doc["motor"], ""), read_inverter(doc["inverter"], "")
        s = MotorStand(motor, inverter, DynoParams(0.1, 0.01, 0.002), 0.0001)
        s.warm_up()
        return s

    return [
        ("simulation step (monolithic)", plant("simulation")),
        ("hils-plant step (real-time worker)", plant("hils-plant")),
        ("co-simulation baseline", cosim),
        ("virtual bench motor stand", stand),
    ]


def warm_up(models_dir: Path | None = None, echo: Callable[[str], None] = print) -> float:
    """Compile or load every kernel; returns the total seconds. ``echo`` gets one line per
    step (before: what is compiled; after: how long it took)."""
    echo(f"numba cache: {os.environ.get('NUMBA_CACHE_DIR', '(numba default)')}")
    t_all = time.monotonic()
    for name, run in _steps(models_dir):
        echo(f"  compiling or loading: {name} ...")
        t0 = time.monotonic()
        run()
        echo(f"  {name}: {time.monotonic() - t0:.1f} s")
    total = time.monotonic() - t_all
    echo(f"kernels ready in {total:.1f} s")
    return total


@contextlib.contextmanager
def compile_notice(echo: Callable[[str], None], what: str = "the solver") -> Iterator[None]:
    """Say so when the block takes longer than loading from a warm cache would: after
    ``NOTICE_AFTER_S`` one line ("compiling ... first run only"), then the elapsed time every
    ``NOTICE_EVERY_S``, and how long it took. A warm block prints nothing."""
    done = threading.Event()
    t0 = time.monotonic()
    said = threading.Event()

    def watch() -> None:
        if done.wait(NOTICE_AFTER_S):
            return
        said.set()
        echo(
            f"compiling {what} (first run on this machine or after an edit of the physics; "
            "a few minutes on 2 cores, `hils compile` does it ahead) ..."
        )
        while not done.wait(NOTICE_EVERY_S):
            echo(f"  still compiling: {time.monotonic() - t0:.0f} s")

    watcher = threading.Thread(target=watch, name="compile-notice", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        watcher.join()
        if said.is_set():
            echo(f"compiled {what} in {time.monotonic() - t0:.1f} s")
