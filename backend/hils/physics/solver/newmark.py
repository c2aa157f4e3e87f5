"""The Newmark-beta step with corrective external forces (paper eq. 1).

At the state of step n the elements give ``g_n`` and ``M_n, C_n, K_n``. The corrective external
force ``fbar_n = g_n - M_n a_n - C_n v_n - K_n q_n`` turns the linearized equation into one that
is exact at step n. With the predictors ``q* = q_n + dt v_n + dt^2 (1/2 - beta) a_n`` and
``v* = v_n + dt (1 - gamma) a_n``, the free accelerations at n+1 solve ONE linear system

    (M + gamma dt C + beta dt^2 K)_ff a_f = f_f - fbar_f - [C w + K z + M y]_f

where ``w, z, y`` hold ``v*, q*, 0`` in the free slots and the given ``v, q, a`` of step n+1 in
the prescribed slots. Then ``q = q* + beta dt^2 a`` and ``v = v* + gamma dt a``. The prescribed
rows give the reaction ``r_p = [M a + C v + K q + fbar]_p - f_p`` at n+1: the force the given
motion needs (pump delivery pressure, load torque on the motor shaft).

No iteration: one assembly and one solve per step. beta = 1/4, gamma = 1/2 is the trapezoidal
rule (A-stable, second order); both are settable.

This module is the readable numpy version; ``compiled.py`` has the same step in numba and tests
compare them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NewmarkSettings:
    """Integrator settings.

    Attributes:
        dt_s: step [s].
        beta: Newmark beta [-] (1/4: average acceleration).
        gamma: Newmark gamma [-] (1/2: no numerical damping).
    """

    dt_s: float = 1e-3
    beta: float = 0.25
    gamma: float = 0.5

    def __post_init__(self) -> None:
        if not self.dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0 (got {self.dt_s})")
        if not (0.0 < self.beta <= 0.5 and 0.0 < self.gamma <= 1.0):
            raise ValueError(
                f"beta in (0, 0.5] and gamma in (0, 1] (got {self.beta}, {self.gamma})"
            )


Assembler = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
]


def newmark_step_reference(
    assemble: Assembler,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    u_next: np.ndarray,
    f_next: np.ndarray,
    free: np.ndarray,
    pres: np.ndarray,
    qp: np.ndarray,
    vp: np.ndarray,
    ap: np.ndarray,
    settings: NewmarkSettings,
    correct: Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], bool]
    | None = None,
    max_passes: int = 2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step; returns ``(q, v, a, reaction)`` at n+1 (inputs are not modified).

    ``assemble(q, v, a, u)`` gives the global ``g, M, C, K``; elements are evaluated at the state
    of step n with the inputs of step n+1. ``correct(q_new, v_new, g, C, K)``, if given, may
    change the linearization of piecewise-linear elements (valves, limiters) whose segment at
    n+1 differs from the one used (it edits ``g, C, K`` in place and returns True); the same
    system is then solved again, at most ``max_passes`` times (see ``compiled.newmark_step``).
    """
    dt, beta, gamma = settings.dt_s, settings.beta, settings.gamma
    g, M, C, K = assemble(q, v, a, u_next)
    qs = q + dt * v + dt * dt * (0.5 - beta) * a
    vs = v + dt * (1.0 - gamma) * a
    w = vs.copy()
    z = qs.copy()
    y = np.zeros_like(a)
    w[pres], z[pres], y[pres] = vp, qp, ap

    def solve() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        fbar = g - M @ a - C @ v - K @ q
        A = M + gamma * dt * C + beta * dt * dt * K
        rhs = f_next - fbar - C @ w - K @ z - M @ y
        a_new = y.copy()
        a_new[free] = np.linalg.solve(A[np.ix_(free, free)], rhs[free])
        q_new = z.copy()
        v_new = w.copy()
        q_new[free] = qs[free] + beta * dt * dt * a_new[free]
        v_new[free] = vs[free] + gamma * dt * a_new[free]
        return q_new, v_new, a_new, fbar

    q_new, v_new, a_new, fbar = solve()
    for _ in range(max_passes):
        if correct is None or not correct(q_new, v_new, g, C, K):
            break
        q_new, v_new, a_new, fbar = solve()
    reaction = (M @ a_new + C @ v_new + K @ q_new + fbar - f_next)[pres]
    return q_new, v_new, a_new, reaction
