"""Numba kernels of the granular model: accumulated weight (paper Eqs. 8-9) and friction (Eqs. 7, 10, 11).

Arrays in, arrays out; no classes. Heights and horizontal coordinates are measured in the frame of
gravity (``h = -x . g_hat``, ``s`` the components normal to it), so a tilted gravity (the inclined
plane) tilts the columns with it.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from multiphase_mps.periodic import distance2, nearest_image, separation

MATERIAL = 0
WALL = 1
DUMMY = 2


# ----------------------------------------------------------------------------- accumulated weight

@njit(cache=True, parallel=True)
def column_links(h, s, x, v, kind, is_grain, start, nbr, r_window, gap, contact_speed, up, rise,
                 g_hat, frame, period=None):
    """``up[i]``: the nearest grain above particle i in its column, or -1.

    The column of i is the window ``|s_j - s_i| < r_window`` (both horizontal axes in 3D). The
    link exists if that grain is at most ``gap`` higher and no wall or dummy particle of the window
    lies between them: so a gap in the material or a wall (the container's floor) ends the column.
    A grain that approaches i or leaves it faster than ``contact_speed`` along their line of
    centres (``|(v_j - v_i) . e_ij| > contact_speed``) is not resting on i but landing on it or
    falling away from it: it is not a link candidate, so a stream falling onto a pile does not load
    it with everything above (``contact_speed <= 0``: no velocity test). Computed for grains and
    wall particles (walls carry the weight above them for the grain-wall pairs of Eq. 9); -1 for
    the others. ``rise[i]``: the height of that grain above i [m] (0 without one).

    ``h`` and ``s`` are the heights and horizontal coordinates; with ``period`` (a periodic
    scene, :mod:`multiphase_mps.periodic`) a pair's are taken from its nearest-image separation
    instead, through ``g_hat`` and the horizontal axes ``frame`` (rows), since a particle's own
    ``h`` and ``s`` change by a period's projection when it crosses a seam.
    """
    ns = s.shape[1]
    dim = x.shape[1]
    for i in prange(h.shape[0]):
        up[i] = -1
        rise[i] = 0.0
        if not (is_grain[i] or kind[i] == WALL):
            continue
        best = gap
        best_j = -1
        block = gap
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if period is None:
                dh = h[j] - h[i]
            else:
                dh = 0.0
                for a in range(dim):
                    dh -= nearest_image(x[j, a] - x[i, a], period[a]) * g_hat[a]
            if dh <= 0.0:
                continue
            inside = True
            for c in range(ns):
                if period is None:
                    ds = s[j, c] - s[i, c]
                else:
                    ds = 0.0
                    for a in range(dim):
                        ds += nearest_image(x[j, a] - x[i, a], period[a]) * frame[c, a]
                if abs(ds) >= r_window:
                    inside = False
            if not inside:
                continue
            if is_grain[j]:
                if contact_speed > 0.0:
                    vn = 0.0
                    r2 = 0.0
                    for a in range(x.shape[1]):
                        d = separation(x, i, j, a, period)
                        vn += (v[j, a] - v[i, a]) * d
                        r2 += d * d
                    if abs(vn) > contact_speed * np.sqrt(r2):
                        continue
                if dh < best:
                    best = dh
                    best_j = j
            elif kind[j] != MATERIAL and dh < block:
                block = dh
        if best_j >= 0 and best < block:
            up[i] = best_j
            rise[i] = best


@njit(cache=True)
def column_heights(up, rise, above):
    """``above[i]``: the height [m] of the top of i's connected column above i itself, summed link
    by link (``rise``: each link's height, :func:`column_links`), for a periodic scene, in which a
    particle's wrapped height jumps at a seam. Each chain is walked up to a particle already done
    and then filled on the way back, so every particle is visited a bounded number of times; a
    chain that came back to itself around a period (no scene makes one: the links rise) is cut."""
    n = up.shape[0]
    state = np.zeros(n, dtype=np.int8)  # 0 to do, 1 on the current walk, 2 done
    stack = np.empty(n, dtype=np.int64)
    for i0 in range(n):
        if state[i0] == 2:
            continue
        m = 0
        k = i0
        while k >= 0 and state[k] == 0:
            state[k] = 1
            stack[m] = k
            m += 1
            k = up[k]
        while m > 0:
            m -= 1
            k = stack[m]
            j = up[k]
            above[k] = rise[k] + above[j] if (j >= 0 and state[j] == 2) else 0.0
            state[k] = 2


@njit(cache=True)
def column_tops(h, up, order_desc, top):
    """Height of the top of each particle's connected column (``order_desc``: by height, highest first)."""
    for q in range(order_desc.shape[0]):
        i = order_desc[q]
        j = up[i]
        top[i] = h[i] if j < 0 else top[j]


@njit(cache=True)
def _bit_add(tree, pos, value):
    pos += 1
    while pos < tree.shape[0]:
        tree[pos] += value
        pos += pos & (-pos)


@njit(cache=True)
def _bit_prefix(tree, pos):
    """Sum of the first ``pos`` entries."""
    s = 0.0
    while pos > 0:
        s += tree[pos]
        pos -= pos & (-pos)
    return s


@njit(cache=True)
def window_sums_2d(src_s, src_h, src_w, q_s, q_lo_h, q_hi_h, r_window, out, tent=False):
    """``out[q] = sum of src_w over sources with |s - q_s| < r and q_lo_h < h <= q_hi_h`` (2D).

    An offline sweep over height with a Fenwick tree over the sources' horizontal rank:
    O((N + Q) log N), exact. Each query is answered as S(h > q_lo_h) - S(h > q_hi_h).

    With ``tent`` each source counts ``1 - |s - q_s| / r``: a second tree holds
    ``w (s - s_min)``, and since the weight is linear in ``s`` on each side of the query, each
    side is ``a S0 + b S1`` of the two trees' prefix sums (exact up to round-off).
    """
    nsrc = src_s.shape[0]
    nq = q_s.shape[0]
    by_s = np.argsort(src_s)
    s_sorted = src_s[by_s]
    rank = np.empty(nsrc, dtype=np.int64)
    for r in range(nsrc):
        rank[by_s[r]] = r
    lo = np.searchsorted(s_sorted, q_s - r_window, side="right")
    hi = np.searchsorted(s_sorted, q_s + r_window, side="left")
    mid = np.searchsorted(s_sorted, q_s, side="right")
    s0 = src_s.min() if nsrc else 0.0
    inv = 1.0 / r_window
    src_order = np.argsort(-src_h)
    # thresholds: 2 per query, processed from the highest down
    thr = np.empty(2 * nq)
    thr[:nq] = q_lo_h
    thr[nq:] = q_hi_h
    thr_order = np.argsort(-thr)
    tree = np.zeros(nsrc + 1)
    tree1 = np.zeros(nsrc + 1 if tent else 1)
    for q in range(nq):
        out[q] = 0.0
    p = 0
    for t in range(2 * nq):
        k = thr_order[t]
        level = thr[k]
        while p < nsrc and src_h[src_order[p]] > level:
            j = src_order[p]
            _bit_add(tree, rank[j], src_w[j])
            if tent:
                _bit_add(tree1, rank[j], src_w[j] * (src_s[j] - s0))
            p += 1
        q = k if k < nq else k - nq
        if tent:
            d = (q_s[q] - s0) * inv
            left0 = _bit_prefix(tree, mid[q]) - _bit_prefix(tree, lo[q])
            left1 = _bit_prefix(tree1, mid[q]) - _bit_prefix(tree1, lo[q])
            right0 = _bit_prefix(tree, hi[q]) - _bit_prefix(tree, mid[q])
            right1 = _bit_prefix(tree1, hi[q]) - _bit_prefix(tree1, mid[q])
            val = (1.0 - d) * left0 + inv * left1 + (1.0 + d) * right0 - inv * right1
        else:
            val = _bit_prefix(tree, hi[q]) - _bit_prefix(tree, lo[q])
        if k < nq:
            out[q] += val
        else:
            out[q] -= val


@njit(cache=True, parallel=True)
def window_sums_3d(src_s, src_h, src_w, q_s, q_lo_h, q_hi_h, r_window, out, tent=False):
    """The 3D counterpart of :func:`window_sums_2d` (a square window in both horizontal axes).

    Sources are binned into horizontal cells of side ``2 r_window`` (a window then meets at most
    2 x 2 cells), each cell sorted by height; a query bisects each cell's heights and adds the
    sources of its height range that lie in the window. Exact; O(Q (log N + m)) with ``m`` the
    sources of a column segment (the column height in particles, N^(1/3) for a compact pile).
    With ``tent`` each source counts ``(1 - |ds_0|/r)(1 - |ds_1|/r)``: the tensor-product tent of
    :func:`window_sums_2d`, one per lattice column at any horizontal offset.
    """
    nsrc = src_s.shape[0]
    cell = 2.0 * r_window
    smin0 = src_s[:, 0].min() if nsrc else 0.0
    smin1 = src_s[:, 1].min() if nsrc else 0.0
    nc0 = int((src_s[:, 0].max() - smin0) / cell) + 1 if nsrc else 1
    nc1 = int((src_s[:, 1].max() - smin1) / cell) + 1 if nsrc else 1
    cid = np.empty(nsrc, dtype=np.int64)
    for j in range(nsrc):
        cid[j] = int((src_s[j, 0] - smin0) / cell) * nc1 + int((src_s[j, 1] - smin1) / cell)
    # sort by (cell, height)
    key = np.empty(nsrc)
    hmin = src_h.min() if nsrc else 0.0
    hspan = (src_h.max() - hmin + 1.0) if nsrc else 1.0
    for j in range(nsrc):
        key[j] = cid[j] + (src_h[j] - hmin) / hspan * 0.5
    order = np.argsort(key)
    cstart = np.zeros(nc0 * nc1 + 1, dtype=np.int64)
    for j in range(nsrc):
        cstart[cid[j] + 1] += 1
    for c in range(nc0 * nc1):
        cstart[c + 1] += cstart[c]
    hs = src_h[order]
    for q in prange(q_s.shape[0]):
        total = 0.0
        c0a = int(np.floor((q_s[q, 0] - r_window - smin0) / cell))
        c1a = int(np.floor((q_s[q, 1] - r_window - smin1) / cell))
        for c0 in range(max(c0a, 0), min(c0a + 2, nc0 - 1) + 1):
            for c1 in range(max(c1a, 0), min(c1a + 2, nc1 - 1) + 1):
                c = c0 * nc1 + c1
                a, b = cstart[c], cstart[c + 1]
                if a == b:
                    continue
                k0 = a + np.searchsorted(hs[a:b], q_lo_h[q], side="right")
                for k in range(k0, b):
                    if hs[k] > q_hi_h[q]:
                        break
                    j = order[k]
                    d0 = abs(src_s[j, 0] - q_s[q, 0])
                    d1 = abs(src_s[j, 1] - q_s[q, 1])
                    if d0 < r_window and d1 < r_window:
                        if tent:
                            total += src_w[j] * (1.0 - d0 / r_window) * (1.0 - d1 / r_window)
                        else:
                            total += src_w[j]
        out[q] = total


# ----------------------------------------------------------------------------- friction

@njit(cache=True)
def friction_pairs(dest, kind, mat, is_granular_mat, start, nbr, pi, pj):
    """Fill (pi, pj) with the friction pairs of the grains ``dest``: grain-grain once (i < j) and
    grain-wall (wall-layer particles; dummies only count in the number density). Returns the count.

    ``pi``/``pj`` must hold ``start[-1]`` entries.
    """
    m = 0
    for q in range(dest.shape[0]):
        i = dest[q]
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            if kind[j] == WALL or (kind[j] == MATERIAL and is_granular_mat[mat[j]] and j > i):
                pi[m] = i
                pj[m] = j
                m += 1
    return m


@njit(cache=True, parallel=True)
def friction_budget(pi, pj, npairs, x, rho, kind, mat, acc_last, p_h, own_half, mu, wall_mu, k_bulk,
                    k_wall, g_hat, dt, normal, budget, wall_factor, period=None):
    """Per pair: unit normal e_ij and the impulse budget dt |F_f,ij| [kg/(m^2 s)] of Eq. 11.

    ``|F_f,ij| = mu_ij [ |rho_j a_n,j - rho_i a_n,i| + p_s,ij sin(theta_ij) ] / K`` with
    ``mu_ij = (mu_i + mu_j)/2`` (the wall's ``wall_mu`` of the grain against a wall), the first
    bracket only for a pair pressed together (``rho_j a_n,j - rho_i a_n,i < 0``), ``a`` the
    previous step's total acceleration (zero for a wall),
    ``p_s,ij = (p_h,i + p_h,j)/2 + (h_i + h_j)/2`` (Eq. 9; ``own_half`` h [N/m^3] is half of a
    grain's own weight where its material counts the overburden at the contact, else 0, so that
    Eq. 9 as written is the sum plus zero), ``sin(theta_ij) = |e_ij . g_hat|`` and ``K`` 1
    (``paper``) or the neighbour factor (``coulomb``). ``wall_factor``: per particle, a factor on
    ``wall_mu`` against that wall particle (a smooth wall: 0); empty: 1 everywhere. ``period``:
    per-axis period of a periodic scene, or None (``multiphase_mps.periodic``).
    """
    factors = wall_factor.shape[0] > 0
    dim = x.shape[1]
    for m in prange(npairs):
        i = pi[m]
        j = pj[m]
        r2 = distance2(x, i, j, period)
        r = np.sqrt(r2)
        sin_t = 0.0
        ani = 0.0
        anj = 0.0
        wall = kind[j] != MATERIAL
        for a in range(dim):
            d = separation(x, i, j, a, period)
            e = d / r
            normal[m, a] = e
            sin_t += e * g_hat[a]
            ani += acc_last[i, a] * e
            if not wall:
                anj += acc_last[j, a] * e
        sin_t = abs(sin_t)
        if wall:
            mu_ij = wall_mu[mat[i]] * (wall_factor[j] if factors else 1.0)
            press = -rho[i] * ani
            k = k_wall
        else:
            mu_ij = 0.5 * (mu[mat[i]] + mu[mat[j]])
            press = rho[j] * anj - rho[i] * ani
            k = k_bulk
        inertial = -press if press < 0.0 else 0.0
        p_s = 0.5 * (p_h[i] + p_h[j]) + 0.5 * (own_half[i] + own_half[j])
        budget[m] = dt * mu_ij * (inertial + p_s * sin_t) / k


KEY_SHIFT = 2 ** 31  # ids are below 2^31: key = low id * 2^31 + high id fits an int64


@njit(cache=True)
def pair_keys(pi, pj, npairs, ids, keys, sign):
    """A key per pair that survives re-sorting (from the stable ids), and the orientation sign:
    +1 where ``pi`` holds the lower id. Impulses are stored as felt by the lower-id particle."""
    for m in range(npairs):
        a = ids[pi[m]]
        b = ids[pj[m]]
        if a < b:
            keys[m] = a * KEY_SHIFT + b
            sign[m] = 1.0
        else:
            keys[m] = b * KEY_SHIFT + a
            sign[m] = -1.0


@njit(cache=True)
def warm_start(keys, order, sign, npairs, old_keys, old_lam, pi, pj, v, rho, kind, normal, budget,
               lam):
    """Start each surviving pair from last step's impulse (the standard warm start of contact
    dynamics): projected on the new tangent plane, clipped to the new budget, applied to ``v``.
    ``order`` sorts ``keys`` (unique), and ``old_keys`` are sorted: last step's pairs are found
    by one merge of the two sorted lists. Returns the number of pairs warm-started."""
    dim = v.shape[1]
    nold = old_keys.shape[0]
    # the old index of each pair, or -1 (a merge: both key lists ascending)
    src = np.full(npairs, -1, np.int64)
    k = 0
    for q in range(npairs):
        m = order[q]
        while k < nold and old_keys[k] < keys[m]:
            k += 1
        if k < nold and old_keys[k] == keys[m]:
            src[m] = k
    hits = 0
    for m in range(npairs):  # in pair order: v gets the impulses in the same order as before
        for a in range(dim):
            lam[m, a] = 0.0
        idx = src[m]
        if idx < 0:
            continue
        hits += 1
        dot = 0.0
        for a in range(dim):
            lam[m, a] = sign[m] * old_lam[idx, a]
            dot += lam[m, a] * normal[m, a]
        norm2 = 0.0
        for a in range(dim):
            lam[m, a] -= dot * normal[m, a]
            norm2 += lam[m, a] * lam[m, a]
        cap = budget[m]
        if norm2 > cap * cap:
            f = cap / np.sqrt(norm2)
            for a in range(dim):
                lam[m, a] *= f
        i = pi[m]
        j = pj[m]
        for a in range(dim):
            v[i, a] += lam[m, a] / rho[i]
            if kind[j] == MATERIAL:
                v[j, a] -= lam[m, a] / rho[j]
    return hits


#: a grain counts as changed in a sweep when an update moved its velocity by more than this
#: fraction of the sweeps' tolerance (:func:`friction_sweeps`). Measured from 0.03 to 0.3 on the
#: problems of its docstring: 0.03 did 71 to 77 % of the pair updates, 0.1 did 52 to 63 % with
#: the same largest error, 0.3 did 32 to 46 % with a mean error 1.5 to 1.8 times plain
#: Gauss-Seidel's
ACTIVE_FRACTION = 0.1


@njit(cache=True)
def friction_blocks(pi, pj, npairs, kind, dest, nblocks):
    """Order the pairs into ``nblocks`` blocks that share no grain, then the pairs between blocks.

    The grains ``dest`` are cut by particle index into ``nblocks`` ranges of equal grain count
    (the engine keeps particles in search-cell order, so a range is a strip of space and few
    pairs cross a cut). A pair belongs to block ``b`` when its grains are both in range ``b`` (a
    grain-wall pair: its grain); otherwise it is an interface pair. Pairs of two blocks touch
    disjoint grains and a wall's velocity is only read, so the blocks' updates commute: sweeping
    them at the same time is one Gauss-Seidel sweep in the order [block 0, ..., block B-1,
    interface], whatever the number of threads. Reorders ``pi``/``pj`` in place (stable within
    each group) and returns the group offsets ``bounds`` (``nblocks + 2`` entries; the interface
    is ``[bounds[nblocks], bounds[nblocks + 1])``).
    """
    n = kind.shape[0]
    grains = np.sort(dest)
    block = np.full(n, -1, np.int64)
    g = grains.shape[0]
    for q in range(g):
        block[grains[q]] = q * nblocks // g
    group = np.empty(npairs, np.int64)
    bounds = np.zeros(nblocks + 2, np.int64)
    for m in range(npairs):
        bi = block[pi[m]]
        bj = block[pj[m]] if kind[pj[m]] == MATERIAL else bi
        gm = bi if bi == bj else nblocks
        group[m] = gm
        bounds[gm + 1] += 1
    for b in range(nblocks + 1):
        bounds[b + 1] += bounds[b]
    fill = bounds[:-1].copy()
    qi = pi[:npairs].copy()
    qj = pj[:npairs].copy()
    for m in range(npairs):
        k = fill[group[m]]
        pi[k] = qi[m]
        pj[k] = qj[m]
        fill[group[m]] = k + 1
    return bounds


def friction_sweeps(pi, pj, npairs, v, rho, kind, normal, budget, lam, max_sweeps, tol, bounds=None):
    """Static friction by projected Gauss-Seidel on the pair impulses (in place on ``v``).

    Each pair's accumulated tangential impulse per unit volume ``lambda_ij`` is kept within its
    budget ``|lambda_ij| <= dt |F_f,ij|``; an update sets the pair's relative tangential velocity
    to zero if the budget allows, and otherwise reduces it by the whole budget: friction never
    reverses a pair's sliding, acts equally and oppositely on the pair (momentum exact), and since
    each update minimises the kinetic energy over that pair's admissible impulses the kinetic
    energy never rises. Sweeps alternate direction (symmetric Gauss-Seidel, no order bias) until
    the largest velocity change of a full sweep falls below ``tol`` [m/s]. ``lam`` holds the
    starting impulses (already applied to ``v``; zeros for a cold start) and returns the final
    ones. Returns the sweeps used.

    ``bounds`` (from :func:`friction_blocks`, which ordered the pairs): the blocks that share no
    grain are swept in parallel, then the interface pairs; a backward sweep runs the interface
    first, then the blocks backwards, so that it is the forward sweep reversed. Without
    ``bounds`` the pairs are one sequential block.

    Adaptive relaxation (Rüde 1993, *Mathematical and computational techniques for multilevel
    adaptive methods*, SIAM, ch. 4): a pair update depends only on the two velocities, so a pair
    whose grains kept their velocities since its last update would change by nothing. From the
    third sweep on, a sweep visits only the pairs with a grain whose velocity an update changed
    by more than :data:`ACTIVE_FRACTION` ``tol`` in this or the previous sweep. A sweep that
    skipped pairs never ends the iteration: when it meets ``tol``, a full sweep follows, and only
    a full sweep that meets ``tol`` stops, which is plain Gauss-Seidel's test. Measured on two
    friction problems of the default cargo dump (19k pairs, 0.6 and 0.7 s into the dump, where
    100 sweeps do not meet ``tol``): 100 sweeps took 49 and 43 ms against 64 and 61 ms before
    (best of 5), with 63 and 52 % of the pair updates; the largest velocity error against the
    converged solution stays 9.5 and 13.0 ``tol`` (mean 0.66 and 0.45 ``tol`` against 0.59 and
    0.37). The whole dump to 1.5 s spent 170 s in the sweeps against 256 s.
    """
    if bounds is None:
        bounds = np.array([0, npairs, npairs], np.int64)
    return _friction_sweeps(pi, pj, npairs, v, rho, kind, normal, budget, lam, max_sweeps, tol,
                            bounds)


@njit(cache=True)
def _sweep_pairs(lo, hi, backward, it, full, pi, pj, inv_i, inv_j, v, normal, budget, lam,
                 changed, active2, dim):
    """One pass of :func:`friction_sweeps` over the pairs ``[lo, hi)``; returns the largest
    squared velocity change. ``dim`` is a literal constant at the call (:func:`_sweep_group`):
    the loops over it unroll."""
    ut = np.empty(dim)
    worst = 0.0
    since = it - 1
    for q in range(hi - lo):
        m = hi - 1 - q if backward else lo + q
        i = pi[m]
        j = pj[m]
        a_i = inv_i[m]
        a_j = inv_j[m]
        if not full and changed[i] < since and (a_j == 0.0 or changed[j] < since):
            continue
        un = 0.0
        for a in range(dim):
            ut[a] = v[i, a] - v[j, a] * (a_j > 0.0)
            un += ut[a] * normal[m, a]
        # candidate accumulated impulse: the old one plus what cancels the tangential sliding
        meff = 1.0 / (a_i + a_j)
        norm2 = 0.0
        for a in range(dim):
            ut[a] = lam[m, a] - (ut[a] - un * normal[m, a]) * meff
            norm2 += ut[a] * ut[a]
        cap = budget[m]
        scale = 1.0
        if norm2 > cap * cap:
            scale = cap / np.sqrt(norm2)
        dl2 = 0.0
        for a in range(dim):
            dl = ut[a] * scale - lam[m, a]
            lam[m, a] += dl
            v[i, a] += dl * a_i
            if a_j > 0.0:  # a wall's velocity is only read: blocks may share a wall particle
                v[j, a] -= dl * a_j
            dl2 += dl * dl
        change = dl2 * a_i * a_i
        if change > active2:
            changed[i] = it
        if dl2 * a_j * a_j > active2:
            changed[j] = it
        if change > worst:
            worst = change
    return worst


@njit(cache=True)
def _sweep_group(lo, hi, backward, it, full, pi, pj, inv_i, inv_j, v, normal, budget, lam, changed,
                 active2, dim):
    """:func:`_sweep_pairs` with the dimension as a literal constant, so that its loops over the
    dimension unroll: the same sweeps, bit for bit, ran 1.2 to 1.4 times faster than with ``dim``
    a variable (19k random pairs, 100 sweeps, 2D); on a problem of the default cargo dump at
    0.6 s (19k pairs, 100 sweeps) 38 against 136 ms (best of 5, one thread)."""
    if dim == 2:
        return _sweep_pairs(lo, hi, backward, it, full, pi, pj, inv_i, inv_j, v, normal, budget,
                            lam, changed, active2, 2)
    return _sweep_pairs(lo, hi, backward, it, full, pi, pj, inv_i, inv_j, v, normal, budget, lam,
                        changed, active2, 3)


@njit(cache=True, parallel=True)
def _friction_sweeps(pi, pj, npairs, v, rho, kind, normal, budget, lam, max_sweeps, tol, bounds):
    """:func:`friction_sweeps`: the sweeps over the groups of ``bounds``."""
    dim = v.shape[1]
    inv_i = np.empty(npairs)
    inv_j = np.empty(npairs)
    for m in range(npairs):
        inv_i[m] = 1.0 / rho[pi[m]]
        inv_j[m] = 0.0 if kind[pj[m]] != MATERIAL else 1.0 / rho[pj[m]]
    tol2 = tol * tol
    active2 = (ACTIVE_FRACTION * tol) ** 2
    nblocks = bounds.shape[0] - 2
    lo_i, hi_i = bounds[nblocks], bounds[nblocks + 1]
    worst_of = np.zeros(nblocks)
    # the last sweep in which an update changed each particle's velocity by more than
    # ACTIVE_FRACTION tol (0: every particle counts as changed in the first two sweeps)
    changed = np.zeros(v.shape[0], dtype=np.int64)
    full = True
    for it in range(max_sweeps):
        backward = it % 2 == 1
        interface = 0.0
        if backward:  # the forward order reversed: the interface first
            interface = _sweep_group(lo_i, hi_i, True, it, full, pi, pj, inv_i, inv_j, v, normal,
                                     budget, lam, changed, active2, dim)
        for b in prange(nblocks):
            worst_of[b] = _sweep_group(bounds[b], bounds[b + 1], backward, it, full, pi, pj, inv_i,
                                       inv_j, v, normal, budget, lam, changed, active2, dim)
        if not backward:
            interface = _sweep_group(lo_i, hi_i, False, it, full, pi, pj, inv_i, inv_j, v, normal,
                                     budget, lam, changed, active2, dim)
        worst = max(interface, worst_of.max())
        if worst < tol2:
            if full:
                return it + 1
            full = True  # confirm with a sweep over every pair
        else:
            full = False
    return max_sweeps
