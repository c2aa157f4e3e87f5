"""The element framework: what an element is and how one is evaluated.

An element owns a few global DOFs (by name, in its local order), a packed parameter row, and a
compiled kernel ``kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke)`` that adds, at the local state, its
nonlinear generalized force ``g_e(q, qd, qdd)`` and its linearization ``M_e = dg/dqdd``,
``C_e = dg/dqd``, ``K_e = dg/dq``. Elements never see the integrator: assembly gathers their
local state, calls the kernel and scatters the result (``assembly.py`` in Python for reading and
testing, ``compiled.py`` for speed; tests check the two agree).

A local DOF slot may be ``None`` (e.g. the piston of a plain volume node): its value is 0 and
its rows are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from .kernels_hydraulic import line_kernel, orifice_kernel, pwd_kernel, volume_kernel
from .kernels_inverter import current_pi_kernel, speed_pi_kernel
from .kernels_linkage import linkage_kernel
from .kernels_mech import bearing_kernel, cylinder_mech_kernel, reducer_kernel
from .kernels_motor import motor_kernel
from .kernels_soil import soil_kernel


class Kind(IntEnum):
    """Element types; each has one kernel. The order is the compiled assembly order."""

    LINKAGE = 0
    VOLUME = 1
    LINE = 2
    ORIFICE = 3
    VALVE_PWL = 4  # check and relief valves (piecewise-linear dampers)
    CYLINDER_MECH = 5
    REDUCER = 6
    BEARING = 7
    SOIL = 8
    MOTOR = 9  # PMSM q-axis circuit + rotor (simulation mode only)
    SPEED_PI = 10  # inverter speed loop (limiter segments switched like the valves)
    CURRENT_PI = 11  # inverter current loop


KERNELS = {
    Kind.LINKAGE: linkage_kernel,
    Kind.VOLUME: volume_kernel,
    Kind.LINE: line_kernel,
    Kind.ORIFICE: orifice_kernel,
    Kind.VALVE_PWL: pwd_kernel,
    Kind.CYLINDER_MECH: cylinder_mech_kernel,
    Kind.REDUCER: reducer_kernel,
    Kind.BEARING: bearing_kernel,
    Kind.SOIL: soil_kernel,
    Kind.MOTOR: motor_kernel,
    Kind.SPEED_PI: speed_pi_kernel,
    Kind.CURRENT_PI: current_pi_kernel,
}


@dataclass(frozen=True)
class Element:
    """One element instance.

    Attributes:
        name: unique, says what it is (``"boom_head"``, ``"pump1_main_relief"``).
        kind: the element type (selects the kernel).
        dofs: global DOF names in local order; ``None`` for an unused slot.
        params: packed parameter row (layout documented beside each kernel).
        role: free-form tag used for signals (``"relief"``, ``"check"``, ``"land"``, ...).
    """

    name: str
    kind: Kind
    dofs: tuple[str | None, ...]
    params: np.ndarray
    role: str = ""

    def evaluate(
        self, qe: np.ndarray, ve: np.ndarray, ae: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(g, M, C, K)`` at the local state (local order, unused slots included).

        ``u`` is the input vector; for a check or relief valve it is instead the context
        ``[p_from - p_to]`` at step n (see ``kernels_hydraulic.pwd_kernel``).
        """
        n = len(self.dofs)
        g = np.zeros(n)
        M = np.zeros((n, n))
        C = np.zeros((n, n))
        K = np.zeros((n, n))
        KERNELS[self.kind](
            self.params,
            np.asarray(qe, float),
            np.asarray(ve, float),
            np.asarray(ae, float),
            np.asarray(u, float),
            g,
            M,
            C,
            K,
        )
        return g, M, C, K
