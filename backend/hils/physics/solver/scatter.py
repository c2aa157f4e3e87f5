"""Gather an element's local state from the global vectors and scatter its result back (numba)."""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def gather_local(D, e, q, v, a, le, has_m, has_c, has_k):
    """Local state of element ``e`` of a group into the scratch ``le`` (``compiled_data.Local``);
    zero its outputs.

    ``has_m, has_c, has_k`` say which matrices the element kind writes (the others stay zero
    and are neither cleared nor scattered).
    """
    nloc = D.shape[1]
    qe, ve, ae, ge, Me, Ce, Ke = le.qe, le.ve, le.ae, le.ge, le.Me, le.Ce, le.Ke
    for i in range(nloc):
        k = D[e, i]
        if k >= 0:
            qe[i] = q[k]
            ve[i] = v[k]
            ae[i] = a[k]
        else:
            qe[i] = 0.0
            ve[i] = 0.0
            ae[i] = 0.0
        ge[i] = 0.0
        for j in range(nloc):
            if has_m:
                Me[i, j] = 0.0
            if has_c:
                Ce[i, j] = 0.0
            if has_k:
                Ke[i, j] = 0.0


@njit(cache=True)
def scatter_local(D, e, le, g, M, C, K, has_m, has_c, has_k):
    """Add element ``e``'s local result from ``le`` into the global arrays."""
    nloc = D.shape[1]
    ge, Me, Ce, Ke = le.ge, le.Me, le.Ce, le.Ke
    for i in range(nloc):
        gi = D[e, i]
        if gi < 0:
            continue
        g[gi] += ge[i]
        for j in range(nloc):
            gj = D[e, j]
            if gj < 0:
                continue
            if has_m:
                M[gi, gj] += Me[i, j]
            if has_c:
                C[gi, gj] += Ce[i, j]
            if has_k:
                K[gi, gj] += Ke[i, j]
