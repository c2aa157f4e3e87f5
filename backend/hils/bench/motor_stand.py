"""The physics of the virtual bench: the swing PMSM under test on a shaft with a dynamometer.

The bench the HILS worker talks to is, physically::

      inverter ──▶ PMSM rotor J_m ════ shaft ════ dynamometer rotor J_d ◀── torque controller
      (speed PI,      T_e  ──▶                       ◀── T_dyno (first-order lag on T_cmd)
       current PI)

Both rotors sit on one stiff shaft (the coupling's torsion mode is far above the loop
bandwidth and is not modelled), so the shaft equation is the motor element's rotor row with
the dynamometer's inertia and viscous loss added to the rotor's::

    (J_m + J_d) thetadd_m + (C_m + C_d) thetad_m - T_e = -T_dyno

``T_dyno`` is the load torque the dynamometer applies, positive against positive rotation: the
same sign as the plant's ``shaft_torque_Nm`` (the reducer's torque on the motor row in
``kernels_motor``), so a HILS worker sends the plant's shaft torque as the command unchanged.
The dynamometer's torque control is a first-order lag ``tau_d dT_dyno/dt + T_dyno = T_cmd``,
discretized exactly per sub-step (``T += (1 - exp(-h/tau_d)) (T_cmd - T)``, the command held).

The PMSM, its iron-loss branch, the inverter drop and the inverter's speed and current loops
are the physics library's elements (``Kind.MOTOR``, ``Kind.SPEED_PI``, ``Kind.CURRENT_PI``)
with the parameters of the machine file's ``[motor]`` and ``[inverter]`` tables, integrated by
the library's compiled Newmark step: the same code that simulation mode runs, here on its own
five-DOF model ``(Q_q, Q_cq, theta_m, z_w, z_i)`` with the dynamometer torque as the external
force on ``theta_m``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit

from hils.physics.elements import kernels_motor as kmo
from hils.physics.elements.element import Element, Kind
from hils.physics.elements.motor_params import pack_current_pi, pack_motor, pack_speed_pi
from hils.physics.model.machine import MOTOR_DOFS, MOTOR_SPEED_INPUT
from hils.physics.solver.assembly import Model
from hils.physics.solver.bound_call import BoundCall
from hils.physics.solver.compiled import newmark_step, pack
from hils.physics.solver.compiled_data import (
    State,
    integrator,
    local_buffers,
    prescribed,
    workspace,
)
from hils.physics.solver.newmark import NewmarkSettings
from hils.physics.solver.sparsity import build_pattern


@dataclass(frozen=True)
class DynoParams:
    """The dynamometer as the stand's physics sees it."""

    rotor_inertia_kg_m2: float
    viscous_coefficient_N_m_s_per_rad: float
    torque_lag_s: float  # first-order lag of the torque control loop


class MotorStand:
    """PMSM + inverter controls + dynamometer on one shaft, stepped at ``step_s``.

    ``step(speed_target_rad_per_s, torque_command_Nm, enable)`` advances one sub-step. With
    ``enable`` False the inverter performs a quick stop: its speed target is zero (the drive
    brakes the shaft to rest and holds it, as a CiA 402 drive's quick-stop does), whatever the
    HILS computer commands.
    """

    def __init__(
        self,
        motor: Mapping[str, float],
        inverter: Mapping[str, float],
        dyno: DynoParams,
        step_s: float,
    ) -> None:
        self.dyno = dyno
        self.settings = NewmarkSettings(step_s)
        stand_motor = dict(motor)
        stand_motor["rotor_inertia"] = motor["rotor_inertia"] + dyno.rotor_inertia_kg_m2
        stand_motor["viscous_coefficient"] = (
            motor["viscous_coefficient"] + dyno.viscous_coefficient_N_m_s_per_rad
        )
        model = Model(input_names=[MOTOR_SPEED_INPUT])
        model.add_dof("theta_m")
        for d in MOTOR_DOFS:
            model.add_dof(d)
        k = 0
        model.add(
            Element(
                "swing_motor",
                Kind.MOTOR,
                ("Q_q", "Q_cq", "theta_m"),
                pack_motor(stand_motor, inverter),
            )
        )
        model.add(
            Element(
                "inverter_speed_pi",
                Kind.SPEED_PI,
                ("z_w", "theta_m"),
                pack_speed_pi(motor, inverter, k),
            )
        )
        model.add(
            Element(
                "inverter_current_pi",
                Kind.CURRENT_PI,
                ("z_i", "Q_q", "z_w", "theta_m"),
                pack_current_pi(motor, inverter, k),
            )
        )
        self.model = model
        self.motor_params = model.element("swing_motor").params
        self._motor_idx = model.local_index(model.element("swing_motor"))
        self._speed_i = model.index("theta_m")
        self.groups = pack(model)
        free, pres = model.free_and_prescribed()
        self.pat = build_pattern(model, free, pres)
        self.ws = workspace(model.n)
        self.le = local_buffers()
        self.f = np.zeros(model.n)  # the dyno's torque on theta_m [N m]
        self.prescribed = prescribed(0)  # none: theta_m is free
        self.integrator = integrator(step_s, self.settings.beta, self.settings.gamma)
        self.u = np.zeros(1)
        self.lag_factor = 1.0 - math.exp(-step_s / dyno.torque_lag_s)
        self._dyno = np.zeros(1)
        self.reset()
        self._advance = BoundCall(_advance, *self._advance_args(1, 0.0))

    def warm_up(self) -> None:
        """Compile (or load from numba's cache) every kernel the stand calls, then reset: a
        bench that announces itself must answer its first command in time, not after the
        first call's compile (seconds from the cache, minutes cold)."""
        self.advance(1, 0.0, 0.0)
        _ = self.electromagnetic_torque_Nm
        self.reset()

    def reset(self) -> None:
        n = self.model.n
        self.q = np.zeros(n)
        self.v = np.zeros(n)
        self.a = np.zeros(n)
        self.state = State(self.q, self.v, self.a)
        self.t_s = 0.0
        self.dyno_torque_Nm = 0.0

    @property
    def speed_rad_per_s(self) -> float:
        return float(self.v[self._speed_i])

    @property
    def angle_rad(self) -> float:
        return float(self.q[self._speed_i])

    @property
    def acceleration_rad_per_s2(self) -> float:
        return float(self.a[self._speed_i])

    @property
    def electromagnetic_torque_Nm(self) -> float:
        return float(kmo.motor_torque(self.motor_params, self.v[self._motor_idx]))

    def _advance_args(self, n_steps: int, torque_command_Nm: float) -> tuple:
        return (
            n_steps,
            self.lag_factor,
            float(torque_command_Nm),
            self._dyno,
            self._speed_i,
            self.groups,
            self.pat,
            self.state,
            self.u,
            self.f,
            self.prescribed,
            self.integrator,
            self.ws,
            self.le,
        )

    def advance(
        self, n_steps: int, speed_target_rad_per_s: float, torque_command_Nm: float
    ) -> bool:
        """``n_steps`` sub-steps with held commands in one compiled call (``step`` costs a
        call per sub-step; this pays it once)."""
        if n_steps <= 0:
            return True
        self.u[0] = speed_target_rad_per_s
        self._dyno[0] = self.dyno_torque_Nm
        ok = self._advance(*self._advance_args(int(n_steps), torque_command_Nm))
        self.dyno_torque_Nm = float(self._dyno[0])
        self.t_s += n_steps * self.integrator.dt
        if not ok:
            self.reset()
        return bool(ok)

    def step(self, speed_target_rad_per_s: float, torque_command_Nm: float, enable: bool) -> bool:
        """One sub-step; returns False if the solver failed (the state is then reset)."""
        self.dyno_torque_Nm += self.lag_factor * (torque_command_Nm - self.dyno_torque_Nm)
        self.u[0] = speed_target_rad_per_s if enable else 0.0
        f = self.f
        f[self._speed_i] = -self.dyno_torque_Nm
        ok = newmark_step(
            self.groups, self.pat, self.state, self.u, f, self.prescribed, self.integrator,
            self.ws, self.le,
        )  # fmt: skip
        self.t_s += self.integrator.dt
        if not ok:
            self.reset()
        return bool(ok)


@njit(cache=True)
def _advance(n, lag, torque_cmd, dyno, i_speed, groups, pat, st, u, f, pr, it, ws, le):
    """``n`` sub-steps: the dyno's exact first-order lag, then one Newmark step each."""
    for _ in range(n):
        dyno[0] += lag * (torque_cmd - dyno[0])
        f[i_speed] = -dyno[0]
        if not newmark_step(groups, pat, st, u, f, pr, it, ws, le):
            return False
    return True


def sensor_readings(
    stand: MotorStand, virtual: Any, rng: np.random.Generator
) -> tuple[float, float]:
    """Resolver speed [rad/s] and torque-meter torque [N m] of ``stand`` as the virtual bench's
    sensors (``virtual``: the bench file's ``[virtual]`` settings) give them, unclamped: the
    resolver adds Gaussian noise and rounds to its quantum; the torque meter on the flange between
    motor and dyno reads the dyno's torque plus what the dyno's rotor takes (inertia, viscous),
    its bias and noise."""
    w = stand.speed_rad_per_s
    w_read = w + rng.normal(0.0, virtual.resolver.speed_noise_std_rad_per_s)
    q = virtual.resolver.speed_quantum_rad_per_s
    if q > 0:
        w_read = round(w_read / q) * q
    d = virtual.dynamometer
    shaft = (
        stand.dyno_torque_Nm
        + d.rotor_inertia_kg_m2 * stand.acceleration_rad_per_s2
        + d.viscous_coefficient_Nm_s_per_rad * w
    )
    t_read = (
        shaft + virtual.torque_meter.bias_Nm + rng.normal(0.0, virtual.torque_meter.noise_std_Nm)
    )
    return float(w_read), float(t_read)
