"""The rigid linkage as an element kernel (wraps ``linkage.linkage_eval``)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .linkage import linkage_eval


@njit(cache=True)
def linkage_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Linkage of upper structure, boom, arm and bucket in s = (xi_1, xi_2, xi_3, psi).

    ``p`` is the packed geometry array (``linkage_params``). Adds ``M(s) sdd + h(s, sd) +
    dV/ds`` and its exact linearization.
    """
    g = np.zeros(4)
    M = np.zeros((4, 4))
    C = np.zeros((4, 4))
    K = np.zeros((4, 4))
    linkage_eval(qe[:4].copy(), ve[:4].copy(), ae[:4].copy(), p, g, M, C, K)
    for i in range(4):
        ge[i] += g[i]
        for j in range(4):
            Me[i, j] += M[i, j]
            Ce[i, j] += C[i, j]
            Ke[i, j] += K[i, j]
