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

from .kernels_hydraulic import volume_pressure

SIG_TIME = 0  # t
SIG_Q = 1  # q[i] * a
SIG_V = 2  # v[i] * a
SIG_PRESSURE = 3  # pressure of volume element i (row i of the volume group)
SIG_REACTION = 4  # reaction[i] * a
SIG_INPUT = 5  # u[i]
SIG_FORCE = 6  # a * p(node i) - b * p(node j): net hydraulic cylinder force


@dataclass
class SignalTable:
    names: list[str]
    kind: np.ndarray
    i: np.ndarray
    j: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @classmethod
    def build(cls, rows: list[tuple[str, int, int, int, float, float]]) -> SignalTable:
        return cls(
            [r[0] for r in rows],
            np.array([r[1] for r in rows], dtype=np.int64),
            np.array([r[2] for r in rows], dtype=np.int64),
            np.array([r[3] for r in rows], dtype=np.int64),
            np.array([r[4] for r in rows], dtype=np.float64),
            np.array([r[5] for r in rows], dtype=np.float64),
        )


@njit(cache=True)
def _node_pressure(P_vol, D_vol, e, q, qe):
    for k in range(D_vol.shape[1]):
        d = D_vol[e, k]
        qe[k] = q[d] if d >= 0 else 0.0
    return volume_pressure(P_vol[e], qe)


@njit(cache=True)
def evaluate_signals(t, q, v, reaction, u, P_vol, D_vol, kind, ii, jj, aa, bb, out, qe):
    """Fill ``out`` with every signal at the current state (``qe`` is local scratch)."""
    for s in range(kind.shape[0]):
        k = kind[s]
        if k == SIG_TIME:
            out[s] = t
        elif k == SIG_Q:
            out[s] = q[ii[s]] * aa[s]
        elif k == SIG_V:
            out[s] = v[ii[s]] * aa[s]
        elif k == SIG_PRESSURE:
            out[s] = _node_pressure(P_vol, D_vol, ii[s], q, qe)
        elif k == SIG_REACTION:
            out[s] = reaction[ii[s]] * aa[s]
        elif k == SIG_INPUT:
            out[s] = u[ii[s]]
        elif k == SIG_FORCE:
            out[s] = aa[s] * _node_pressure(P_vol, D_vol, ii[s], q, qe) - bb[s] * _node_pressure(
                P_vol, D_vol, jj[s], q, qe
            )
