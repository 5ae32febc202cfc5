"""The Ruge–Stüben set-up of the PPE hierarchy: pyamg's algorithm, without its Python layer.

pyamg's ``ruge_stuben_solver`` (strength ``("classical", {"theta": 0.25})``, C/F splitting ``RS``
without its second pass, direct interpolation, ``R = P^T``, ``A_{l+1} = R A_l P``) spends most
of a set-up of a small PPE matrix outside its compiled kernels: between them it builds a dozen
scipy matrices per level (each constructor validates its arrays), converts the strength graph to
COO and back to drop its diagonal, and multiplies the strength pattern into ``A`` through scipy's
general element-wise product. Measured on a cargo-dump PPE matrix (3.7k unknowns, five levels,
one thread): 8.5 ms per set-up, of which the compiled kernels (pyamg's ``amg_core`` and scipy's
``sparsetools``) are 3.5 ms.

Here the same compiled kernels run on the same arrays, and the steps between them are small
numba loops that reproduce what pyamg's Python does, entry for entry and in the same order, so
that the hierarchy is pyamg's bit for bit (``tests/engine/test_rs_setup.py`` compares every
level's ``A``, ``P``, ``R`` and splitting with ``pyamg.ruge_stuben_solver``'s). Bitwise equality
matters beyond tidiness: the interpolation weights are sums whose rounding depends on the order
of a row's entries, and a granular run is chaotic, so a hierarchy equal only to round-off would
change the realization of every run with grains. What pyamg's Python does between the kernels,
and what replaces it:

- strength (``pyamg.strength.classical_strength_of_connection``): ``amg_core`` keeps the diagonal
  and the off-diagonal entries with ``|a_ij| >= theta max_k |a_ik|``; pyamg then takes absolute
  values, scales each row by its largest entry and eliminates zeros. Only the pattern is read
  downstream (the splitting reads the graph, the interpolation overwrites the values), so this is
  :func:`_strength_graphs` (an entry is dropped exactly where pyamg's scaled value is zero:
  where it was zero, since the scaling by ``1/max`` keeps a non-zero value non-zero away from
  underflow);
- splitting (``pyamg.classical.split.RS``): the strength graph without its diagonal (pyamg's
  ``remove_diagonal``, whose COO-to-CSR conversion sorts each row when the matrix is not in
  canonical form) and its transpose (:func:`_strength_graphs`, :func:`_transpose`), then
  ``amg_core.rs_cf_splitting``;
- direct interpolation (``pyamg.classical.interpolate.direct_interpolation``): the strength
  pattern with the values of ``A`` (scipy's ``C.multiply(A)`` with ``C.data = 1``: a sorted merge
  when both matrices are canonical, else scipy's general routine, which emits a row's entries in
  the reverse order of their first appearance; :func:`_strong_values`), then
  ``amg_core.rs_direct_interpolation_pass1`` and ``_pass2``;
- ``R = P^T`` (scipy's CSC-to-CSR conversion: each row of ``R`` in increasing column order,
  :func:`_transpose`) and the Galerkin product ``(R @ A) @ P`` (scipy's ``csr_matmat`` twice,
  whose order of summation decides the coarse values: :func:`_matmat` sums in that order).

Measured by ``benchmarks/ppe_setup.py`` (docs/speed.md).
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit
from pyamg import amg_core

#: strength threshold of pyamg's ``ruge_stuben_solver`` default, ``("classical", {"theta": 0.25})``
THETA = 0.25


class Level:
    """One level of the hierarchy: its matrix ``A`` and, on all but the coarsest, ``P``, ``R`` and
    the C/F ``splitting`` (True for a coarse point), as pyamg's ``MultilevelSolver.Level`` holds
    them."""

    __slots__ = ("A", "P", "R", "splitting")

    def __init__(self, A):
        self.A = A


class Hierarchy:
    """The levels of a Ruge–Stüben hierarchy and the name of its smoother, the two attributes of
    a pyamg ``MultilevelSolver`` that :class:`~multiphase_mps.multigrid.VCycle` reads."""

    def __init__(self, levels, smoother_name: str):
        self.levels = levels
        self.smoother_name = smoother_name


@njit(cache=True)
def _canonical(n, ptr, idx):
    """scipy's ``csr_has_canonical_format``: every row's column indices strictly increasing."""
    for i in range(n):
        if ptr[i] > ptr[i + 1]:
            return False
        for k in range(ptr[i] + 1, ptr[i + 1]):
            if idx[k - 1] >= idx[k]:
                return False
    return True


@njit(cache=True)
def _strength_graphs(n, s_ptr, s_idx, s_val):
    """From ``amg_core``'s strength output: its entries of non-zero value in their order (the
    pattern pyamg's strength matrix keeps, diagonal included), and the same without the diagonal,
    each row sorted when that graph is not canonical (pyamg's ``remove_diagonal``: COO to CSR,
    then scipy's ``sum_duplicates``). Returns (c_ptr, c_idx, g_ptr, g_idx)."""
    c_ptr = np.empty(n + 1, s_ptr.dtype)
    c_idx = np.empty(s_ptr[n], s_idx.dtype)
    g_ptr = np.empty(n + 1, s_ptr.dtype)
    g_idx = np.empty(s_ptr[n], s_idx.dtype)
    c_ptr[0] = g_ptr[0] = 0
    mc = mg = 0
    for i in range(n):
        for k in range(s_ptr[i], s_ptr[i + 1]):
            if s_val[k] != 0.0:
                c_idx[mc] = s_idx[k]
                mc += 1
                if s_idx[k] != i:
                    g_idx[mg] = s_idx[k]
                    mg += 1
        c_ptr[i + 1] = mc
        g_ptr[i + 1] = mg
    c_idx, g_idx = c_idx[:mc], g_idx[:mg]
    if not _canonical(n, g_ptr, g_idx):
        for i in range(n):  # insertion sort: rows are short, and their columns distinct
            for k in range(g_ptr[i] + 1, g_ptr[i + 1]):
                c = g_idx[k]
                q = k - 1
                while q >= g_ptr[i] and g_idx[q] > c:
                    g_idx[q + 1] = g_idx[q]
                    q -= 1
                g_idx[q + 1] = c
    return c_ptr, c_idx, g_ptr, g_idx


@njit(cache=True)
def _transpose(n_rows, n_cols, ptr, idx, val):
    """The transpose in CSR, each row in increasing column order (scipy's ``csr_tocsc``)."""
    t_ptr = np.zeros(n_cols + 1, ptr.dtype)
    for k in range(ptr[n_rows]):
        t_ptr[idx[k] + 1] += 1
    for c in range(n_cols):
        t_ptr[c + 1] += t_ptr[c]
    fill = t_ptr[:n_cols].copy()
    t_idx = np.empty(ptr[n_rows], idx.dtype)
    t_val = np.empty(ptr[n_rows], val.dtype)
    for i in range(n_rows):
        for k in range(ptr[i], ptr[i + 1]):
            d = fill[idx[k]]
            t_idx[d] = i
            t_val[d] = val[k]
            fill[idx[k]] += 1
    return t_ptr, t_idx, t_val


@njit(cache=True)
def _strong_values(n, c_ptr, c_idx, a_ptr, a_idx, a_val, a_row, c_row, order):
    """scipy's ``C.multiply(A)`` with ``C.data = 1``: the strength pattern carrying ``A``'s values,
    entries whose product is zero dropped. With both matrices canonical scipy merges the sorted
    rows (a row in ``C``'s order); else its general routine sums each row of either matrix into
    a dense row and emits the columns from a linked list built in order of first appearance,
    ``C``'s entries before ``A``'s, head first: the reverse of that order (a column of ``A``
    alone multiplies to zero). ``a_row``, ``c_row`` (zeros) and ``order`` have one entry per
    column; the two rows are left zero."""
    merge = _canonical(n, c_ptr, c_idx) and _canonical(n, a_ptr, a_idx)
    ptr = np.empty(n + 1, c_ptr.dtype)
    idx = np.empty(c_ptr[n], c_idx.dtype)
    val = np.empty(c_ptr[n])
    ptr[0] = 0
    m = 0
    for i in range(n):
        lo, hi = c_ptr[i], c_ptr[i + 1]
        if merge:  # both rows sorted and without duplicates: walk them together
            ka = a_ptr[i]
            for k in range(lo, hi):
                j = c_idx[k]
                while ka < a_ptr[i + 1] and a_idx[ka] < j:
                    ka += 1
                v = 0.0
                if ka < a_ptr[i + 1] and a_idx[ka] == j:
                    v = 1.0 * a_val[ka]
                if v != 0.0:
                    idx[m] = j
                    val[m] = v
                    m += 1
            ptr[i + 1] = m
            continue
        for k in range(a_ptr[i], a_ptr[i + 1]):
            a_row[a_idx[k]] += a_val[k]
        length = 0
        for k in range(lo, hi):
            j = c_idx[k]
            if c_row[j] == 0.0:
                order[length] = j
                length += 1
            c_row[j] += 1.0
        for q in range(length):
            j = order[length - 1 - q]
            v = c_row[j] * a_row[j]
            if v != 0.0:
                idx[m] = j
                val[m] = v
                m += 1
        for q in range(length):
            c_row[order[q]] = 0.0
        for k in range(a_ptr[i], a_ptr[i + 1]):
            a_row[a_idx[k]] = 0.0
        ptr[i + 1] = m
    return ptr, idx[:m], val[:m]


@njit(cache=True)
def _matmat(n_rows, n_cols, a_ptr, a_idx, a_val, b_ptr, b_idx, b_val):
    """The product of two CSR matrices as scipy's ``csr_matmat`` forms it (Gustavson's row-by-row
    product with a linked list of the row's columns): the same sums in the same order, entries
    that sum to zero dropped, a row's columns in the reverse order of their first appearance."""
    nxt = np.full(n_cols, -1, np.int64)
    sums = np.zeros(n_cols)
    cap = 0
    for i in range(n_rows):  # scipy's csr_matmat_maxnnz: an upper bound of the entries
        for jj in range(a_ptr[i], a_ptr[i + 1]):
            j = a_idx[jj]
            cap += b_ptr[j + 1] - b_ptr[j]
    ptr = np.empty(n_rows + 1, a_ptr.dtype)
    idx = np.empty(cap, a_idx.dtype)
    val = np.empty(cap)
    ptr[0] = 0
    nnz = 0
    for i in range(n_rows):
        head = -2
        length = 0
        for jj in range(a_ptr[i], a_ptr[i + 1]):
            j = a_idx[jj]
            v = a_val[jj]
            for kk in range(b_ptr[j], b_ptr[j + 1]):
                k = b_idx[kk]
                sums[k] += v * b_val[kk]
                if nxt[k] == -1:
                    nxt[k] = head
                    head = k
                    length += 1
        for _ in range(length):
            if sums[head] != 0.0:
                idx[nnz] = head
                val[nnz] = sums[head]
                nnz += 1
            tmp = head
            head = nxt[head]
            nxt[tmp] = -1
            sums[tmp] = 0.0
        ptr[i + 1] = nnz
    return ptr, idx[:nnz].copy(), val[:nnz].copy()


def _extend(A):
    """The next level below ``A``: (P, R, splitting, A_coarse), or None where pyamg's
    ``_extend_hierarchy`` stops (a splitting of all C or all F points)."""
    n = A.shape[0]
    ptr, idx, data = A.indptr, A.indices, A.data
    s_ptr, s_idx, s_val = np.empty_like(ptr), np.empty_like(idx), np.empty_like(data)
    amg_core.classical_strength_of_connection_abs(n, THETA, ptr, idx, data, s_ptr, s_idx, s_val)
    c_ptr, c_idx, g_ptr, g_idx = _strength_graphs(n, s_ptr, s_idx, s_val)
    # C/F splitting on the graph without its diagonal and its transpose
    t_ptr, t_idx, _ = _transpose(n, n, g_ptr, g_idx, np.empty(len(g_idx)))
    splitting = np.empty(n, dtype=g_ptr.dtype)
    influence = np.zeros(n, dtype=g_ptr.dtype)
    amg_core.rs_cf_splitting(n, g_ptr, g_idx, t_ptr, t_idx, influence, splitting)
    coarse = int(np.sum(splitting))
    if coarse in (0, n):
        return None
    # direct interpolation from the strong connections, with A's values
    w_ptr, w_idx, w_val = _strong_values(n, c_ptr, c_idx, ptr, idx, data, np.zeros(n), np.zeros(n),
                                         np.empty(n, dtype=np.int64))
    p_ptr = np.empty_like(ptr)
    amg_core.rs_direct_interpolation_pass1(n, w_ptr, w_idx, splitting, p_ptr)
    p_idx = np.empty(p_ptr[-1], dtype=p_ptr.dtype)
    p_val = np.empty(p_ptr[-1], dtype=data.dtype)
    amg_core.rs_direct_interpolation_pass2(n, ptr, idx, data, w_ptr, w_idx, w_val, splitting,
                                           p_ptr, p_idx, p_val)
    P = sp.csr_array((p_val, p_idx, p_ptr), shape=(n, coarse))
    r_ptr, r_idx, r_val = _transpose(n, coarse, p_ptr, p_idx, p_val)
    R = sp.csr_array((r_val, r_idx, r_ptr), shape=(coarse, n))
    ra = _matmat(coarse, n, r_ptr, r_idx, r_val, ptr, idx, data)
    rap = _matmat(coarse, coarse, *ra, p_ptr, p_idx, p_val)
    A_coarse = sp.csr_array((rap[2], rap[1], rap[0]), shape=(coarse, coarse))
    return P, R, splitting.astype(bool), A_coarse


def ruge_stuben_levels(A, max_coarse: int = 50, max_levels: int = 30) -> list[Level]:
    """The levels of ``pyamg.ruge_stuben_solver(A, max_coarse=max_coarse, max_levels=max_levels,
    interpolation="direct")``, bit for bit (module docstring). ``A``: CSR, float64, square."""
    if A.format != "csr" or A.shape[0] != A.shape[1] or A.dtype != np.float64:
        raise ValueError("expected a square float64 CSR matrix")
    levels = [Level(A)]
    while len(levels) < max_levels and levels[-1].A.shape[0] > max_coarse:
        below = _extend(levels[-1].A)
        if below is None:
            break
        lv = levels[-1]
        lv.P, lv.R, lv.splitting, A_coarse = below
        levels.append(Level(A_coarse))
    return levels


def same_levels(a, b) -> bool:
    """Whether two hierarchies' levels (``.levels`` of either kind) are equal bit for bit: every
    level's ``A`` and, but on the coarsest, ``P``, ``R`` (CSR arrays, their dtypes, the shape)
    and C/F splitting."""
    def same(p, q):
        return p.shape == q.shape and all(
            np.array_equal(getattr(p, k), getattr(q, k))
            and getattr(p, k).dtype == getattr(q, k).dtype for k in ("indptr", "indices", "data"))
    la, lb = a.levels, b.levels
    return len(la) == len(lb) and all(same(p.A, q.A) for p, q in zip(la, lb)) and all(
        same(p.P, q.P) and same(p.R, q.R) and np.array_equal(p.splitting, q.splitting)
        for p, q in zip(la[:-1], lb[:-1]))
