"""The bulk's volume per particle, measured geometrically: shared by the engine's own watch
(:class:`BulkVolumeWatch`, on the written frames of a run's second half) and the frame auditor
(:mod:`multiphase_mps.audit`).

The PPE holds the number density n at n0 (method.md section 2, step 4), but n depends on the
arrangement as well as on the volume: at unchanged volume a hexagonal packing reads
n / n0 - 1 = -1.3 % against the square lattice that defines n0. A sheared or chained packing of
grains therefore reaches n = n0 only when compressed, by 1 to 2 % in the stability map's cargo
dumps (docs/stability.md). The engine's own measure, n, cannot see that; the volume per particle
of the interior, each particle's share of the Delaunay triangulation (:func:`dual_volume`), can,
whatever the arrangement. The bound is method.md section 5's: the interior's volume drifts by
less than 1 %.

The interior is the material farther than 3 l0 from any surface particle (:func:`interior`); one
frame's estimate scatters by about ``0.22 N^-3/4`` over N interior particles in 2D and
``0.30 N^-2/3`` in 3D (:func:`frame_volume_scatter`), so the drift is judged on the mean of the
frames of the run's second half (:func:`volume_drift`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .periodic import image_copies, wrap


def number_density(x: np.ndarray, others: np.ndarray, re: float,
                   with_count: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """n_i = sum_j (1 - r_ij^2 / re^2)^3 over every particle j (material and wall) within re of
    material particle i (the paper's weight, Eq. 4), from positions alone; with ``with_count``
    also the number of those neighbours."""
    from scipy.spatial import cKDTree

    pts = np.concatenate([x, others])
    pairs = cKDTree(pts).query_pairs(re, output_type="ndarray")
    r2 = np.sum((pts[pairs[:, 0]] - pts[pairs[:, 1]]) ** 2, axis=1)
    w = (1.0 - r2 / re ** 2) ** 3
    n = np.bincount(pairs[:, 0], w, len(pts)) + np.bincount(pairs[:, 1], w, len(pts))
    if not with_count:
        return n[: len(x)]
    count = np.bincount(pairs[:, 0], minlength=len(pts)) + np.bincount(pairs[:, 1], minlength=len(pts))
    return n[: len(x)], count[: len(x)]


def dual_volume(points: np.ndarray, rows: np.ndarray | None = None):
    """Each point's share [m^dim] of the Delaunay triangulation of ``points`` (rows: 2D or 3D):
    every simplex's volume split equally among its dim + 1 vertices. With ``rows`` (indices into
    ``points``), also the largest circumradius [m] of the simplices that have a vertex among
    them: ``(share, radius)``.

    The shares sum to the triangulated volume, so the mean share over a bulk (points whose
    simplices all lie inside the material) is its volume per particle whatever the arrangement:
    l0^dim on a square lattice, on a hexagonal packing of the same density and on a jittered
    lattice alike. A 3D lattice's cospherical points are cut into simplices that give its points
    unequal shares; they average out over a bulk (within 0.1 % over 3,375 points, up to 3 % off over
    125; ``tests/engine/test_audit.py``)."""
    from math import factorial

    from scipy.spatial import Delaunay

    dim = points.shape[1]
    share = np.zeros(len(points))
    if len(points) < dim + 2:
        return share if rows is None else (share, 0.0)
    simplices = Delaunay(points).simplices
    vertices = points[simplices]
    edges = vertices[:, 1:] - vertices[:, :1]
    vol = np.abs(np.linalg.det(edges)) / factorial(dim)
    share = np.bincount(simplices.ravel(), np.repeat(vol / (dim + 1), dim + 1), len(points))
    if rows is None:
        return share
    mark = np.zeros(len(points), bool)
    mark[rows] = True
    touch = mark[simplices].any(axis=1) & (vol > 0.0)
    if not touch.any():
        return share, 0.0
    # the circumcentre c of a simplex: 2 (P_k - P_0) . c = |P_k|^2 - |P_0|^2, k = 1 .. dim
    v = vertices[touch]
    rhs = np.sum(v[:, 1:] ** 2, axis=2) - np.sum(v[:, :1] ** 2, axis=2)
    try:
        centre = np.linalg.solve(2.0 * edges[touch], rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:  # a simplex flat to round-off: unbounded, as far as anyone knows
        return share, float("inf")
    return share, float(np.sqrt(np.max(np.sum((centre - v[:, 0]) ** 2, axis=1))))


#: frames the volume drift needs at least to be judged
DRIFT_MIN_FRAMES = 3


def frame_volume_scatter(count: float, dim: int = 2) -> float:
    """Scatter (standard deviation) of one frame's interior volume estimate over ``count``
    particles of a disordered bulk, the upper end of what was measured on lattices jittered by
    0.1 and 0.2 l0 (regions of the lattice at exactly l0^dim per particle;
    ``tests/engine/test_audit.py``). A region's shares sum to its volume, so only its rim
    scatters, about ``count^((dim-1)/dim)`` particles: the scatter goes as
    ``count^-((dim+1)/(2 dim))``.

    - 2D: ``0.22 count^-3/4`` (measured 0.16 and 0.22 count^-3/4: 0.52 and 0.69 % at 100);
    - 3D: ``0.30 count^-2/3`` (measured 0.21 and 0.25 to 0.29 count^-2/3 from 100 to 3,000
      particles: 0.95 and 1.28 % at 100, 0.20 and 0.28 % at 1,000; session 25). A 3D interior of
      a few hundred particles scatters by about 0.4 %, twice what the 2D law gives."""
    n = max(float(count), 1.0)
    return 0.30 * n ** (-2.0 / 3.0) if dim == 3 else 0.22 * n ** -0.75


def volume_drift(times, volumes, counts, tol: float, dim: int = 2) -> tuple[float, float, int, bool]:
    """(mean, standard error, frames, judged) of the measured ``volumes`` (NaN: no bulk; over
    ``counts`` interior particles) at ``times`` in the second half of the run
    (``t >= t_last / 2``). The standard error is the larger of the frames' own scatter and
    :func:`frame_volume_scatter`, over the square root of the frames (a few frames can agree
    by chance). Judged when at least :data:`DRIFT_MIN_FRAMES` frames were measured and the
    standard error is at most ``tol / 3`` (the module docstring says why one frame is not
    enough)."""
    t = np.asarray(times, float)
    v = np.asarray(volumes, float)
    c = np.asarray(counts, float)
    keep = (t >= 0.5 * t[-1]) & np.isfinite(v) if len(t) else np.zeros(0, bool)
    v, c = v[keep], c[keep]
    k = len(v)
    if k == 0:
        return float("nan"), float("nan"), 0, False
    mean = float(np.mean(v))
    own = float(np.std(v, ddof=1)) if k > 1 else 0.0
    se = max(own, frame_volume_scatter(float(np.mean(c)), dim)) / np.sqrt(k)
    return mean, se, k, bool(k >= DRIFT_MIN_FRAMES and se <= tol / 3.0)


def interior_volume(x: np.ndarray, walls: np.ndarray, inner: np.ndarray, l0: float) -> float:
    """Mean volume per particle of the material particles ``inner`` over l0^dim, less 1
    (:func:`dual_volume` of the material ``x`` and the wall particles ``walls`` together)."""
    share = dual_volume(np.concatenate([x, walls]))[: len(x)]
    return float(np.mean(share[inner]) / l0 ** x.shape[1] - 1.0)


def interior(x: np.ndarray, n: np.ndarray, n0: float, reach: float, beta: float = 0.97,
             count: np.ndarray | None = None, count0: float | None = None,
             count_ratio: float = 0.85) -> np.ndarray:
    """Particles farther than ``reach`` from any surface particle: n < beta n0 and, where the
    neighbour counts are given, fewer than ``count_ratio count0`` neighbours too (the two
    criteria of method.md section 2). The count keeps a disordered bulk a bulk: in a lattice
    jittered by 0.1 to 0.2 l0 many inner particles have n below 0.97 n0 (the weight is steep at
    close range) but a full neighbourhood; by n alone the cargo dump's jittered pile (0.2 l0,
    1.5 s) had no interior at all and its volume went unjudged, with both criteria 83 % of it is
    interior, at n/n0 - 1 = -0.17 %."""
    from scipy.spatial import cKDTree

    surface = n < beta * n0
    if count is not None and count0 is not None:
        surface &= count < count_ratio * count0
    if not surface.any():
        return np.ones(len(x), bool)
    d, _ = cKDTree(x[surface]).query(x, k=1, distance_upper_bound=reach)
    return ~np.isfinite(d)


#: the interior must hold this share of the material for a frame's volume to be measured: a flow
#: in motion has no bulk to speak of (a splash or a thin sheet counts as surface)
BULK_SHARE = 0.1
#: the interior: farther than this many l0 from any surface particle
INTERIOR_REACH = 3.0
#: wall particles within this many l0 of a material particle are triangulated with it
NEAR_WALLS = 3.0


@dataclass
class FrameVolume:
    """One frame's bulk: ``volume`` (interior volume per particle / l0^dim - 1, NaN without a
    bulk), ``n_ratio`` (interior mean n / n0 - 1, NaN without a bulk), ``count`` (interior
    particles) and ``by_share`` (indices into the material rows of the interior particles, by
    their Delaunay share, smallest first; empty without a bulk)."""

    volume: float
    n_ratio: float
    count: int
    by_share: np.ndarray


def frame_volume(x: np.ndarray, walls: np.ndarray, re: float, n0: float, count0: float | None,
                 l0: float, period: np.ndarray | None = None,
                 origin: np.ndarray | None = None) -> FrameVolume:
    """The bulk of one frame: material positions ``x`` and wall (and dummy) positions ``walls``,
    both (N, dim) [m]; the lattice's ``re``, ``n0`` and interior neighbour count ``count0``.

    ``period``, ``origin``: a periodic scene's per-axis period and domain corner
    (:mod:`multiphase_mps.periodic`). The positions are then wrapped into the domain and the
    particles within a margin of a seam copied across it, so that a particle beside the seam has
    its whole neighbourhood and Delaunay cell; the margin, ``(INTERIOR_REACH + 1) l0 + re``,
    keeps the copies at its outer edge (whose own neighbourhoods are cut) farther than
    ``INTERIOR_REACH l0`` from every particle measured. Only the particles themselves (not
    their copies) are measured."""
    measured = len(x)
    if period is not None:
        margin = (INTERIOR_REACH + 1.0) * l0 + re
        x, _ = image_copies(wrap(x, origin, period)[0], origin, period, margin)
        walls, _ = image_copies(wrap(walls, origin, period)[0], origin, period, margin)
    near = walls
    if len(walls) and len(x):
        # wall and dummy particles farther than NEAR_WALLS l0 from every material particle take
        # no part in n (re = 2.1 l0) and, unless an interior simplex is wider than checked
        # below, none in the interior's shares: out of the triangulation (half its cost in 3D,
        # where the dummies are most of the points)
        from scipy.spatial import cKDTree

        d, _ = cKDTree(x).query(walls, distance_upper_bound=NEAR_WALLS * l0)
        near = walls[np.isfinite(d)]
    n, count = number_density(x, near, re, with_count=True)
    inner = interior(x, n, n0, INTERIOR_REACH * l0, count=count, count0=count0)
    inner[measured:] = False  # the periodic copies are not measured
    k = int(inner.sum())
    if k == 0 or k < BULK_SHARE * measured:
        return FrameVolume(float("nan"), float("nan"), k, np.zeros(0, np.int64))
    rows = np.flatnonzero(inner)
    share, radius = dual_volume(np.concatenate([x, near]), rows)
    # a left-out particle lies farther than NEAR_WALLS l0 from every interior particle, so it can
    # fall inside the circumsphere of an interior simplex only if that sphere's diameter is
    # larger: then triangulate everything, as before
    if len(near) < len(walls) and 2.0 * radius >= NEAR_WALLS * l0:
        share = dual_volume(np.concatenate([x, walls]))
    share = share[: len(x)]
    order = rows[np.argsort(share[rows], kind="stable")]
    return FrameVolume(float(np.mean(share[inner]) / l0 ** x.shape[1] - 1.0),
                       float(np.mean(n[inner]) / n0 - 1.0), k, order)


#: the bound of method.md section 5 on the interior's volume drift
VOLUME_TOL = 0.01


def drift_beyond(drift: float, se: float, judged: bool, tol: float = VOLUME_TOL) -> bool:
    """Whether a drift (:func:`volume_drift`) is past ``tol``: where it is judged, its mean;
    where it is not (too few frames, too small an interior), only when clearly past it, by
    three standard errors."""
    if judged:
        return abs(drift) > tol
    return bool(np.isfinite(drift) and abs(drift) > tol + 3.0 * se)


class BulkVolumeWatch:
    """The engine's own watch on the bulk's volume, sampled at the written frames of the run's
    second half (from ``end_time / 2`` on: the frames :func:`volume_drift` judges; a frame's
    Delaunay triangulation is most of the watch's cost, about 35 ms at 6,000 points).

    Number-density incompressibility cannot see a packing compacted at n = n0 (module
    docstring), and stopping the run for it would stop a settled pile that is merely 1 % denser
    than its lattice; so the watch does not stop a run. It keeps the frames' interior volume in
    the run's progress (:data:`SERIES`, which checkpoints carry across a resume), and at the end
    reports the drift in ``summary.json`` → ``bulk_volume`` with, past the bound, a warning in
    ``summary.json`` → ``warnings`` (check ``volume``: the drift, the bound, the interior particles
    packed tightest) and in the run's log. The frame auditor judges the same measure from the written
    frames alone."""

    #: the progress series (time, value) the watch keeps
    SERIES = ("_bulk_volume", "_bulk_count")
    #: particles a warning names
    NAMED = 10

    def __init__(self, lattice, end_time: float, tol: float = VOLUME_TOL, period=None, origin=None):
        self.lattice = lattice
        self.end_time = end_time
        self.tol = tol
        #: a periodic scene's per-axis period and domain corner (:func:`frame_volume`)
        self.period = period
        self.origin = origin

    def due(self, time: float) -> bool:
        """Whether a frame at ``time`` [s] is measured: it lies in the run's second half (a
        run that stops early has measured only the frames of the planned second half)."""
        return time >= 0.5 * self.end_time * (1.0 - 1e-9)

    def measure(self, arrays: dict) -> FrameVolume:
        """The bulk of the state ``arrays`` (``x``, ``kind``: material rows are kind 0)."""
        from .operators import MATERIAL

        mat = arrays["kind"] == MATERIAL
        lat = self.lattice
        return frame_volume(arrays["x"][mat], arrays["x"][~mat], lat.re, lat.n0,
                            lat.neighbor_count0, lat.l0, self.period, self.origin)

    def sample(self, series: dict, time: float, arrays: dict) -> None:
        """Measure the state ``arrays`` at ``time`` [s] into the progress ``series``. A frame the
        triangulation cannot take (degenerate or non-finite points: qhull's error or the
        tree's ValueError) is recorded as one without a bulk, never an error of the run."""
        from scipy.spatial import QhullError

        try:
            fv = self.measure(arrays)
        except (ValueError, QhullError):
            fv = FrameVolume(float("nan"), float("nan"), 0, np.zeros(0, np.int64))
        for name, value in zip(self.SERIES, (fv.volume, float(fv.count))):
            t, v = series.setdefault(name, ([], []))
            t.append(float(time))
            v.append(value)

    def report(self, series: dict, arrays: dict, ids: np.ndarray) -> tuple[dict, dict | None]:
        """(``bulk_volume`` for the summary, the warning or None) from the ``series`` sampled;
        ``arrays`` and ``ids`` (the material rows' particle ids) name the tightest particles."""
        times, volumes = series.get(self.SERIES[0], ([], []))
        counts = series.get(self.SERIES[1], ([], []))[1]
        if not times:
            return {"frames": 0}, None
        drift, se, k, judged = volume_drift(times, volumes, counts, self.tol, self.lattice.dim)
        finite = np.isfinite(np.asarray(volumes, float))
        out = {"drift": drift, "drift_se": se, "frames_judged": k, "judged": judged,
               "frames": len(times), "last": float(volumes[-1]), "bound": self.tol,
               "max_abs": float(np.max(np.abs(np.asarray(volumes)[finite]))) if finite.any()
               else float("nan"),
               "measure": "interior volume per particle / l0^dim - 1 (Delaunay shares), mean "
                          "over the frames of the second half"}
        if not drift_beyond(drift, se, judged, self.tol):
            return out, None
        fv = self.measure(arrays)
        if drift < 0:
            named = fv.by_share[:self.NAMED]
            why = ("the PPE holds n = n0, which a sheared or chained packing reaches only "
                   "compressed (docs/stability.md); the ids are the interior particles packed "
                   "tightest in the last frame")
        else:
            named = fv.by_share[::-1][:self.NAMED]
            why = ("the interior holds less material than its lattice did; the ids are the "
                   "interior particles packed loosest in the last frame")
        warning = {"check": "volume", "time": float(times[-1]),
                   "particle_ids": [int(i) for i in ids[named]],
                   "limit": f"|interior volume per particle / l0^dim - 1| <= {self.tol:g} "
                            "(method.md section 5)",
                   "detail": f"the bulk is {'compacted' if drift < 0 else 'dilated'}: interior "
                             f"volume per particle / l0^dim - 1 = {drift:+.4f} +- {se:.4f} over "
                             f"{k} frames of the second half, at n / n0 - 1 = {fv.n_ratio:+.4f} "
                             f"in the last; {why}"}
        return out, warning
