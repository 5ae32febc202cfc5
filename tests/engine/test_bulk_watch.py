"""The engine's own watch on the bulk's volume (:class:`multiphase_mps.bulk.BulkVolumeWatch`):
on a run it reports the same drift as the frame auditor reads from the written frames; a bulk
compacted past method.md's 1 % bound is reported with a warning that names the measure, the
bound and the particles packed tightest, and one at its volume is not; the stability map calls
a cell whose only failure is a drift the engine reported ``flagged``, and any other ``silent``.
The run that needs it, the coarse cargo dump at mu 0.1 that compacts by 1.8 %, is in the slow
lane (tests/scenarios/test_stability_cells.py)."""
import json

import numpy as np
import pytest

from multiphase_mps.audit import Audit, audit_run
from multiphase_mps.bulk import VOLUME_TOL, BulkVolumeWatch
from multiphase_mps.kernel import lattice_constants
from multiphase_mps.operators import MATERIAL
from multiphase_mps.run import simulate
from multiphase_mps.stability import Cell, classify


def test_the_watch_reports_what_the_auditor_reads_from_the_frames(tmp_path):
    out = tmp_path / "run"
    simulate("hydrostatic", {"l0": "0.01", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.05"},
             out, progress=False, log=lambda *a, **k: None)
    s = json.loads((out / "summary.json").read_text())
    a = audit_run(out)
    bulk = s["bulk_volume"]
    # the same frames, the same measure: equal to round-off (positions are written in float64);
    # the watch measures only the second half's frames (0.15 to 0.3 s of the 7), which the drift
    # is judged on
    assert a.frames == 7 and bulk["frames"] == bulk["frames_judged"] == a.volume_frames == 4
    assert bulk["judged"] and a.volume_judged
    assert bulk["drift"] == pytest.approx(a.volume_drift, abs=1e-12)
    assert bulk["last"] == pytest.approx(a.volume_last, abs=1e-12)
    # a column at rest keeps its volume: no warning
    assert abs(bulk["drift"]) < VOLUME_TOL and s["warnings"] == []


def _bulk_arrays(scale: float, jitter: float = 0.0):
    """A 40 x 40 square lattice of unit spacing (l0 = 1) scaled by ``scale`` in both directions,
    so its volume per particle is ``scale^2``; all material, ids 1000 + row."""
    i, j = np.meshgrid(np.arange(40.0), np.arange(40.0), indexing="ij")
    x = np.stack([i.ravel(), j.ravel()], axis=1)
    x = x + np.random.default_rng(5).uniform(-jitter, jitter, x.shape)
    return {"x": x * scale, "kind": np.full(len(x), MATERIAL), "id": 1000 + np.arange(len(x))}


def _watched(arrays, frames=6):
    watch = BulkVolumeWatch(lattice_constants(2, 1.0), end_time=0.5)
    series = {}
    for k in range(frames):
        watch.sample(series, 0.1 * k, arrays)
    return watch.report(series, arrays, arrays["id"])


def test_a_compacted_bulk_is_reported_with_its_bound_and_tightest_particles():
    """Scaled by 0.99 the lattice holds 0.9801 l0^2 per particle: -2 %, twice the bound. The
    interior's mean share is within the one-frame scatter of the auditor's noise model (0.1 % over
    the thousand-odd interior particles: the square lattice's cocircular points are cut into
    triangles that give its points unequal shares)."""
    arrays = _bulk_arrays(0.99)
    bulk, warning = _watched(arrays)
    assert bulk["judged"] and bulk["drift"] == pytest.approx(0.99 ** 2 - 1.0, abs=1e-3)
    assert warning is not None and warning["check"] == "volume"
    assert "compacted" in warning["detail"] and "0.01" in warning["limit"]
    ids = warning["particle_ids"]
    assert len(ids) == 10 and set(ids) <= set(arrays["id"].tolist())


def test_a_dilated_bulk_is_reported_with_its_loosest_particles():
    """Scaled by 1.01: +2 % of volume per particle; jittered by 0.1 l0, so the shares differ.
    The six frames are one arrangement, so the drift carries one frame's scatter: within three
    of the noise model's (0.11 % each at the 1,100-odd interior particles)."""
    from multiphase_mps.bulk import frame_volume_scatter

    arrays = _bulk_arrays(1.01, jitter=0.1)
    bulk, warning = _watched(arrays)
    assert bulk["drift"] == pytest.approx(1.01 ** 2 - 1.0, abs=3 * frame_volume_scatter(1100))
    assert warning is not None and "dilated" in warning["detail"] and "loosest" in warning["detail"]
    from multiphase_mps.bulk import dual_volume

    share = dual_volume(arrays["x"])
    named = warning["particle_ids"]
    rows = [int(i) - 1000 for i in named]
    # the named ones are the interior's largest shares, largest first
    assert share[rows[0]] >= share[rows[-1]] and share[rows[-1]] > np.median(share)


@pytest.mark.parametrize("scale, jitter", [(1.0, 0.0), (1.0, 0.2), (0.997, 0.1)])
def test_a_bulk_within_the_bound_is_not_reported(scale, jitter):
    """At its volume (square, or jittered by 0.2 l0: the same volume per particle, n moved), or
    0.6 % compressed, within the 1 % bound."""
    bulk, warning = _watched(_bulk_arrays(scale, jitter))
    assert warning is None and abs(bulk["drift"]) < VOLUME_TOL


def _audit(checks):
    return Audit(not checks, 10, [{"check": c, "time": 1.0, "detail": "x"} for c in checks])


@pytest.mark.parametrize("exit_code, checks, warned, verdict", [
    (0, [], False, "stable"),
    (0, ["volume"], True, "flagged"),
    (0, ["volume"], False, "silent"),      # the engine said nothing: silent
    (0, ["volume", "leak"], True, "silent"),  # a leak beside it is not what the engine reported
    (3, ["volume"], True, "silent"),       # stopped, and a written frame fails: caught late
    (3, [], False, "detected"),
])
def test_the_map_calls_only_a_reported_volume_drift_flagged(exit_code, checks, warned, verdict):
    cell = Cell("cargo_dump", "friction", "0.1", {})
    cell.exit_code = exit_code
    summary = {"warnings": [{"check": "volume", "detail": "the bulk is compacted"}] if warned else []}
    assert classify(cell, summary, _audit(checks)).verdict == verdict


@pytest.mark.parametrize("dim", [2, 3])
def test_walls_far_from_the_material_are_left_out_without_changing_the_volume(dim):
    """A jittered block of material in a box of three wall layers that reach far above it: the
    triangulation leaves out the wall particles more than 3 l0 from the material (most of the
    box), and the interior's volume and n / n0 are those of triangulating everything."""
    from multiphase_mps.bulk import frame_volume, interior, interior_volume, number_density

    side = 20 if dim == 2 else 10
    axes = np.meshgrid(*[np.arange(-3.0, side + 3.0)] * (dim - 1), np.arange(-3.0, 3.0 * side),
                       indexing="ij")
    box = np.stack([a.ravel() for a in axes], axis=1)
    inside = np.all((box[:, :-1] >= 0) & (box[:, :-1] < side), axis=1) & (box[:, -1] >= 0)
    walls = box[~inside]
    block = np.stack([a.ravel() for a in np.meshgrid(*[np.arange(float(side))] * dim, indexing="ij")], 1)
    x = block + np.random.default_rng(7).uniform(-0.15, 0.15, block.shape)
    lat = lattice_constants(dim, 1.0)
    from scipy.spatial import cKDTree

    near = np.isfinite(cKDTree(x).query(walls, distance_upper_bound=3.0)[0])
    assert near.sum() < 0.5 * len(walls)  # most of the box is left out
    fv = frame_volume(x, walls, lat.re, lat.n0, lat.neighbor_count0, 1.0)
    n, count = number_density(x, walls, lat.re, with_count=True)
    inner = interior(x, n, lat.n0, 3.0, count=count, count0=lat.neighbor_count0)
    assert fv.count == inner.sum() > 0.1 * len(x)
    assert fv.volume == pytest.approx(interior_volume(x, walls, inner, 1.0), abs=1e-12)
    assert fv.n_ratio == pytest.approx(np.mean(n[inner]) / lat.n0 - 1.0, abs=1e-12)


def test_a_frame_that_cannot_be_triangulated_counts_as_one_without_a_bulk():
    """Non-finite positions (a state the detection would stop: the neighbour tree refuses it),
    or all points on one line (no interior at all): the watch records no bulk for that frame and
    the run's report still comes out."""
    watch = BulkVolumeWatch(lattice_constants(2, 1.0), end_time=0.5)
    series = {}
    bad = _bulk_arrays(1.0)
    bad["x"][5] = np.nan
    watch.sample(series, 0.3, bad)
    line = {"x": np.stack([np.arange(50.0), np.zeros(50)], 1), "kind": np.zeros(50, int),
            "id": np.arange(50)}
    watch.sample(series, 0.4, line)
    assert all(np.isnan(v) for v in series[BulkVolumeWatch.SERIES[0]][1])
    bulk, warning = watch.report(series, _bulk_arrays(1.0), np.arange(1600))
    assert warning is None and bulk["frames"] == 2 and bulk["frames_judged"] == 0
