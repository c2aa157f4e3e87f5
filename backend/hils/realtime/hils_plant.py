"""The plant side of one HILS step: the schedule's inputs, the machine, the load torque request.

The machine runs in ``hils-plant`` mode (``hils.physics.model.machine``): the motor shaft angle is
prescribed by the speed measured on the bench and the load torque is the reaction on it,
``shaft_torque_Nm`` (positive brakes a positively turning motor, the sign of ``TorqueCmd``).

Inertia compensation: the bench shaft carries the dynamometer's rotor ``J_d`` besides the motor's.
The real machine has no such inertia, so the torque the dynamometer must apply is the plant's
load torque minus what accelerating ``J_d`` already costs the motor::

    T_cmd = T_shaft - J_d alpha_f,     alpha_f: measured acceleration, first-order filtered

``alpha`` is the backward difference of the measured speed over one period, filtered with
``tau = ACCEL_FILTER_S`` (the resolver reading's noise, 0.02 rad/s per sample, would otherwise
put 2 kN m/s^2-class noise times J_d on the command).

Delay compensation: the speed reaches the plant late (sampled up to a period before the step)
and its torque reaches the shaft late (CAN, then the dynamometer's torque lag). The loop's
delay takes damping from the reducer's torsion mode (19.6 Hz); the plant is therefore driven
with the measured speed extrapolated over the loop delay ``t_d``::

    omega_plant = omega_measured + t_d alpha_f

Measured in-process on the digging cycle (1 ms, J_d = 0.1 kg m2, 1 ms dyno lag, resolver noise):
shaft torque error vs the offline simulation 1.31 % RMS of its range without either
compensation, 0.45 % with inertia compensation and t_d = 2 ms.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from hils.physics.model.machine import load_machine
from hils.physics.simulation import Simulation, SimulationDiverged
from hils.physics.solver.newmark import NewmarkSettings

from .sequence_player import SequencePlayer
from .test_sequence import ParameterWrite

if TYPE_CHECKING:
    from .campaign import Campaign

ACCEL_FILTER_S = (
    0.004  # E: 4 ms, above the 1 ms period and the 1 ms dyno lag, far below the swing dynamics
)


class HilsPlant:
    """The plant a HILS worker (or the offline loop of a test) advances once per period with
    the measured speed, playing the campaign's compiled schedule (``test_sequence``): the
    cycle repetitions times for a campaign without steps."""

    def __init__(
        self,
        campaign: Campaign,
        compensation_inertia_kg_m2: float = 0.0,
        delay_compensation_s: float = 0.0,
        models_dir: str | None = None,
    ) -> None:
        from pathlib import Path

        from .test_sequence import compile_schedule

        md = Path(models_dir) if models_dir else None
        c = campaign
        self.machine = load_machine(c.machine, md, mode="hils-plant", overrides=c.machine_overrides)
        self.sim = Simulation(self.machine, NewmarkSettings(c.dt_s))
        self.dt_s = c.dt_s
        self.signal_names = list(self.sim.signal_names)
        self.schedule = compile_schedule(c, self.machine.model.input_names, self.signal_names, md)
        self.player = SequencePlayer(self.schedule)
        self.i_shaft = self.signal_names.index("shaft_torque_Nm")
        self.j_comp = float(compensation_inertia_kg_m2)
        self.t_delay = float(delay_compensation_s)
        self.alpha_gain = 1.0 - math.exp(-c.dt_s / ACCEL_FILTER_S)
        self.steps = 0
        self.ok = True
        self.error = ""
        self._speed_prev = 0.0
        self._alpha_f = 0.0

    def warm_up(self) -> None:
        """Compile (or load from the numba cache) the step before the loop, then reset."""
        self.sim.step(0.0, self.schedule.pilots[0])
        self.sim.reset()

    @property
    def signals(self) -> np.ndarray:
        return self.sim.sig

    @property
    def time_s(self) -> float:
        return self.steps * self.dt_s

    @property
    def finished(self) -> bool:
        return self.player.finished

    def speed_target(self) -> float:
        """The schedule's motor speed target for the coming step (held at the end)."""
        return self.player.speed_target()

    def write(self, w: ParameterWrite) -> None:
        """A set_parameter step's entry: one packed element parameter of the running plant."""
        self.sim.groups[w.group].P[w.row, w.column] = w.value

    def step(self, speed_measured_rad_per_s: float) -> float:
        """Advance one period; returns the load torque request [N m] (NaN once diverged)."""
        if not self.ok:
            return math.nan
        alpha = (speed_measured_rad_per_s - self._speed_prev) / self.dt_s
        self._speed_prev = speed_measured_rad_per_s
        self._alpha_f += self.alpha_gain * (alpha - self._alpha_f)
        pilots, _ = self.player.inputs()
        try:
            sig = self.sim.step(speed_measured_rad_per_s + self.t_delay * self._alpha_f, pilots)
        except SimulationDiverged as exc:
            self.ok = False
            self.error = str(exc)
            return math.nan
        self.steps += 1
        self.player.after_step(sig, self.time_s)
        return float(sig[self.i_shaft]) - self.j_comp * self._alpha_f
