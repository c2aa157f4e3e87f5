"""The co-simulation baseline (``cosim.py``): same surface and signals as ``Simulation``, and
first-order convergence toward the monolithic solution as the exchange step shrinks.

Reference: the monolithic Newmark step at 0.05 ms (``study.REFERENCE_DT``; second order and
within ~2e-5 % of scipy Radau there, see ``study.py``). Window 0-3 s: the dig (arm and bucket
moving, boom modulating) with no swing, so the reference costs ~1.5 s.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hils.physics.model.cycle import load_cycle
from hils.physics.model.machine import load_machine
from hils.physics.simulation import Simulation, SimulationDiverged
from hils.physics.solver.newmark import NewmarkSettings
from hils.physics.verification.cosim import CoSimulation
from hils.physics.verification.study import REFERENCE_DT, STROKES, _errors, run_scheme

WINDOW_S = 3.0
DTS = (5e-4, 2.5e-4, 1e-4)


@pytest.fixture(scope="module")
def machine():
    return load_machine("excavator-20t")


@pytest.fixture(scope="module")
def cycle():
    return load_cycle("digging-90deg")


@pytest.fixture(scope="module")
def reference(machine, cycle):
    ref, _ = run_scheme(machine, cycle, "monolithic", REFERENCE_DT, WINDOW_S)
    ranges = {s: float(np.ptp(ref[s])) or 1.0 for s in (*STROKES, "shaft_torque_Nm")}
    return ref, ranges


def test_same_signals_and_initial_state(machine, cycle):
    mono = Simulation(machine, NewmarkSettings(1e-3), cycle=cycle)
    co = CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle)
    assert co.signal_names == mono.signal_names
    np.testing.assert_array_equal(co.sig, mono.sig)
    # the exchanged force at t = 0 is the chambers' force holding the pose (signals' sign)
    for k, c in enumerate(("boom", "arm", "bucket")):
        f = mono.signal(f"{c}_cylinder_force_N")
        assert co.cylinder_forces_N[k] == pytest.approx(-f, rel=1e-9, abs=1e-6)


def test_step_matches_run(machine, cycle):
    a = CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle)
    b = CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle)
    tr = a.run(0.05)
    cols = list(cycle.columns)
    for n in range(50):
        row = cycle.at((n + 1) * 1e-3)
        pilots = np.array([row[cols.index(name)] for name in machine.input_names])
        b.step(row[cols.index("motor_speed_target_rad_per_s")], pilots)
    np.testing.assert_allclose(b.sig, tr.data[-1], rtol=1e-12, atol=1e-9)
    assert a.t == pytest.approx(b.t)


def test_hydraulic_dt_must_divide(machine, cycle):
    with pytest.raises(ValueError, match="divide"):
        CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle, hydraulic_dt_s=3e-4)
    with pytest.raises(ValueError, match="coupling"):
        CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle, coupling="magic")


def test_first_order_convergence_toward_monolithic(machine, cycle, reference):
    """Error ~ dt: the zero-order hold makes the exchanged force lag the state by O(dt).

    Measured (max error relative to the range, 0-3 s): boom 0.143, 0.070, 0.028 % at 0.5, 0.25,
    0.1 ms: slopes 1.0-1.05 for every stroke. First order, not the second order of each
    side's own Newmark step: the exchange error dominates.
    """
    ref, ranges = reference
    err = {}
    for dt in DTS:
        tr = CoSimulation(machine, NewmarkSettings(dt), cycle=cycle).run(WINDOW_S)
        assert tr.completed
        err[dt] = _errors(tr, ref, REFERENCE_DT, ranges)[0]
    for s in STROKES:
        e = [err[dt][s] for dt in DTS]
        assert e[0] > e[1] > e[2], (s, e)
        slope = float(np.polyfit(np.log(DTS), np.log(e), 1)[0])
        assert 0.85 < slope < 1.3, (s, slope, e)


def test_hydraulic_substeps_do_not_cure_the_exchange_error(machine, cycle, reference):
    """Ten hydraulic substeps per 1 ms exchange: same error (0.39 % vs 0.36 % on the boom).

    The error is in the exchange (force held over the mechanical step, velocity held over the
    hydraulic one), not in either side's integration.
    """
    ref, ranges = reference
    one = CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle).run(WINDOW_S)
    sub = CoSimulation(machine, NewmarkSettings(1e-3), cycle=cycle, hydraulic_dt_s=1e-4)
    tr = sub.run(WINDOW_S)
    assert sub.n_sub == 10 and tr.completed
    e1 = _errors(one, ref, REFERENCE_DT, ranges)[0]["boom_stroke_m"]
    e10 = _errors(tr, ref, REFERENCE_DT, ranges)[0]["boom_stroke_m"]
    assert 0.7 < e10 / e1 < 1.5, (e1, e10)


def test_divergence_is_reported(machine, cycle):
    """At 10 ms the exchange is unstable (the bucket mode, ~200 rad/s): completed=False."""
    co = CoSimulation(machine, NewmarkSettings(1e-2), cycle=cycle)
    tr = co.run(2.0)
    assert not tr.completed
    assert tr["time_s"][-1] < 1.0
    assert np.all(np.isfinite(tr.data))
    with pytest.raises(SimulationDiverged):
        for _ in range(200):
            co.step(0.0)
    assert math.isfinite(co.t)
