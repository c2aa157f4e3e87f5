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

import numpy as np

from .registry import KINDS, Kind

__all__ = ["KERNELS", "Element", "Kind"]

# kernel of each kind (from the registry, ``registry.KINDS``)
KERNELS = {k: e.kernel for k, e in KINDS.items()}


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
