"""Sparsity of the assembled system: the pattern, a fill-reducing order, the symbolic LU.

The global matrices are stored dense (n x n, n ~ 40) but only about one entry in eight can be
non-zero: an element only couples its own few DOFs. Everything O(n^2) in the step therefore
walks the pattern instead, and the linear solve eliminates in a minimum-degree order with the
fill computed once here, so the numeric factorization touches only structural non-zeros.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .assembly import Model


class Pattern(NamedTuple):
    """Pattern of the global matrices and symbolic LU of the free block (a NamedTuple: the
    compiled step receives it as is, ``compiled_data``).

    Attributes:
        row_ptr, col: CSR pattern of the global M, C, K (all DOFs).
        free: free DOFs in elimination order (a minimum-degree order).
        pres: prescribed DOFs.
        pos: global DOF -> position in ``free`` (-1 if prescribed).
        l_ptr, l_row: for pivot k, the rows i > k with a non-zero in column k (after fill).
        u_ptr, u_col: for pivot k, the columns j > k with a non-zero in row k (after fill).
    """

    row_ptr: np.ndarray
    col: np.ndarray
    free: np.ndarray
    pres: np.ndarray
    pos: np.ndarray
    l_ptr: np.ndarray
    l_row: np.ndarray
    u_ptr: np.ndarray
    u_col: np.ndarray

    @property
    def fill_nnz(self) -> int:
        return int(len(self.free) + len(self.l_row) + len(self.u_col))


def structural_pattern(model: Model) -> set[tuple[int, int]]:
    pairs: set[tuple[int, int]] = set()
    for e in model.elements:
        idx = [i for i in model.local_index(e) if i >= 0]
        pairs.update((i, j) for i in idx for j in idx)
    return pairs


def minimum_degree_order(nodes: list[int], adj: dict[int, set[int]]) -> list[int]:
    """Greedy minimum-degree elimination order (ties broken by DOF index)."""
    g = {k: set(adj[k]) for k in nodes}
    order: list[int] = []
    while g:
        k = min(g, key=lambda x: (len(g[x]), x))
        nb = g.pop(k)
        for a in nb:
            g[a].discard(k)
            g[a].update(nb - {a})
        order.append(k)
    return order


def build_pattern(model: Model, free_unordered: np.ndarray, pres: np.ndarray) -> Pattern:
    """Pattern, elimination order and symbolic factorization for a model's free/prescribed split."""
    n = model.n
    pairs = structural_pattern(model)
    rows: list[list[int]] = [[] for _ in range(n)]
    for i, j in pairs:
        rows[i].append(j)
    row_ptr = np.zeros(n + 1, dtype=np.int64)
    cols: list[int] = []
    for i in range(n):
        rows[i].sort()
        cols += rows[i]
        row_ptr[i + 1] = len(cols)
    free_set = set(int(i) for i in free_unordered)
    adj = {i: {j for (a, j) in pairs if a == i and j in free_set and j != i} for i in free_set}
    order = minimum_degree_order(sorted(free_set), adj)
    pos = np.full(n, -1, dtype=np.int64)
    for k, i in enumerate(order):
        pos[i] = k
    nf = len(order)
    filled = np.zeros((nf, nf), dtype=bool)
    for i, j in pairs:
        if pos[i] >= 0 and pos[j] >= 0:
            filled[pos[i], pos[j]] = True
    for k in range(nf):
        below = np.flatnonzero(filled[k + 1 :, k]) + k + 1
        right = np.flatnonzero(filled[k, k + 1 :]) + k + 1
        for r in below:
            filled[r, right] = True
    l_ptr = np.zeros(nf + 1, dtype=np.int64)
    u_ptr = np.zeros(nf + 1, dtype=np.int64)
    l_row: list[int] = []
    u_col: list[int] = []
    for k in range(nf):
        l_row += (np.flatnonzero(filled[k + 1 :, k]) + k + 1).tolist()
        u_col += (np.flatnonzero(filled[k, k + 1 :]) + k + 1).tolist()
        l_ptr[k + 1] = len(l_row)
        u_ptr[k + 1] = len(u_col)
    return Pattern(
        row_ptr,
        np.array(cols, dtype=np.int64),
        np.array(order, dtype=np.int64),
        np.asarray(pres, dtype=np.int64),
        pos,
        l_ptr,
        np.array(l_row, dtype=np.int64),
        u_ptr,
        np.array(u_col, dtype=np.int64),
    )
