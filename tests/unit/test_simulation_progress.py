"""A simulation run reports its progress: played in chunks, it gives the samples of one call
(both schemes; to 1e-9 of each signal's range: each chunk starts from the plant time the last
one summed, 0.7000000000000001 s here, so the cycle is read at times that differ by rounding and
a relief near its cracking point amplifies that to ~1e-10 of the range), and says how far it has
come after each chunk."""

from __future__ import annotations

import numpy as np
import pytest

from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import load_machine
from hils.physics.simulation import Simulation
from hils.physics.solver.newmark import NewmarkSettings
from hils.physics.verification.cosim import CoSimulation
from hils.realtime import simulation_run
from hils.realtime.simulation_run import run_in_chunks

DT_S = 0.001
DURATION_S = 2.5


def _build(scheme: str) -> Simulation | CoSimulation:
    cycle = load_cycle("digging-90deg")
    if scheme == "cosim":
        return CoSimulation(
            load_machine("excavator-20t", mode="hils-plant"), NewmarkSettings(DT_S), cycle=cycle
        )
    return Simulation(
        load_machine("excavator-20t", mode="simulation"), NewmarkSettings(DT_S), cycle=cycle
    )


@pytest.mark.parametrize("scheme", ["monolithic", "cosim"])
def test_chunks_give_the_samples_of_one_call(scheme: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(simulation_run, "PROGRESS_CHUNK_S", 0.7)  # chunks that do not divide it
    whole = _build(scheme).run(DURATION_S)
    seen: list[float] = []
    chunked = run_in_chunks(_build(scheme), DURATION_S, DT_S, seen.append)
    assert chunked.names == whole.names and chunked.completed and whole.completed
    assert chunked.data.shape == whole.data.shape == (int(DURATION_S / DT_S) + 1, len(whole.names))
    range_ = np.ptp(whole.data, axis=0)
    worst = np.max(np.abs(chunked.data - whole.data), axis=0)
    assert np.all(worst <= 1e-9 * range_ + 1e-300), whole.names[
        int(np.argmax(worst / (range_ + 1e-300)))
    ]
    assert seen == pytest.approx([0.7, 1.4, 2.1, 2.5], abs=1e-12)
