"""Periodic boundaries: the nearest image of a pair, wrapped positions, image copies.

A scene may be periodic along some axes (``Scene.periodic``): the domain's extent ``L`` along such
an axis is one period, and a particle leaving through one side re-enters through the other. The
standard minimum-image convention of particle simulation (Allen & Tildesley, *Computer
Simulation of Liquids*, 2nd ed. 2017, on periodic boundary conditions): a pair's separation
along a periodic axis is the one of the nearest image, ``d - L round(d / L)``, valid while
``L > 2 re`` (no particle sees two images of another).

How the engine uses it:

- the engine keeps *unwrapped* positions (a particle that crossed the seam keeps counting its
  displacement), so that time integration, energy and momentum need no correction; every pair
  kernel takes an optional ``period`` array (per axis, 0 where not periodic; ``None``: no axis is,
  and numba compiles the branch away) and takes each pair's separation through
  :func:`separation` (or :func:`distance2`), which applies :func:`nearest_image`;
- the neighbour search (:class:`~multiphase_mps.neighbors.NeighborList`) bins the wrapped
  positions together with image copies of the particles within ``re`` of a seam, so its fast
  kernels are unchanged;
- frames carry the wrapped positions, with the whole periods crossed in the point array
  ``image`` (the output contract's extension for periodic scenes).

The use that motivated it: the static threshold of an infinite granular layer on a slope
(``inclined_plane --set periodic=true``), which a finite layer cannot show because its free
down-slope face fails first (docs/grains.md, "Session 20").
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def nearest_image(d, period):
    """The separation ``d`` [m] along one axis of period ``period`` [m] (0: not periodic), taken to
    the nearest image: ``d - L round(d / L)``."""
    if period > 0.0:
        return d - period * np.floor(d / period + 0.5)
    return d


@njit(cache=True, inline="always")
def separation(x, i, j, ax, period):
    """``x_j - x_i`` [m] along axis ``ax``, of the nearest image where that axis is periodic
    (``period``: per-axis periods, or None when no axis is; numba compiles the branch away)."""
    d = x[j, ax] - x[i, ax]
    if period is not None:
        d = nearest_image(d, period[ax])
    return d


@njit(cache=True, inline="always")
def distance2(x, i, j, period):
    """``|x_j - x_i|^2`` [m^2] of the nearest image (:func:`separation` on every axis)."""
    r2 = 0.0
    for ax in range(x.shape[1]):
        d = separation(x, i, j, ax, period)
        r2 += d * d
    return r2


def as_period(periodic, lo, hi) -> np.ndarray | None:
    """Per-axis period [m] (0 where not periodic) from a scene's ``periodic`` flags and domain,
    or None when no axis is periodic."""
    if periodic is None or not any(periodic):
        return None
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.where(np.asarray(periodic, bool), hi - lo, 0.0)


def wrap(x: np.ndarray, lo: np.ndarray, period: np.ndarray | None):
    """Positions wrapped into ``[lo, lo + L)`` along the periodic axes, and the whole periods
    each particle crossed (``x = wrapped + image * L``); ``(x, None)`` when nothing is periodic."""
    if period is None:
        return x, None
    on = period > 0.0
    image = np.zeros(x.shape, dtype=np.int64)
    image[:, on] = np.floor((x[:, on] - lo[on]) / period[on]).astype(np.int64)
    # floor() of a quotient rounded up lands a position a few ulp below lo (or at lo + L): one
    # period more or less puts it inside [lo, lo + L)
    for ax in np.flatnonzero(on):
        w = x[:, ax] - image[:, ax] * period[ax]
        image[w < lo[ax], ax] -= 1
        image[w >= lo[ax] + period[ax], ax] += 1
    return x - image * period, image


def image_copies(x: np.ndarray, lo: np.ndarray, period: np.ndarray, margin: float):
    """Copies of the (wrapped) positions ``x`` that lie within ``margin`` of a seam, shifted by
    one period across it, axis after axis (so that corners get their diagonal images too).

    Returns ``(xa, source)``: the positions followed by the copies, and for each row the index of
    the particle it copies (``source[:n]`` is ``arange(n)``)."""
    xa = x
    source = np.arange(x.shape[0])
    for ax in np.flatnonzero(period > 0.0):
        L = period[ax]
        low = xa[:, ax] < lo[ax] + margin
        high = xa[:, ax] >= lo[ax] + L - margin
        shift_up = xa[low].copy()
        shift_up[:, ax] += L
        shift_down = xa[high].copy()
        shift_down[:, ax] -= L
        xa = np.concatenate([xa, shift_up, shift_down])
        source = np.concatenate([source, source[low], source[high]])
    return xa, source


def check_period(period: np.ndarray | None, re: float) -> None:
    """The minimum-image convention needs every period longer than ``2 re`` (raises ValueError)."""
    if period is None:
        return
    short = (period > 0.0) & (period <= 2.0 * re)
    if short.any():
        ax = int(np.argmax(short))
        raise ValueError(f"period {period[ax]:g} m along axis {ax} is not longer than 2 re = "
                         f"{2 * re:g} m")
