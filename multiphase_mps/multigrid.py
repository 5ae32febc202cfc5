"""The PPE's preconditioned conjugate gradient and its multigrid V-cycle, in one numba call.

The Ruge–Stüben hierarchy is pyamg's (strength graph, C/F splitting, direct interpolation
(:data:`INTERPOLATION`), Galerkin coarse operators ``A_{l+1} = R_l A_l P_l`` with ``R_l = P_l^T``),
set up by :mod:`~multiphase_mps.rs_setup` on pyamg's compiled kernels without its Python layer
(the same levels bit for bit); what this module replaces is the *cycle* and the Krylov loop
around it. Through scipy's ``cg`` and pyamg's ``aspreconditioner`` each CG iteration costs,
besides its own product ``A p``, two more fine-level products that only measure a residual
nobody reads (pyamg's ``solve`` computes ``||b - A x||`` before and after its single cycle), and
about thirty Python-level calls. Here the hierarchy's CSR arrays are concatenated once per build
and the whole solve, CG and V-cycles, is one compiled function.

The V-cycle is pyamg's (``cycle="V"``): on each level a pre-smoothing by Gauss–Seidel, the
residual restricted by ``R``, the coarse correction prolonged by ``P``, a post-smoothing; on the
coarsest level the pseudo-inverse of its dense matrix (pyamg's ``"pinv"``). The smoothing is one
of :data:`SMOOTHERS`: by default one forward sweep before and one backward sweep after, half of
pyamg's ``ruge_stuben_solver`` default (a forward-backward pair on each side); on the dam break
that costs one more CG iteration per solve and less time (docs/speed.md). With ``blocks=1``
the cycle is pyamg's with the same smoother to round-off (``tests/engine/test_multigrid.py``).

Each level matrix is kept as its off-diagonal part and its diagonal (:func:`split_diagonal`),
and the one forward sweep of the default cycle, which starts from zero, is fused with the
residual after it (:func:`_presmooth_from_zero`): a V-cycle of the 2D dam break's PPE (21k
unknowns) took 0.6 times as long as with pyamg's layout (session 21, docs/speed.md).

Threads. Gauss–Seidel is sequential; with ``blocks > 1`` each level's rows are split into that
many contiguous blocks swept in parallel, each block reading the other blocks' values from
before the sweep (the hybrid Gauss–Seidel of hypre, Baker et al. 2011, "Multigrid smoothers for
ultraparallel computing", SIAM J. Sci. Comput. 33(5)). A block's forward sweep is
``x <- x + (D + L_b)^{-1} (b - A x)`` with ``L_b`` the strictly lower part *inside* the blocks;
the backward sweep uses its transpose, so the cycle stays symmetric, as CG needs, and the
smoother converges because ``D - A_off`` (the diagonal less the couplings between blocks) is
diagonally dominant for the PPE matrix. The engine keeps the particles cell-sorted at every
hierarchy build, so contiguous rows are contiguous in space and few couplings cross a block
boundary. The block count is fixed (not the thread count), so the result does not depend on how
many threads run it. Measured on 2 cores, eight blocks were slower than one (docs/speed.md): a
parallel region costs more than half a sweep saves, so one block is the default. For the same
reason only the fine levels' products and residuals run in parallel (``PARALLEL_ROWS``), and the
dot products and vector updates of CG are sequential.

CG: Hestenes–Stiefel with the preconditioner ``z = M r`` (one V-cycle from ``z = 0``), stopping
when the recursive residual ``||r|| <= rtol ||b||``, as scipy's ``cg`` with ``atol = 0``; an
iteration is one product ``A p``, counted as scipy's callback counts them.
"""
from __future__ import annotations

import numpy as np
import pyamg
import scipy.linalg as sla
from numba import njit, prange

from .rs_setup import Hierarchy, ruge_stuben_levels

#: the smoothers (pyamg's presmoother and postsmoother): "symmetric" is pyamg's default for
#: ``ruge_stuben_solver``, a forward and a backward sweep on either side of the coarse correction;
#: "forward-backward" is one forward sweep before and one backward sweep after, half the smoothing
#: and still a symmetric cycle (the post-smoother is the pre-smoother's adjoint)
SMOOTHERS = {
    "symmetric": (("gauss_seidel", {"sweep": "symmetric"}), ("gauss_seidel", {"sweep": "symmetric"})),
    "forward-backward": (("gauss_seidel", {"sweep": "forward"}), ("gauss_seidel", {"sweep": "backward"})),
}
#: Ruge–Stüben interpolation (Stüben 2001, "A review of algebraic multigrid", J. Comput. Appl.
#: Math. 128, section 4.2): "direct" interpolates each F-point from its strong C-neighbours only,
#: where pyamg's default "classical" also distributes the strong F-F couplings through the common
#: C-neighbours: costlier to build, and a denser P makes the Galerkin product costlier. Measured
#: on PPE matrices (pyamg 5, best of 5 set-ups, CG to rtol 1e-8 on a random right-hand side): a
#: 2D dam break (21k unknowns) 54 to 33 ms per set-up, 7 iterations either way; the 3D dam break
#: (11k) 64 to 22 ms, 8 either way; the cargo dump's (3.7k, a falling stream) 15 to 11 ms, 12 and
#: 11 iterations
INTERPOLATION = "direct"
#: unknowns of the coarsest level at most (its dense pseudo-inverse is the coarse solve)
MAX_COARSE = 50
#: rows per Gauss–Seidel block at least: below this a level is swept by one block (the cost of a
#: parallel region exceeds the sweep, and the coarse levels keep pyamg's sequential smoother)
MIN_BLOCK_ROWS = 2048
#: rows from which a product or residual runs on all threads (below, a parallel region costs
#: more than it saves; the result is the same either way, each row being summed in order)
PARALLEL_ROWS = 8192

# Column indices are unsigned (uint32) throughout: numba wraps a negative signed index around,
# which costs a compare and a select per access; with unsigned indices a CSR product ran in half
# the time (2D 13-point matrix, 22.5k rows: 286 against 558 us) and a Gauss–Seidel sweep as fast
# as pyamg's C++ (403 against 409 us; 647 with signed indices).


@njit(cache=True)
def _dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, inline="always")
def _row_product(ptr, idx, val, x, i):
    """Row ``i`` of the CSR product, sum_k val[k] x[idx[k]], in two interleaved partial sums:
    one chain of dependent additions per row was the bound of a product (a 2D PPE matrix, 21k
    rows, 12 entries per row: 233 against 209 us, measured in session 21)."""
    s0 = 0.0
    s1 = 0.0
    k = ptr[i]
    end = ptr[i + 1]
    while k + 1 < end:
        s0 += val[k] * x[idx[k]]
        s1 += val[k + 1] * x[idx[k + 1]]
        k += 2
    if k < end:
        s0 += val[k] * x[idx[k]]
    return s0 + s1


@njit(cache=True)
def split_diagonal(ptr, idx, val):
    """A CSR matrix with sorted columns as its off-diagonal part (CSR, the same column order)
    and its diagonal.

    The smoother and the level residuals read the diagonal from its own array: a Gauss–Seidel
    sweep then has no test for the diagonal entry in its inner loop and multiplies by the
    stored ``1 / a_ii`` instead of dividing (session 21, the 2D PPE matrix of
    :func:`_row_product`: a sweep 310 to 241 us, and 212 us with its two partial sums).

    Returns (off_ptr, off_idx, off_val, diag, inv_diag, upper): ``inv_diag`` is 0 where ``a_ii``
    is 0 (such a row is left unchanged by a sweep, as pyamg's ``gauss_seidel`` leaves it);
    ``upper[i]`` is where row ``i``'s columns above ``i`` begin in the off-diagonal arrays
    (:func:`_presmooth_from_zero`). Raises ValueError if a row's columns are not sorted.
    """
    n = ptr.shape[0] - 1
    diag = np.zeros(n)
    off_ptr = np.empty(n + 1, dtype=np.int64)
    upper = np.empty(n, dtype=np.int64)
    off_ptr[0] = 0
    m = 0
    for i in range(n):
        for k in range(ptr[i], ptr[i + 1]):
            if k > ptr[i] and idx[k] <= idx[k - 1]:
                raise ValueError("split_diagonal needs sorted, unique columns in every row")
            if idx[k] == i:
                diag[i] += val[k]
            else:
                m += 1
        off_ptr[i + 1] = m
    off_idx = np.empty(m, dtype=np.uint32)
    off_val = np.empty(m)
    m = 0
    for i in range(n):
        upper[i] = -1
        for k in range(ptr[i], ptr[i + 1]):
            if idx[k] != i:
                if idx[k] > i and upper[i] < 0:
                    upper[i] = m
                off_idx[m] = idx[k]
                off_val[m] = val[k]
                m += 1
        if upper[i] < 0:
            upper[i] = m
    inv_diag = np.zeros(n)
    for i in range(n):
        if diag[i] != 0.0:
            inv_diag[i] = 1.0 / diag[i]
    return off_ptr, off_idx, off_val, diag, inv_diag, upper


@njit(cache=True)
def _presmooth_from_zero(ptr, idx, val, inv_diag, upper, x, b, r):
    """A forward Gauss–Seidel sweep from ``x = 0`` and the residual ``r = b - A x`` after it,
    on the off-diagonal CSR with sorted columns (:func:`split_diagonal`).

    From zero, row ``i`` of the sweep reads only its columns below ``i`` (the others are still
    0), and after the sweep ``b_i - sum_{j<i} a_ij x_j - a_ii x_i`` is 0, so the residual is
    ``-sum_{j>i} a_ij x_j``: together they read every entry once, where a sweep and a residual
    read each twice. The same values as :func:`_gauss_seidel` then :func:`_residual`, to
    round-off. A row with ``a_ii = 0`` keeps ``x_i = 0`` and its whole residual.

    The two partial sums of :func:`_row_product` are written out in both loops on purpose: the
    same loop as a shared function over a column range made the whole CG solve 1.2 to 1.3 times
    slower than the code before this kernel, where written out it takes 0.66 times as long (the
    PPE of the 2D dam break at 23.6k particles, both in one process, minima of 100; session 21).
    """
    n = b.shape[0]
    for i in range(n):
        s0 = b[i]
        s1 = 0.0
        k = ptr[i]
        end = upper[i]
        while k + 1 < end:
            s0 -= val[k] * x[idx[k]]
            s1 += val[k + 1] * x[idx[k + 1]]
            k += 2
        if k < end:
            s0 -= val[k] * x[idx[k]]
        if inv_diag[i] != 0.0:
            x[i] = (s0 - s1) * inv_diag[i]
            r[i] = 0.0
        else:
            x[i] = 0.0
            r[i] = s0 - s1
    for i in range(n):
        s0 = 0.0
        s1 = 0.0
        k = upper[i]
        end = ptr[i + 1]
        while k + 1 < end:
            s0 += val[k] * x[idx[k]]
            s1 += val[k + 1] * x[idx[k + 1]]
            k += 2
        if k < end:
            s0 += val[k] * x[idx[k]]
        r[i] -= s0 + s1


@njit(cache=True, parallel=True)
def _residual(ptr, idx, val, diag, x, b, r):
    """r = b - A x, with A = diag + the off-diagonal CSR (``ptr``, ``idx``, ``val``;
    :func:`split_diagonal`)."""
    n = b.shape[0]
    if n >= PARALLEL_ROWS:
        for i in prange(n):
            r[i] = b[i] - diag[i] * x[i] - _row_product(ptr, idx, val, x, i)
    else:
        for i in range(n):
            r[i] = b[i] - diag[i] * x[i] - _row_product(ptr, idx, val, x, i)


@njit(cache=True, parallel=True)
def _matvec(ptr, idx, val, src, dst, accumulate):
    """dst (+)= M src for the CSR matrix M (``dst`` has its rows)."""
    n = dst.shape[0]
    if n >= PARALLEL_ROWS:
        for i in prange(n):
            s = _row_product(ptr, idx, val, src, i)
            dst[i] = dst[i] + s if accumulate else s
    else:
        for i in range(n):
            s = _row_product(ptr, idx, val, src, i)
            dst[i] = dst[i] + s if accumulate else s


@njit(cache=True, inline="always")
def _relax_row(ptr, idx, val, inv_diag, x, x_old, b, i, lo, hi):
    """x_i = (b_i - sum_{j != i} a_ij x_j) / a_ii over the off-diagonal CSR, reading ``x_old``
    for columns outside [lo, hi)."""
    s = b[i]
    for k in range(ptr[i], ptr[i + 1]):
        j = idx[k]
        if lo <= j < hi:
            s -= val[k] * x[j]
        else:
            s -= val[k] * x_old[j]
    if inv_diag[i] != 0.0:
        x[i] = s * inv_diag[i]


@njit(cache=True, parallel=True)
def _gauss_seidel(ptr, idx, val, inv_diag, x, b, blocks, backward, x_old):
    """One Gauss–Seidel sweep (forward, or ``backward``) in ``blocks`` contiguous blocks, on the
    off-diagonal CSR and ``1 / a_ii`` (:func:`split_diagonal`).

    Inside a block the new values are used as they come; a column in another block reads
    ``x_old``, the values from before the sweep (with ``blocks = 1`` this is plain Gauss–Seidel,
    pyamg's ``gauss_seidel``, to round-off: the row sum is taken in another order).
    """
    n = b.shape[0]
    if blocks == 1:
        # the loop of _relax_row without its block test, written out on purpose: calling
        # _relax_row with the whole range as the block made a V-cycle take 4.5 ms instead of
        # 2.7 (dam break, 21k unknowns, measured in session 11)
        for t in range(n):
            i = n - 1 - t if backward else t
            if inv_diag[i] != 0.0:
                x[i] = (b[i] - _row_product(ptr, idx, val, x, i)) * inv_diag[i]
        return
    for i in prange(n):
        x_old[i] = x[i]
    size = (n + blocks - 1) // blocks
    for blk in prange(blocks):
        lo = blk * size
        hi = min(n, lo + size)
        for t in range(hi - lo):
            _relax_row(ptr, idx, val, inv_diag, x, x_old, b, hi - 1 - t if backward else lo + t,
                       lo, hi)


@njit(cache=True)
def _vcycle(rhs, levels, a_ptr, a_idx, a_val, a_po, a_zo, a_diag, a_inv, a_upper, p_ptr, p_idx,
            p_val, p_po, p_zo, r_ptr, r_idx, r_val, r_po, r_zo, sizes, vo, blocks, symmetric,
            coarse_inv, z, bl, res, x_old):
    """z = V-cycle(rhs) from z = 0 (pyamg's ``cycle="V"``); ``bl``, ``res``: level work vectors
    (the concatenation of every level's right-hand side and residual), ``x_old``: sweep scratch.
    ``symmetric``: a forward and a backward sweep before and after the coarse correction, else
    one forward sweep before and one backward after (:data:`SMOOTHERS`).

    Level ``l``'s matrices are the slices ``[po[l], po[l+1])`` of the concatenated ``ptr`` arrays
    (each its own indptr, from 0) and ``[zo[l], zo[l+1])`` of ``idx`` and ``val``; its vectors
    the slice ``[vo[l], vo[l+1])``. The level matrices ``A`` are stored split
    (:func:`split_diagonal`): ``a_*`` hold the off-diagonal part, ``a_diag`` and ``a_inv`` (sliced
    like the vectors) the diagonal and its inverse, ``a_upper`` where each row's columns above
    the diagonal begin (:func:`_presmooth_from_zero`, the pre-smoothing of the default
    forward-backward cycle on one block).
    """
    n0 = sizes[0]
    bl[:n0] = rhs
    z[:] = 0.0
    last = levels - 1
    # down: smooth, restrict the residual
    for lv in range(last):
        A = (a_ptr[a_po[lv]:a_po[lv + 1]], a_idx[a_zo[lv]:a_zo[lv + 1]],
             a_val[a_zo[lv]:a_zo[lv + 1]])
        dg, inv = a_diag[vo[lv]:vo[lv + 1]], a_inv[vo[lv]:vo[lv + 1]]
        R = (r_ptr[r_po[lv]:r_po[lv + 1]], r_idx[r_zo[lv]:r_zo[lv + 1]],
             r_val[r_zo[lv]:r_zo[lv + 1]])
        zl, bll, rl = z[vo[lv]:vo[lv + 1]], bl[vo[lv]:vo[lv + 1]], res[vo[lv]:vo[lv + 1]]
        if not symmetric and blocks[lv] == 1:
            # the one forward sweep starts from z = 0: sweep and residual in one read
            _presmooth_from_zero(A[0], A[1], A[2], inv, a_upper[vo[lv]:vo[lv + 1]], zl, bll, rl)
        else:
            for sweep in range(2 if symmetric else 1):  # forward (then backward)
                _gauss_seidel(A[0], A[1], A[2], inv, zl, bll, blocks[lv], sweep == 1, x_old)
            _residual(A[0], A[1], A[2], dg, zl, bll, rl)
        _matvec(R[0], R[1], R[2], rl, bl[vo[lv + 1]:vo[lv + 2]], False)
    # coarsest: dense pseudo-inverse
    oc = vo[last]
    z[oc:vo[last + 1]] = coarse_inv @ bl[oc:vo[last + 1]]
    # up: prolong the correction, smooth
    for lv in range(last - 1, -1, -1):
        A = (a_ptr[a_po[lv]:a_po[lv + 1]], a_idx[a_zo[lv]:a_zo[lv + 1]],
             a_val[a_zo[lv]:a_zo[lv + 1]])
        inv = a_inv[vo[lv]:vo[lv + 1]]
        P = (p_ptr[p_po[lv]:p_po[lv + 1]], p_idx[p_zo[lv]:p_zo[lv + 1]],
             p_val[p_zo[lv]:p_zo[lv + 1]])
        zl, bll = z[vo[lv]:vo[lv + 1]], bl[vo[lv]:vo[lv + 1]]
        _matvec(P[0], P[1], P[2], z[vo[lv + 1]:vo[lv + 2]], zl, True)
        for sweep in range(0 if symmetric else 1, 2):  # (forward, then) backward
            _gauss_seidel(A[0], A[1], A[2], inv, zl, bll, blocks[lv], sweep == 1, x_old)


@njit(cache=True)
def _axpy_pair(alpha, p, q, x, r):
    """x += alpha p; r -= alpha q (the CG update)."""
    for i in range(x.shape[0]):
        x[i] += alpha * p[i]
        r[i] -= alpha * q[i]


@njit(cache=True)
def _new_direction(z, beta, p):
    """p = z + beta p over p's length (z may be longer: the hierarchy's work vector)."""
    for i in range(p.shape[0]):
        p[i] = z[i] + beta * p[i]


@njit(cache=True)
def _pcg(ptr, idx, val, b, x, rtol, maxiter, levels, a_ptr, a_idx, a_val, a_po, a_zo, a_diag,
         a_inv, a_upper, p_ptr, p_idx, p_val, p_po, p_zo, r_ptr, r_idx, r_val, r_po, r_zo, sizes,
         vo, blocks, symmetric, coarse_inv, z_all, bl, res, x_old):
    """CG on ``A x = b`` preconditioned by one V-cycle; ``x`` is the initial guess and the result.

    Returns (iterations, ||r|| / ||b|| of the recursive residual, breakdown flag)."""
    n = b.shape[0]
    r = np.empty(n)
    q = np.empty(n)
    _matvec(ptr, idx, val, x, r, False)
    for i in range(n):
        r[i] = b[i] - r[i]
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        bnorm = 1.0
    tol = rtol * bnorm
    rnorm = np.sqrt(_dot(r, r))
    if rnorm <= tol:
        return 0, rnorm / bnorm, False
    _vcycle(r, levels, a_ptr, a_idx, a_val, a_po, a_zo, a_diag, a_inv, a_upper, p_ptr, p_idx,
            p_val, p_po, p_zo, r_ptr, r_idx, r_val, r_po, r_zo, sizes, vo, blocks, symmetric,
            coarse_inv, z_all, bl, res, x_old)
    p = z_all[:n].copy()
    rz = _dot(r, p)
    it = 0
    while it < maxiter:
        _matvec(ptr, idx, val, p, q, False)
        pq = _dot(p, q)
        if not (pq > 0.0) or not (rz > 0.0):
            return it, rnorm / bnorm, True  # lost positive definiteness (or NaN)
        alpha = rz / pq
        _axpy_pair(alpha, p, q, x, r)
        it += 1
        rnorm = np.sqrt(_dot(r, r))
        if rnorm <= tol:
            break
        _vcycle(r, levels, a_ptr, a_idx, a_val, a_po, a_zo, a_diag, a_inv, a_upper, p_ptr, p_idx,
                p_val, p_po, p_zo, r_ptr, r_idx, r_val, r_po, r_zo, sizes, vo, blocks, symmetric,
                coarse_inv, z_all, bl, res, x_old)
        rz_new = _dot(r, z_all[:n])
        beta = rz_new / rz
        rz = rz_new
        _new_direction(z_all, beta, p)
    return it, rnorm / bnorm, False


def _concat_arrays(triples):
    """One CSR array triple for several matrices given as (indptr, indices, data), with each
    one's offsets into it."""
    ptr = np.concatenate([t[0].astype(np.int64) for t in triples]) if triples else \
        np.zeros(1, np.int64)
    idx = np.concatenate([t[1].astype(np.uint32) for t in triples]) if triples else \
        np.zeros(0, np.uint32)
    val = np.concatenate([t[2].astype(np.float64) for t in triples]) if triples else np.zeros(0)
    po = np.cumsum([0] + [t[0].shape[0] for t in triples]).astype(np.int64)
    zo = np.cumsum([0] + [t[1].shape[0] for t in triples]).astype(np.int64)
    return ptr, idx, val, po, zo


def _concat(mats):
    """One CSR array triple for several scipy CSR matrices, with each one's offsets into it."""
    return _concat_arrays([(m.indptr, m.indices[:m.nnz], m.data[:m.nnz]) for m in mats])


def hierarchy(A, smoother: str = "forward-backward"):
    """The Ruge–Stüben hierarchy of ``A`` (pyamg, :data:`INTERPOLATION`, coarsest level at most
    :data:`MAX_COARSE` unknowns) with the named smoother (:data:`SMOOTHERS`)."""
    if smoother not in SMOOTHERS:
        raise ValueError(f"smoother must be one of {tuple(SMOOTHERS)}, got {smoother!r}")
    pre, post = SMOOTHERS[smoother]
    ml = pyamg.ruge_stuben_solver(A, max_coarse=MAX_COARSE, interpolation=INTERPOLATION,
                                  presmoother=pre, postsmoother=post)
    ml.smoother_name = smoother
    return ml


def lean_hierarchy(A, smoother: str = "forward-backward"):
    """:func:`hierarchy`'s levels, bit for bit, set up without pyamg's Python layer
    (:mod:`~multiphase_mps.rs_setup`), for :class:`VCycle`."""
    if smoother not in SMOOTHERS:
        raise ValueError(f"smoother must be one of {tuple(SMOOTHERS)}, got {smoother!r}")
    if INTERPOLATION != "direct":
        raise ValueError("the lean set-up builds direct interpolation only")
    return Hierarchy(ruge_stuben_levels(A, max_coarse=MAX_COARSE), smoother)


def preconditioner(A, smoother: str = "forward-backward", blocks: int = 1, compiled: bool = True):
    """A new hierarchy for ``A`` as the PPE's preconditioner: a compiled :class:`VCycle` on the
    lean set-up, or with ``compiled=False`` pyamg's own hierarchy and V-cycle operator for
    scipy's ``cg`` (the reference path)."""
    if compiled:
        return VCycle(lean_hierarchy(A, smoother), blocks)
    return hierarchy(A, smoother).aspreconditioner(cycle="V")


class VCycle:
    """A pyamg Ruge–Stüben hierarchy as flat arrays, applied by compiled code.

    Parameters
    ----------
    ml : pyamg.MultilevelSolver or multiphase_mps.rs_setup.Hierarchy
        The hierarchy from :func:`hierarchy` or :func:`lean_hierarchy` (its ``levels`` and
        ``smoother_name``; the matrices are copied, so it may be discarded); its smoother is the
        cycle's.
    parallel_blocks : int
        Gauss–Seidel blocks on each level with at least ``MIN_BLOCK_ROWS`` rows per block
        (1: pyamg's sequential smoother everywhere; the module docstring).
    """

    def __init__(self, ml, parallel_blocks: int = 1):
        if parallel_blocks < 1:
            raise ValueError("parallel_blocks must be at least 1")
        self.symmetric = getattr(ml, "smoother_name", "symmetric") == "symmetric"
        levels = ml.levels
        for lv in levels[:-1]:
            for m in (lv.A, lv.P, lv.R):
                if not m.has_canonical_format:  # sorted columns, no duplicates (split_diagonal)
                    m.sum_duplicates()
        A = [lv.A.tocsr() for lv in levels]
        self.levels = len(levels)
        self.sizes = np.array([a.shape[0] for a in A], dtype=np.int64)
        self.vo = np.cumsum(np.concatenate([[0], self.sizes])).astype(np.int64)
        # the level matrices split into off-diagonal part and diagonal (split_diagonal)
        split = [split_diagonal(a.indptr.astype(np.int64), a.indices.astype(np.uint32),
                                a.data.astype(np.float64)) for a in A[:-1]]
        self.a = _concat_arrays([t[:3] for t in split])
        self.a_diag = np.concatenate([t[3] for t in split]) if split else np.zeros(0)
        self.a_inv = np.concatenate([t[4] for t in split]) if split else np.zeros(0)
        self.a_upper = np.concatenate([t[5] for t in split]) if split else np.zeros(0, np.int64)
        self.p = _concat([lv.P.tocsr() for lv in levels[:-1]])
        self.r = _concat([lv.R.tocsr() for lv in levels[:-1]])
        self.blocks = np.array([max(1, min(parallel_blocks, int(s) // MIN_BLOCK_ROWS))
                                for s in self.sizes], dtype=np.int64)
        # pyamg's "pinv" coarse solver: the pseudo-inverse of the coarsest matrix, dense
        self.coarse_inv = np.ascontiguousarray(sla.pinv(A[-1].toarray()))
        total = int(self.vo[-1])
        self._z = np.zeros(total)
        self._bl = np.zeros(total)
        self._res = np.zeros(total)
        self._x_old = np.zeros(int(self.sizes[0]))
        self.shape = (int(self.sizes[0]),) * 2

    def _arrays(self):
        """The hierarchy's arrays then the work vectors, in :func:`_vcycle`'s order."""
        return (self.levels, *self.a, self.a_diag, self.a_inv, self.a_upper, *self.p, *self.r,
                self.sizes, self.vo, self.blocks, self.symmetric, self.coarse_inv, self._z,
                self._bl, self._res, self._x_old)

    def apply(self, rhs: np.ndarray) -> np.ndarray:
        """One V-cycle from zero on ``rhs`` (the preconditioner ``M rhs``), a new array."""
        rhs = np.ascontiguousarray(rhs, dtype=np.float64)
        if self.levels == 1:
            return self.coarse_inv @ rhs
        _vcycle(rhs, *self._arrays())
        return self._z[: self.shape[0]].copy()

    def cg(self, A, b, x0, rtol: float, maxiter: int):
        """Solve ``A x = b`` from ``x0`` by CG with this preconditioner.

        Returns (x, iterations, recursive relative residual, breakdown)."""
        x = np.array(x0, dtype=np.float64, copy=True)
        if self.levels == 1:  # one level: the pseudo-inverse is the solve
            x = self.coarse_inv @ b
            return x, 1, 0.0, False
        # scipy keeps signed indices; the non-negative int32 ones read as uint32 unchanged
        idx = A.indices.view(np.uint32) if A.indices.dtype == np.int32 else \
            A.indices.astype(np.uint32)
        it, rel, broke = _pcg(A.indptr.astype(np.int64, copy=False), idx, A.data, b, x,
                              float(rtol), int(maxiter), *self._arrays())
        return x, int(it), float(rel), bool(broke)
