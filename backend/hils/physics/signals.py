"""Named output signals of a simulation: what, and in which unit, in every name.

The same names are used everywhere (traces, live stream, REST, exports): ``time_s``,
``boom_stroke_m``, ``shaft_torque_Nm``, ``boom_head_pressure_Pa``, ``pump1_flow_m3_per_s`` ...
A signal is computed by the compiled ``evaluate_signals`` from a small table (type, indices,
coefficients) built once per machine.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

SIG_TIME = 0  # t
SIG_Q = 1  # q[i] * a
SIG_V = 2  # v[i] * a
SIG_PRESSURE = 3  # pressure of volume element i (row i of the volume group, from pn)
SIG_REACTION = 4  # reaction[i] * a
SIG_INPUT = 5  # u[i]
SIG_FORCE = 6  # net hydraulic force of a cylinder, head node i (area a), rod node j (area b)


@dataclass
class SignalTable:
    names: list[str]
    kind: np.ndarray
    i: np.ndarray
    j: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @classmethod
    def build(
        cls, rows: list[tuple[str, int, int, int, float, float]], c: float = 0.0
    ) -> SignalTable:
        """Rows ``(name, kind, i, j, a, b)``; ``c`` is the bulk modulus used by SIG_FORCE."""
        return cls(
            [r[0] for r in rows],
            np.array([r[1] for r in rows], dtype=np.int64),
            np.array([r[2] for r in rows], dtype=np.int64),
            np.array([r[3] for r in rows], dtype=np.int64),
            np.array([r[4] for r in rows], dtype=np.float64),
            np.array([r[5] for r in rows], dtype=np.float64),
            np.full(len(rows), c, dtype=np.float64),
        )


@njit(cache=True)
def piston_force(area, p, kappa):
    """Force of a chamber at pressure p on its piston, ``A (p + p^2 / (2 kappa))`` [N].

    The same force the volume element applies (``kernels_hydraulic.volume_kernel``): the
    ``p^2/(2 kappa)`` term comes from the chamber volume changing with the stroke.
    """
    return area * (p + p * p / (2.0 * kappa))


@njit(cache=True)
def evaluate_signals(t, q, v, reaction, u, pn, kind, ii, jj, aa, bb, cc, out):
    """Fill ``out`` with every signal at the current state; ``pn`` holds its node pressures."""
    for s in range(kind.shape[0]):
        k = kind[s]
        if k == SIG_TIME:
            out[s] = t
        elif k == SIG_Q:
            out[s] = q[ii[s]] * aa[s]
        elif k == SIG_V:
            out[s] = v[ii[s]] * aa[s]
        elif k == SIG_PRESSURE:
            out[s] = pn[ii[s]]
        elif k == SIG_REACTION:
            out[s] = reaction[ii[s]] * aa[s]
        elif k == SIG_INPUT:
            out[s] = u[ii[s]]
        elif k == SIG_FORCE:
            out[s] = piston_force(aa[s], pn[ii[s]], cc[s]) - piston_force(bb[s], pn[jj[s]], cc[s])
