"""The rigid linkage as an element kernel (wraps ``linkage.linkage_eval``)."""

from __future__ import annotations

from numba import njit

from .linkage import linkage_eval


@njit(cache=True)
def linkage_kernel(p, qe, ve, ae, u, ge, Me, Ce, Ke):
    """Linkage of upper structure, boom, arm and bucket in s = (xi_1, xi_2, xi_3, psi).

    ``p`` is the packed geometry array (``linkage_params``). Adds ``M(s) sdd + h(s, sd) +
    dV/ds`` and its exact linearization.
    """
    # linkage_eval overwrites its outputs instead of adding: that is the same here, because every
    # caller zeroes an element's local arrays before its kernel runs (scatter.gather_local,
    # Element.evaluate) and the linkage is the only element on its local block.
    linkage_eval(qe[:4], ve[:4], ae[:4], p, ge[:4], Me[:4, :4], Ce[:4, :4], Ke[:4, :4])
