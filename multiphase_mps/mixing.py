"""Analysis of mixtures: segregation index, laminae along a pile's flank, fluid layers.

Functions take plain arrays (positions in metres, x horizontal, the last axis up; ``population``
an integer label per point) so that a user can call them on any frame as well as on a live run.
All of them are vectorised NumPy / SciPy over the points (loops only over bins or transects).

Definitions (written to ``summary.json`` by the lamination and layering scenarios):

- **segregation index** ``S``: each point's share of same-population points among its neighbours
  within ``radius``, averaged, and set against a random mixture of the same composition,
  ``S = (mean share - sum_k c_k^2) / (1 - sum_k c_k^2)``: 0 for a random mixture, 1 when every
  neighbourhood holds one population (the "degree of segregation" of Lacey-type indices);
- **lamina**: along a transect normal to the pile's fitted flank, the points within ``half_width``
  of it are binned by depth (bins of ``l0``); a bin is *dominated* by a population that holds at
  least ``dominance`` of its points; a lamina is a run of at least ``min_bins`` consecutive bins
  dominated by one population (a mixed bin breaks a run), so that a random mixture counts few;
- **layer interface** between a heavier and a lighter fluid: in each x bin the height that best
  separates them (fewest heavier points above plus lighter points below); a line fit over the bins
  gives its tilt (degrees from horizontal) and roughness (RMS residual).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree


def segregation_index(x: np.ndarray, population: np.ndarray, radius: float) -> float:
    """S of the points ``x`` with labels ``population`` (module docstring); NaN if < 2 points."""
    x = np.asarray(x, float)
    pop = np.asarray(population)
    if len(x) < 2:
        return float("nan")
    pairs = cKDTree(x).query_pairs(radius, output_type="ndarray")
    if len(pairs) == 0:
        return float("nan")
    same = (pop[pairs[:, 0]] == pop[pairs[:, 1]]).astype(float)
    n = len(x)
    count = np.bincount(pairs[:, 0], minlength=n) + np.bincount(pairs[:, 1], minlength=n)
    alike = np.bincount(pairs[:, 0], same, minlength=n) + np.bincount(pairs[:, 1], same, minlength=n)
    has = count > 0
    share = float(np.mean(alike[has] / count[has]))
    _labels, k = np.unique(pop, return_counts=True)
    random = float(np.sum((k / k.sum()) ** 2))
    if random >= 1.0:
        return float("nan")  # one population only: segregation is undefined
    return (share - random) / (1.0 - random)


def laminae_along_transect(x, population, origin, inward, l0: float, depth: float,
                           half_width: float, dominance: float = 0.6, min_bins: int = 2) -> dict:
    """Laminae met going from ``origin`` along the unit vector ``inward`` (module docstring)."""
    x = np.asarray(x, float)
    d = x - np.asarray(origin, float)
    inward = np.asarray(inward, float)
    along = d @ inward
    across = np.linalg.norm(d - np.outer(along, inward), axis=1)
    sel = (across <= half_width) & (along >= 0) & (along < depth)
    pop = np.asarray(population)[sel]
    labels = np.unique(population)
    nb = max(int(math.ceil(depth / l0)), 1)
    b = np.minimum((along[sel] / l0).astype(np.int64), nb - 1)
    counts = np.zeros((nb, len(labels)))
    np.add.at(counts, (b, np.searchsorted(labels, pop)), 1.0)
    total = counts.sum(axis=1)
    top = counts.argmax(axis=1)
    dominated = (total > 0) & (counts.max(axis=1) >= dominance * np.maximum(total, 1))
    dom = np.where(dominated, labels[top], -1)
    # runs of equal dominant labels (mixed or empty bins, -1, break them)
    change = np.flatnonzero(np.diff(dom) != 0) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, nb]
    runs = [(int(dom[s]), int(e - s)) for s, e in zip(starts, ends) if dom[s] >= 0 and e - s >= min_bins]
    return {"laminae": len(runs), "sequence": [lab for lab, _ in runs],
            "thickness_bins": [n for _, n in runs], "points": int(sel.sum()), "bins": nb}


def flank_laminae(x, population, fit, x_band, l0: float, depth: float, transects: int = 3,
                  half_width_l0: float = 3.0, **kw) -> dict:
    """Laminae along ``transects`` normals to one flank, the line ``z = slope x + intercept``.

    ``fit`` is ``(slope, intercept)`` (as :func:`multiphase_mps.pile.repose` returns it) and
    ``x_band`` the x-range of the fitted part; the transects start on the line at evenly spaced
    points inside it and go into the pile.
    """
    slope, intercept = fit
    norm = math.hypot(1.0, slope)
    inward = np.array([slope, -1.0]) / norm  # normal to the flank, pointing down into the pile
    lo, hi = x_band
    xs = lo + (np.arange(transects) + 0.5) / transects * (hi - lo)
    xx = np.asarray(x, float)
    if xx.shape[1] == 3:  # project onto the x-z plane
        xx = xx[:, [0, 2]]
    out = [laminae_along_transect(xx, population, np.array([x0, slope * x0 + intercept]), inward,
                                  l0, depth, half_width_l0 * l0, **kw) for x0 in xs]
    counts = [t["laminae"] for t in out]
    return {"transects": out, "laminae_mean": float(np.mean(counts)) if counts else 0.0,
            "laminae_max": int(max(counts)) if counts else 0}


def interface(x, heavier: np.ndarray, lighter: np.ndarray, l0: float, bin_width_l0: float = 2.0,
              min_points: int = 2) -> dict:
    """The interface between two fluids (masks ``heavier``, ``lighter`` over ``x``): tilt, roughness."""
    x = np.asarray(x, float)
    w = bin_width_l0 * l0
    both = heavier | lighter
    if not heavier.any() or not lighter.any():
        return {"bins": 0, "tilt_deg": None, "roughness": None, "level": None}
    lo = x[both, 0].min()
    b = ((x[:, 0] - lo) / w).astype(np.int64)
    xc, zc = [], []
    for k in np.unique(b[both]):
        zh = np.sort(x[heavier & (b == k), -1])
        zl = np.sort(x[lighter & (b == k), -1])
        if len(zh) < min_points or len(zl) < min_points:
            continue
        cand = np.unique(np.r_[zh, zl])
        # errors at threshold c: heavier points above c plus lighter points below c
        err = (len(zh) - np.searchsorted(zh, cand, side="right")) + np.searchsorted(zl, cand, side="left")
        best = np.flatnonzero(err == err.min())
        zc.append(float(np.mean(cand[best])))
        xc.append(lo + (k + 0.5) * w)
    if len(xc) < 3:
        return {"bins": len(xc), "tilt_deg": None, "roughness": None,
                "level": float(np.mean(zc)) if zc else None}
    slope, icpt = np.polyfit(xc, zc, 1)
    resid = np.asarray(zc) - (slope * np.asarray(xc) + icpt)
    return {"bins": len(xc), "tilt_deg": float(math.degrees(math.atan(abs(slope)))),
            "roughness": float(np.sqrt(np.mean(resid ** 2))), "level": float(np.mean(zc)),
            "profile_x": xc, "profile_z": zc}


def layering_disorder(x: np.ndarray, rank: np.ndarray, l0: float, bin_width_l0: float = 2.0) -> float:
    """Share of points not where perfect layering by density would put them (0: fully layered).

    ``rank`` is 0 for the heaviest population, 1 for the next and so on. In each x bin the points
    are sorted by height; perfect layering gives the lowest ``c_0`` of them (the bin's count of
    rank 0) rank 0, the next ``c_1`` rank 1, etc. The result is the share of points whose rank
    differs from that ideal one (a random mixture of three equal populations gives about 2/3).
    """
    x = np.asarray(x, float)
    rank = np.asarray(rank, np.int64)
    if len(x) == 0:
        return float("nan")
    w = bin_width_l0 * l0
    b = ((x[:, 0] - x[:, 0].min()) / w).astype(np.int64)
    order = np.lexsort((x[:, -1], b))
    b_s, r_s = b[order], rank[order]
    nb, nr = int(b.max()) + 1, int(rank.max()) + 1
    start = np.searchsorted(b_s, np.arange(nb))
    pos = np.arange(len(b_s)) - start[b_s]           # height rank of each point within its bin
    counts = np.zeros((nb, nr), np.int64)
    np.add.at(counts, (b_s, r_s), 1)
    bounds = np.cumsum(counts, axis=1)               # upper end of each rank's slot in the bin
    ideal = np.sum(pos[:, None] >= bounds[b_s], axis=1)
    return float(np.mean(ideal != r_s))
