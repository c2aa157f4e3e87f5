"""Dense linear solve for the Newmark step: Gaussian elimination with partial pivoting.

Written by hand (not ``np.linalg.solve``) so the compiled step has no LAPACK call overhead and no
allocation: for the ~40 unknowns of the excavator this is the fastest option measured here
(``make bench`` prints the step's cost).

The system mixes metres, radians, cubic metres and coulombs, so rows and columns differ by many
orders of magnitude. ``solve_scaled`` equilibrates symmetrically with ``s_i = 1/sqrt(|A_ii|)``
(Jacobi scaling) before eliminating, which keeps pivoting meaningful.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def solve_inplace(A: np.ndarray, b: np.ndarray) -> bool:
    """Solve ``A x = b`` in place (A is destroyed, b becomes x). Returns False if singular."""
    n = b.shape[0]
    for k in range(n):
        p = k
        amax = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > amax:
                amax = abs(A[i, k])
                p = i
        if amax == 0.0 or amax != amax:
            return False
        if p != k:
            for j in range(k, n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] * inv
            if f != 0.0:
                A[i, k] = 0.0
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                b[i] -= f * b[k]
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * b[j]
        b[i] = acc / A[i, i]
    return True


@njit(cache=True)
def solve_scaled(A: np.ndarray, b: np.ndarray, scale: np.ndarray) -> bool:
    """Solve ``A x = b`` in place with symmetric Jacobi equilibration (scale is scratch, len n)."""
    n = b.shape[0]
    for i in range(n):
        d = abs(A[i, i])
        scale[i] = 1.0 / np.sqrt(d) if d > 0.0 else 1.0
    for i in range(n):
        si = scale[i]
        b[i] *= si
        for j in range(n):
            A[i, j] *= si * scale[j]
    ok = solve_inplace(A, b)
    for i in range(n):
        b[i] *= scale[i]
    return ok


@njit(cache=True)
def solve_sparse_static(A, b, scale, nf, row_ptr, col, free, pos, l_ptr, l_row, u_ptr, u_col):
    """Solve ``A x = b`` (in place, b becomes x) on a precomputed sparsity pattern.

    ``A`` is stored dense but holds non-zeros only on the structural pattern (the global CSR
    ``row_ptr/col`` restricted to free DOFs via ``pos``) plus the fill given by the symbolic
    factorization ``l_ptr/l_row`` (rows below each pivot) and ``u_ptr/u_col`` (columns right of
    it), in a minimum-degree elimination order (``sparsity.build_pattern``). Pivots are taken on
    the diagonal (static order): after Jacobi scaling every diagonal entry is 1 in magnitude and
    the effective Newmark matrix ``M + gamma dt C + beta dt^2 K`` of this model is dominated by
    it (masses, line resistances, chamber stiffness). Returns False on a vanishing pivot.
    """
    for ii in range(nf):
        d = abs(A[ii, ii])
        scale[ii] = 1.0 / np.sqrt(d) if d > 0.0 else 1.0
    for ii in range(nf):
        si = scale[ii]
        b[ii] *= si
        i = free[ii]
        for p in range(row_ptr[i], row_ptr[i + 1]):
            jj = pos[col[p]]
            if jj >= 0:
                A[ii, jj] *= si * scale[jj]
    for k in range(nf):
        piv = A[k, k]
        if not abs(piv) > 1e-200:
            return False
        inv = 1.0 / piv
        bk = b[k]
        for p in range(l_ptr[k], l_ptr[k + 1]):
            i = l_row[p]
            f = A[i, k] * inv
            if f == 0.0:
                continue
            for r in range(u_ptr[k], u_ptr[k + 1]):
                j = u_col[r]
                A[i, j] -= f * A[k, j]
            b[i] -= f * bk
    for k in range(nf - 1, -1, -1):
        acc = b[k]
        for r in range(u_ptr[k], u_ptr[k + 1]):
            acc -= A[k, u_col[r]] * b[u_col[r]]
        b[k] = acc / A[k, k]
    for ii in range(nf):
        b[ii] *= scale[ii]
    return True
