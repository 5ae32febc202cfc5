"""Cell-list neighbour search, giving a CSR neighbour list with kernel weights.

The particles are binned into square/cubic cells of side ``>= re`` and a particle's neighbours
are searched in the 3^d surrounding cells. The result is CSR: the neighbours of particle ``i``
are ``j[start[i]:start[i+1]]`` (sorted by index, ``i`` itself excluded) with weights ``w`` and the
count ``count[i]``. This is gather form: every kernel that reads it loops over ``i`` and writes row
``i`` only, so ``prange`` over ``i`` is free of races.

Capacity is explicit (JAX-MD's ``did_buffer_overflow`` idea): the list holds arrays of a fixed
capacity, a first pass counts the pairs, and when they exceed the capacity the arrays are regrown
(by 25 % headroom) before the fill pass. Nothing is ever truncated.

The engine keeps the particle arrays sorted by cell (``cell_sort_permutation``), which makes the
neighbours of a particle lie close in memory and the rows come out nearly sorted.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernel import weight_r2


@njit(cache=True)
def _cell_ids(x, origin, inv_h, ncell):
    n, dim = x.shape
    cid = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = 0
        for ax in range(dim):
            k = int((x[i, ax] - origin[ax]) * inv_h)
            if k < 0:
                k = 0
            elif k >= ncell[ax]:
                k = ncell[ax] - 1
            c = c * ncell[ax] + k
        cid[i] = c
    return cid


@njit(cache=True)
def _counting_sort(cid, ntotal):
    """Stable counting sort of particles by cell: returns (order, cell_start)."""
    n = cid.shape[0]
    cell_start = np.zeros(ntotal + 1, dtype=np.int64)
    for i in range(n):
        cell_start[cid[i] + 1] += 1
    for c in range(ntotal):
        cell_start[c + 1] += cell_start[c]
    fill = cell_start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


@njit(cache=True, inline="always")
def _stencil_cell(cidx, s, ncell, dim):
    """Cell id of stencil entry ``s`` (0 .. 3^d-1) around cell coordinates ``cidx``; -1 if outside.

    The first axis is the most significant digit, so the stencil visits cells in increasing id.
    """
    c = 0
    div = 1
    for _ in range(dim - 1):
        div *= 3
    rem = s
    for ax in range(dim):
        off = rem // div - 1
        rem = rem % div
        div = max(div // 3, 1)
        k = cidx[ax] + off
        if k < 0 or k >= ncell[ax]:
            return -1
        c = c * ncell[ax] + k
    return c


@njit(cache=True, parallel=True)
def _count_pairs(x, origin, inv_h, ncell, order, cell_start, re2, count):
    n, dim = x.shape
    nst = 3**dim
    for i in prange(n):
        cidx = np.empty(dim, dtype=np.int64)
        for ax in range(dim):
            k = int((x[i, ax] - origin[ax]) * inv_h)
            cidx[ax] = min(max(k, 0), ncell[ax] - 1)
        m = 0
        for s in range(nst):
            c = _stencil_cell(cidx, s, ncell, dim)
            if c < 0:
                continue
            for q in range(cell_start[c], cell_start[c + 1]):
                j = order[q]
                if j == i:
                    continue
                r2 = 0.0
                for ax in range(dim):
                    d = x[j, ax] - x[i, ax]
                    r2 += d * d
                if r2 < re2:
                    m += 1
        count[i] = m


@njit(cache=True, parallel=True)
def _fill_pairs(x, origin, inv_h, ncell, order, cell_start, re2, start, nbr, w):
    n, dim = x.shape
    nst = 3**dim
    for i in prange(n):
        cidx = np.empty(dim, dtype=np.int64)
        for ax in range(dim):
            k = int((x[i, ax] - origin[ax]) * inv_h)
            cidx[ax] = min(max(k, 0), ncell[ax] - 1)
        m = start[i]
        for s in range(nst):
            c = _stencil_cell(cidx, s, ncell, dim)
            if c < 0:
                continue
            for q in range(cell_start[c], cell_start[c + 1]):
                j = order[q]
                if j == i:
                    continue
                r2 = 0.0
                for ax in range(dim):
                    d = x[j, ax] - x[i, ax]
                    r2 += d * d
                if r2 < re2:
                    # insertion into the sorted row (rows are short and nearly sorted)
                    p = m
                    while p > start[i] and nbr[p - 1] > j:
                        nbr[p] = nbr[p - 1]
                        w[p] = w[p - 1]
                        p -= 1
                    nbr[p] = j
                    w[p] = weight_r2(r2, re2)
                    m += 1


def _grid(x: np.ndarray, h: float):
    lo = x.min(axis=0) - 1e-9 * h
    hi = x.max(axis=0)
    ncell = np.maximum(((hi - lo) / h).astype(np.int64) + 1, 1)
    return lo, ncell


def cell_sort_permutation(x: np.ndarray, re: float) -> np.ndarray:
    """Permutation that orders particles by cell (row-major cell id, stable within a cell)."""
    lo, ncell = _grid(x, re)
    cid = _cell_ids(x, lo, 1.0 / re, ncell)
    order, _ = _counting_sort(cid, int(np.prod(ncell)))
    return order


class NeighborList:
    """CSR neighbour list of all particles within ``re``, rebuilt by :meth:`build`.

    Attributes
    ----------
    start : (N+1,) int64
    j : (capacity,) int32, valid up to ``start[N]``
    w : (capacity,) float64 kernel weights of the pairs
    count : (N,) int64 neighbours of each particle
    regrowths : int
        How often the capacity was raised (reported in the summary).
    """

    def __init__(self, re: float, capacity: int = 0):
        self.re = float(re)
        self.re2 = self.re * self.re
        self.capacity = int(capacity)
        self.j = np.empty(self.capacity, dtype=np.int32)
        self.w = np.empty(self.capacity, dtype=np.float64)
        self.start = np.zeros(1, dtype=np.int64)
        self.count = np.zeros(0, dtype=np.int64)
        self.regrowths = 0

    @property
    def n_pairs(self) -> int:
        return int(self.start[-1])

    def build(self, x: np.ndarray) -> None:
        n = x.shape[0]
        h = self.re * (1.0 + 1e-12)
        lo, ncell = _grid(x, h)
        inv_h = 1.0 / h
        cid = _cell_ids(x, lo, inv_h, ncell)
        order, cell_start = _counting_sort(cid, int(np.prod(ncell)))
        if self.count.shape[0] != n:
            self.count = np.empty(n, dtype=np.int64)
            self.start = np.zeros(n + 1, dtype=np.int64)
        _count_pairs(x, lo, inv_h, ncell, order, cell_start, self.re2, self.count)
        np.cumsum(self.count, out=self.start[1:])
        total = int(self.start[-1])
        if total > self.capacity:
            self.capacity = int(total * 1.25) + 64
            self.j = np.empty(self.capacity, dtype=np.int32)
            self.w = np.empty(self.capacity, dtype=np.float64)
            self.regrowths += 1
        _fill_pairs(x, lo, inv_h, ncell, order, cell_start, self.re2, self.start, self.j, self.w)
