"""Cell-list neighbour search, giving a CSR neighbour list with kernel weights.

The particles are binned into square/cubic cells of side ``>= re`` and a particle's neighbours
are searched in the 3^d surrounding cells. The result is CSR: the neighbours of particle ``i``
are ``j[start[i]:start[i+1]]`` (sorted by index, ``i`` itself excluded) with weights ``w`` and the
count ``count[i]``. This is gather form: every kernel that reads it loops over ``i`` and writes row
``i`` only, so ``prange`` over ``i`` is free of races.

Capacity is explicit (JAX-MD's ``did_buffer_overflow`` idea): one pass writes each particle's
neighbours into a scratch row of a fixed width and counts them, also past the width; if a row
overflowed, the width is raised (25 % over the widest row) and the pass repeated, so nothing is
ever truncated. The rows are then packed into the CSR arrays, themselves regrown with 25 %
headroom. (One pass instead of the former count-then-fill pair computes each distance once.)

The engine keeps the particle arrays sorted by the search cells (``cell_sort_permutation``, at
every multigrid rebuild), which makes the neighbours of a particle lie close in memory and the
rows come out nearly sorted; the search reads the positions copied into cell order, one
contiguous block per run of cells, with a kernel written for each dimension.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from .kernel import weight_r2
from .periodic import check_period, image_copies, wrap


#: cells of side re / CELL_REACH, searched CELL_REACH cells around a particle's (see _gather_pairs_2d)
CELL_REACH = 2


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
    order = np.empty(n, dtype=np.uint32)  # unsigned: see _gather_pairs
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, cell_start


@njit(cache=True, inline="always")
def _clamp_cell(xi, origin, inv_h, ncell):
    k = int((xi - origin) * inv_h)
    return min(max(k, 0), ncell - 1)


@njit(cache=True, inline="always")
def _insert_sorted(row_j, row_w, base, m, j, w):
    """Insert neighbour ``j`` with weight ``w`` into the sorted row ``[base, base + m)``. With the
    particles in search-cell order the neighbours arrive in index order, so this rarely shifts."""
    p = m
    while p > 0 and row_j[base + p - 1] > j:
        row_j[base + p] = row_j[base + p - 1]
        row_w[base + p] = row_w[base + p - 1]
        p -= 1
    row_j[base + p] = j
    row_w[base + p] = w


@njit(cache=True, parallel=True)
def _gather_pairs_2d(xs, x, origin, inv_h, ncell, reach, order, cell_start, re2, kmax, row_j,
                     row_w, count, empty):
    """One pass over the cells within ``reach`` cells of each particle's (cells of side
    ``re / reach``): its neighbours within ``re``, sorted by index, into its own slot
    ``[i kmax, (i+1) kmax)`` of the scratch rows, and their number into ``count[i]`` (counted past
    ``kmax`` too, so that an overflow is measured, not lost).

    Cell ids are row-major with the first axis most significant, as in :func:`_cell_ids`, so the
    ``2 reach + 1`` cells along the last axis are consecutive ids and their particles one run of
    ``order``, read from ``xs`` (the positions copied into that order): a contiguous stream
    instead of a jump to ``x[order[q]]`` for every candidate. Measured on a jittered lattice
    (one thread): 0.67 times the time of the generic-dimension loop that read ``x[order[q]]``
    at 23.7k particles in 2D, 0.65 at 91k in 3D, with the particles sorted by the search cells
    (:func:`cell_sort_permutation`). ``order`` is unsigned (uint32): numba wraps a negative
    signed index around, a compare and a select on every read.
    """
    n = x.shape[0]
    nx, ny = ncell[0], ncell[1]
    for i in prange(n):
        if empty[i]:
            count[i] = 0
            continue
        xi = x[i, 0]
        yi = x[i, 1]
        ix = _clamp_cell(xi, origin[0], inv_h, nx)
        iy = _clamp_cell(yi, origin[1], inv_h, ny)
        lo_y, hi_y = max(iy - reach, 0), min(iy + reach, ny - 1)
        base = i * kmax
        m = 0
        for a in range(max(ix - reach, 0), min(ix + reach + 1, nx)):
            row = a * ny  # the run of cells (a, lo_y..hi_y): consecutive ids
            for q in range(cell_start[row + lo_y], cell_start[row + hi_y + 1]):
                dx = xs[q, 0] - xi
                dy = xs[q, 1] - yi
                r2 = dx * dx + dy * dy
                if r2 < re2:
                    j = order[q]
                    if j == i:
                        continue
                    if m < kmax:
                        _insert_sorted(row_j, row_w, base, m, j, weight_r2(r2, re2))
                    m += 1
        count[i] = m


@njit(cache=True, parallel=True)
def _gather_pairs_3d(xs, x, origin, inv_h, ncell, reach, order, cell_start, re2, kmax, row_j,
                     row_w, count, empty):
    """:func:`_gather_pairs_2d` in 3D: ``(2 reach + 1)^2`` runs of consecutive cells per particle."""
    n = x.shape[0]
    nx, ny, nz = ncell[0], ncell[1], ncell[2]
    for i in prange(n):
        if empty[i]:
            count[i] = 0
            continue
        xi = x[i, 0]
        yi = x[i, 1]
        zi = x[i, 2]
        ix = _clamp_cell(xi, origin[0], inv_h, nx)
        iy = _clamp_cell(yi, origin[1], inv_h, ny)
        iz = _clamp_cell(zi, origin[2], inv_h, nz)
        lo_z, hi_z = max(iz - reach, 0), min(iz + reach, nz - 1)
        base = i * kmax
        m = 0
        for a in range(max(ix - reach, 0), min(ix + reach + 1, nx)):
            for b in range(max(iy - reach, 0), min(iy + reach + 1, ny)):
                row = (a * ny + b) * nz  # the run of cells (a, b, lo_z..hi_z)
                for q in range(cell_start[row + lo_z], cell_start[row + hi_z + 1]):
                    dx = xs[q, 0] - xi
                    dy = xs[q, 1] - yi
                    dz = xs[q, 2] - zi
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < re2:
                        j = order[q]
                        if j == i:
                            continue
                        if m < kmax:
                            _insert_sorted(row_j, row_w, base, m, j, weight_r2(r2, re2))
                        m += 1
        count[i] = m


@njit(cache=True, parallel=True)
def _take_rows(x, order, xs):
    """``xs[q] = x[order[q]]``: the positions in cell order."""
    for q in prange(order.shape[0]):
        for ax in range(x.shape[1]):
            xs[q, ax] = x[order[q], ax]


@njit(cache=True, parallel=True)
def _compact(start, kmax, row_j, row_w, nbr, w):
    for i in prange(start.shape[0] - 1):
        s = start[i]
        base = i * kmax
        for k in range(start[i + 1] - s):
            nbr[s + k] = row_j[base + k]
            w[s + k] = row_w[base + k]


@njit(cache=True)
def _bounds(x):
    """Per-axis minimum and maximum of the positions (one pass; numpy's ``min(axis=0)`` over an
    (N, d) array took 1.8 ms at 23.6k particles)."""
    n, dim = x.shape
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    for i in range(n):
        for ax in range(dim):
            v = x[i, ax]
            if v < lo[ax]:
                lo[ax] = v
            if v > hi[ax]:
                hi[ax] = v
    return lo, hi


def _grid(x: np.ndarray, h: float):
    lo, hi = _bounds(x) if x.shape[0] else (np.zeros(x.shape[1]), np.zeros(x.shape[1]))
    lo = lo - 1e-9 * h
    ncell = np.maximum(((hi - lo) / h).astype(np.int64) + 1, 1)
    return lo, ncell


def _search_cell_side(re: float) -> float:
    return re * (1.0 + 1e-12) / CELL_REACH


def cell_sort_permutation(x: np.ndarray, re: float) -> np.ndarray:
    """Permutation that orders particles by the search cells of :class:`NeighborList` (side
    ``re / CELL_REACH``; row-major cell id, stable within a cell). In that order each run of
    cells the search reads is a contiguous block of particles, and the neighbours of a particle
    arrive in index order (the rows need no reordering)."""
    h = _search_cell_side(re)
    lo, ncell = _grid(x, h)
    cid = _cell_ids(x, lo, 1.0 / h, ncell)
    order, _ = _counting_sort(cid, int(np.prod(ncell)))
    return order.astype(np.int64)


class NeighborList:
    """CSR neighbour list of all particles within ``re``, rebuilt by :meth:`build`.

    Attributes
    ----------
    start : (N+1,) int64
    j : (capacity,) uint32, valid up to ``start[N]`` (unsigned: see :func:`_gather_pairs`)
    w : (capacity,) float64 kernel weights of the pairs
    count : (N,) int64 neighbours of each particle
    regrowths : int
        How often the capacity was raised (reported in the summary).
    """

    def __init__(self, re: float, capacity: int = 0, period: np.ndarray | None = None,
                 origin: np.ndarray | None = None):
        self.re = float(re)
        #: per-axis period [m] (0: not periodic) and the domain's low corner it starts from; None:
        #: no axis is periodic (:mod:`multiphase_mps.periodic`)
        check_period(period, self.re)
        self.period = None if period is None else np.asarray(period, float)
        self.origin = None if period is None else np.asarray(origin, float)
        self.re2 = self.re * self.re
        self.capacity = int(capacity)
        self.j = np.empty(self.capacity, dtype=np.uint32)
        self.w = np.empty(self.capacity, dtype=np.float64)
        self.start = np.zeros(1, dtype=np.int64)
        self.count = np.zeros(0, dtype=np.int64)
        self.regrowths = 0
        #: scratch rows of a fixed width, one per particle, filled in one pass and then packed
        self.row_width = 0
        self._row_j = np.empty(0, dtype=np.uint32)
        self._row_w = np.empty(0, dtype=np.float64)
        self._xs = np.empty((0, 0))  # the positions in cell order (see _gather_pairs_2d)
        self._no_empty = np.zeros(0, dtype=np.bool_)

    @property
    def n_pairs(self) -> int:
        return int(self.start[-1])

    def build(self, x: np.ndarray, empty: np.ndarray | None = None) -> None:
        """Rebuild the list for the positions ``x`` (N, d).

        ``empty`` (N,) bool, optional: particles whose own rows are left empty (count 0) while
        they still appear in the rows of the others. The engine passes its dummy particles, whose
        rows no term reads (they count only in the number density of their neighbours): in 3D
        they are over half of all particles (:meth:`multiphase_mps.integrator.Simulation._step`).
        """
        n, dim = x.shape
        if empty is None:
            if self._no_empty.shape[0] != n:
                self._no_empty = np.zeros(n, dtype=np.bool_)
            empty = self._no_empty
        h = _search_cell_side(self.re)
        if self.period is None:
            xb, source = x, None
        else:
            # bin the wrapped positions and, beside them, image copies of the particles within
            # re of a seam: the search kernels then see each pair at its nearest image
            x, _ = wrap(x, self.origin, self.period)
            x = np.ascontiguousarray(x)
            xb, source = image_copies(x, self.origin, self.period, self.re)
        lo, ncell = _grid(xb, h)
        inv_h = 1.0 / h
        cid = _cell_ids(xb, lo, inv_h, ncell)
        order, cell_start = _counting_sort(cid, int(np.prod(ncell)))
        if source is not None:
            xs_rows = order
            order = source[order].astype(np.uint32)
        if self.count.shape[0] != n:
            self.count = np.empty(n, dtype=np.int64)
            self.start = np.zeros(n + 1, dtype=np.int64)
        if self.row_width == 0:
            self.row_width = 24 if dim == 2 else 72  # about twice the lattice's neighbours
        if source is None:
            if self._xs.shape != x.shape:
                self._xs = np.empty_like(x)
            _take_rows(x, order, self._xs)
        else:
            self._xs = np.ascontiguousarray(xb[xs_rows])
        gather = _gather_pairs_2d if dim == 2 else _gather_pairs_3d
        while True:
            if self._row_j.shape[0] < n * self.row_width:
                self._row_j = np.empty(n * self.row_width, dtype=np.uint32)
                self._row_w = np.empty(n * self.row_width, dtype=np.float64)
            gather(self._xs, x, lo, inv_h, ncell, CELL_REACH, order, cell_start, self.re2,
                   self.row_width, self._row_j, self._row_w, self.count, empty)
            widest = int(self.count.max()) if n else 0
            if widest <= self.row_width:
                break
            self.row_width = int(widest * 1.25) + 4  # overflow measured: widen, search again
            self.regrowths += 1
        np.cumsum(self.count, out=self.start[1:])
        total = int(self.start[-1])
        if total > self.capacity:
            self.capacity = int(total * 1.25) + 64
            self.j = np.empty(self.capacity, dtype=np.uint32)
            self.w = np.empty(self.capacity, dtype=np.float64)
            self.regrowths += 1
        _compact(self.start, self.row_width, self._row_j, self._row_w, self.j, self.w)
