"""Particle lattices, tanks and plates (wall particles plus dummy layers) in 2D and 3D.

Coordinates: the last axis is vertical (z up); in 2D the axes are (x, z). A material block fills a
box with particles at the centres of cells of side ``l0`` (so the box's faces are the analytic
boundaries). Walls are one layer of PPE wall particles against the material and two layers of
dummy particles behind it (``re = 2.1 l0`` reaches two layers; method.md section 2 "Walls"), at
distances ``(k - 1/2) l0`` behind the analytic face.
"""
from __future__ import annotations

import itertools

import numpy as np

from .errors import InputError
from .operators import DUMMY, WALL

WALL_LAYERS = 3  # one PPE wall layer + two dummy layers
#: the most particles one lattice may hold: about 3 GB of particle arrays and neighbour lists
MAX_PARTICLES = 10_000_000


def check_particle_budget(counts, l0: float) -> None:
    """Refuse a lattice of more than :data:`MAX_PARTICLES` points before allocating it."""
    total = float(np.prod([float(c) for c in counts]))
    if total > MAX_PARTICLES:
        raise InputError("l0", f"got {l0:g} m, which would make {total:.3g} particles in one "
                               f"lattice: allowed up to {MAX_PARTICLES:.0e} (choose a larger l0)")


def _axis_cells(lo: float, hi: float, l0: float) -> np.ndarray:
    """Cell centres filling [lo, hi] with a spacing as close to l0 as fits a whole number."""
    n = max(int(round((hi - lo) / l0)), 1)
    h = (hi - lo) / n
    return lo + (np.arange(n) + 0.5) * h


def block(lo, hi, l0: float) -> np.ndarray:
    """Particles at cell centres of spacing exactly ``l0`` filling the box [lo, hi).

    The count along each axis is the whole number of ``l0`` that fits (the block is never larger
    than asked).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    counts = [max(int(np.floor((b - a) / l0 + 1e-6)), 0) for a, b in zip(lo, hi)]
    check_particle_budget(counts, l0)
    axes = [a + (np.arange(n) + 0.5) * l0 for a, n in zip(lo, counts)]
    if any(len(a) == 0 for a in axes):
        return np.zeros((0, len(lo)))
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def periodic_floor(lengths, l0: float, layers: int = WALL_LAYERS):
    """The floor of a scene periodic along every horizontal axis: ``layers`` rows of whole
    lattice spacings under z = 0 spanning ``[0, lengths)`` (one period along each horizontal
    axis, so that it tiles across the seams), the top row WALL and the others DUMMY.

    Returns ``(x, kind, solids)``: positions, kinds and the floor's solid box."""
    dim = len(lengths) + 1
    lo = np.zeros(dim)
    lo[-1] = -layers * l0
    hi = np.zeros(dim)
    hi[:-1] = lengths
    x = block(lo, hi, l0)
    kind = np.where(x[:, -1] > -l0, WALL, DUMMY).astype(np.int8)
    # the solid box reaches ``layers`` l0 past the seams: they are not faces of the floor, and a
    # box face there would let a particle sunk into the floor beside a seam pass the wall checks
    # (which measure the depth to the nearest face); wrapped positions never reach that far
    solid_lo, solid_hi = lo.copy(), hi.copy()
    solid_lo[:-1] -= layers * l0
    solid_hi[:-1] += layers * l0
    return x, kind, [(solid_lo, solid_hi)]


def open_tank(lo, hi, l0: float, layers: int = WALL_LAYERS):
    """Walls around the box [lo, hi] on every face but the top (no lid).

    Returns (x, kind): the layer touching the inside is WALL, the others DUMMY.
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    dim = lo.shape[0]
    coords, layer_of = [], []
    for ax in range(dim):
        inner = _axis_cells(lo[ax], hi[ax], l0)
        below = lo[ax] - (np.arange(1, layers + 1) - 0.5) * l0
        parts = [below[::-1], inner]
        lays = [np.arange(layers, 0, -1), np.zeros(inner.size, int)]
        if ax < dim - 1:  # the top (last axis) stays open
            above = hi[ax] + (np.arange(1, layers + 1) - 0.5) * l0
            parts.append(above)
            lays.append(np.arange(1, layers + 1))
        coords.append(np.concatenate(parts))
        layer_of.append(np.concatenate(lays))
    check_particle_budget([len(c) for c in coords], l0)
    pts, lay = [], []
    for idx in itertools.product(*[range(len(c)) for c in coords]):
        layer = max(layer_of[ax][k] for ax, k in enumerate(idx))
        if layer == 0:
            continue
        pts.append([coords[ax][k] for ax, k in enumerate(idx)])
        lay.append(layer)
    x = np.array(pts, dtype=float)
    kind = np.where(np.array(lay) == 1, WALL, DUMMY).astype(np.int8)
    return x, kind


def tank_solids(lo, hi, l0: float, layers: int = WALL_LAYERS):
    """Analytic solid regions (boxes) of an open tank's floor and side walls."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    dim = lo.shape[0]
    t = layers * l0
    boxes = []
    outer_lo = lo - t
    outer_hi = hi + t
    outer_hi[-1] = hi[-1]
    floor_hi = outer_hi.copy()
    floor_hi[-1] = lo[-1]
    boxes.append((outer_lo.copy(), floor_hi))
    for ax in range(dim - 1):
        a_lo, a_hi = outer_lo.copy(), outer_hi.copy()
        a_hi[ax] = lo[ax]
        boxes.append((a_lo, a_hi))
        b_lo, b_hi = outer_lo.copy(), outer_hi.copy()
        b_lo[ax] = hi[ax]
        boxes.append((b_lo, b_hi))
    return boxes


def plate(axis: int, position: float, direction: int, lo, hi, l0: float, layers: int = WALL_LAYERS):
    """A flat wall whose face is the plane ``x[axis] = position``, material on the side opposite
    to ``direction`` (+1: the wall extends towards +axis). Spans [lo, hi] on the other axes.

    Returns (x, kind, solid_box).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    dim = lo.shape[0]
    coords = []
    for ax in range(dim):
        if ax == axis:
            coords.append(position + direction * (np.arange(1, layers + 1) - 0.5) * l0)
        else:
            coords.append(_axis_cells(lo[ax], hi[ax], l0))
    check_particle_budget([len(c) for c in coords], l0)
    mesh = np.meshgrid(*coords, indexing="ij")
    x = np.stack([m.ravel() for m in mesh], axis=1)
    layer = np.rint(np.abs(x[:, axis] - position) / l0 + 0.5).astype(int)
    kind = np.where(layer == 1, WALL, DUMMY).astype(np.int8)
    box_lo, box_hi = lo.copy(), hi.copy()
    ends = sorted([position, position + direction * layers * l0])
    box_lo[axis], box_hi[axis] = ends
    return x, kind, (box_lo, box_hi)


def jitter(x: np.ndarray, amplitude: float, seed: int) -> np.ndarray:
    """Displace each coordinate by a uniform random amount in [-amplitude, amplitude]."""
    if amplitude <= 0:
        return x
    rng = np.random.default_rng(seed)
    return x + rng.uniform(-amplitude, amplitude, size=x.shape)


def solid_lattice(boxes, origin, l0: float, kind_boxes=None):
    """Wall particles filling a union of boxes on the lattice ``origin + (k + 1/2) l0``.

    ``boxes``: [(lo, hi), ...] solid regions whose faces lie on lattice cell faces. A particle is
    a WALL (PPE) particle where it is within one cell of a face of the solid that could touch
    material, otherwise a DUMMY: a wall four cells thick thus has PPE layers on both faces (a thin
    wall with material on both sides, method.md section 2 "Walls"). ``kind_boxes`` (default
    ``boxes``) is the solid used to decide the faces, so that a gate can be cut out of a floor
    and leave WALL particles on the faces it uncovers.

    Returns (x, kind).
    """
    origin = np.asarray(origin, dtype=float)
    dim = origin.shape[0]
    kind_boxes = boxes if kind_boxes is None else kind_boxes

    def inside(p, bxs):
        m = np.zeros(len(p), dtype=bool)
        for lo, hi in bxs:
            m |= np.all((p > np.asarray(lo, float)) & (p < np.asarray(hi, float)), axis=1)
        return m

    pts = []
    for lo, hi in boxes:
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        axes = []
        for ax in range(dim):
            k0 = int(np.ceil((lo[ax] - origin[ax]) / l0 - 0.5 - 1e-6))
            k1 = int(np.floor((hi[ax] - origin[ax]) / l0 - 0.5 + 1e-6))
            axes.append(origin[ax] + (np.arange(k0, k1 + 1) + 0.5) * l0)
        check_particle_budget([len(a) for a in axes], l0)
        mesh = np.meshgrid(*axes, indexing="ij")
        pts.append(np.stack([m.ravel() for m in mesh], axis=1))
    x = np.concatenate(pts) if pts else np.zeros((0, dim))
    # the same lattice point may come from two overlapping boxes: keep one
    key = np.round((x - origin) / l0 - 0.5).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    x = x[np.sort(first)]
    surface = np.zeros(len(x), dtype=bool)
    for off in itertools.product((-1, 0, 1), repeat=dim):
        if not any(off):
            continue
        surface |= ~inside(x + np.asarray(off, float) * l0, kind_boxes)
    kind = np.where(surface, WALL, DUMMY).astype(np.int8)
    return x, kind
