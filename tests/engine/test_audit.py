"""The frame auditor (the stability map's oracle): a clean run passes; each defect planted in the
last frame of a copy (NaN, a particle in the floor, one beside the tank below its walls, energy
from nowhere) or over the second half of the run (a compressed bulk) is named; a particle thrown
over the walls is not a leak; one frame's volume estimate scatters as the auditor's noise model
says, so that a single frame is not judged a drift."""
import shutil

import numpy as np
import pytest
import pyvista as pv

from multiphase_mps.audit import audit_run
from multiphase_mps.output import read_pvd
from multiphase_mps.run import simulate


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("audit") / "run"
    # l0 = 1 cm: an interior of a few hundred particles, enough to judge the volume drift
    simulate("hydrostatic", {"l0": "0.01", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.05"},
             out, progress=False, log=lambda *a, **k: None)
    return out


def planted(clean_run, tmp_path, change, second_half=False):
    """A copy of the run with ``change`` applied to its last frame, or to every frame of the
    second half (where the auditor measures the volume drift)."""
    out = tmp_path / "planted"
    shutil.copytree(clean_run, out)
    frames = read_pvd(out)
    for t, path in (frames if second_half else frames[-1:]):
        if t < 0.5 * frames[-1][0]:
            continue
        mesh = pv.read(str(path))
        change(mesh)
        mesh.save(str(path))
    return audit_run(out)


def material_rows(mesh):
    return np.flatnonzero(np.asarray(mesh.point_data["is_boundary"]) == 0)


def test_the_clean_run_passes(clean_run):
    a = audit_run(clean_run)
    assert a.passed, a.failures
    assert a.frames == 7 and abs(a.volume_last) < 0.01 and a.energy_excess_max <= 0.02
    assert a.volume_judged and a.volume_frames == 4 and abs(a.volume_drift) < 0.01


def nan_velocity(mesh):
    v = np.asarray(mesh.point_data["velocity"]).copy()
    v[material_rows(mesh)[0], 0] = np.nan
    mesh.point_data["velocity"] = v


def into_the_floor(mesh):
    pts = mesh.points.copy()
    pts[material_rows(mesh)[0], 2] = -0.02  # 2 l0 under the floor face
    mesh.points = pts


def beside_below_the_wall_top(mesh):
    pts = mesh.points.copy()
    pts[material_rows(mesh)[0]] = [0.5, 0.0, 0.1]  # right of the tank, below its 0.3 m walls
    mesh.points = pts


def energy_from_nowhere(mesh):
    v = np.asarray(mesh.point_data["velocity"]).copy()
    v[material_rows(mesh), 2] += 1.0  # 0.5 m^2/s^2 each against g dz of about 1 m^2/s^2
    mesh.point_data["velocity"] = v


def squeezed(factor):
    def change(mesh):
        pts = mesh.points.copy()
        pts[material_rows(mesh), 2] *= factor  # the column squeezed towards the floor
        mesh.points = pts
    return change


compressed_bulk = squeezed(0.97)


@pytest.mark.parametrize("change, check, second_half", [
    (nan_velocity, "finite", False), (into_the_floor, "leak", False),
    (beside_below_the_wall_top, "leak", False), (energy_from_nowhere, "energy", False),
    (compressed_bulk, "volume", True),
])
def test_each_planted_defect_is_named(clean_run, tmp_path, change, check, second_half):
    a = planted(clean_run, tmp_path, change, second_half)
    assert not a.passed and check in {f["check"] for f in a.failures}, a.failures


def test_one_frame_within_the_estimate_scatter_is_not_a_drift(clean_run, tmp_path):
    """A 1.5 % squeeze of the last frame alone (about two scatters of one frame's estimate at a
    coarse dam break's interior, :func:`frame_volume_scatter`) moves the drift of the four
    measured frames by about 0.4 %: not a failure, where the last frame's value is past 1 %."""
    a = planted(clean_run, tmp_path, squeezed(0.985))
    assert a.volume_last < -0.01 and -0.01 < a.volume_drift < -0.002
    assert a.passed, a.failures


def _region_scatter(dim: int, side: int, count: int, margin: float) -> tuple[float, float]:
    """(standard deviation of the mean Delaunay share less 1, mean particle count) over 300
    balls of about ``count`` particles of a ``side``^dim lattice jittered by 0.2 l0 (unit
    volume per particle), their centres ``margin`` l0 or more inside it."""
    from multiphase_mps.audit import dual_volume

    rng = np.random.default_rng(1)
    g = _square(dim, side)
    x = g + rng.uniform(-0.2, 0.2, g.shape)
    share = dual_volume(x)
    R = (count / np.pi) ** 0.5 if dim == 2 else (3 * count / (4 * np.pi)) ** (1 / 3)
    means, counts = [], []
    for _ in range(300):
        c = rng.uniform(margin + R, side - 1 - margin - R, dim)
        sel = np.linalg.norm(x - c, axis=1) < R
        means.append(share[sel].mean() - 1.0)
        counts.append(sel.sum())
    return float(np.std(means)), float(np.mean(counts))


def test_one_frame_volume_estimate_scatters_as_the_noise_model_says():
    """Regions of about 100 particles of a lattice jittered by 0.2 l0 (a disordered bulk at
    exactly l0^2 per particle): their mean Delaunay share scatters by 0.5 to 0.7 %; the
    auditor's model (0.22 N^-3/4) must not be below what is measured, nor far above it."""
    from multiphase_mps.audit import frame_volume_scatter

    measured, count = _region_scatter(2, 60, 100, 8.0)
    model = frame_volume_scatter(count)
    assert 0.004 < measured < 0.009
    assert measured <= model < 1.5 * measured


def test_one_frame_volume_estimate_scatters_as_the_3d_noise_model_says():
    """The same in 3D: balls of about 300 particles of a cubic lattice jittered by 0.2 l0
    scatter by about 0.6 % (a rim of N^2/3 particles, against the 2D rim's N^1/2: the 2D law
    would give 0.31 %); the 3D model (0.30 N^-2/3) must not be below it, nor far above."""
    from multiphase_mps.audit import frame_volume_scatter

    measured, count = _region_scatter(3, 28, 300, 4.0)
    assert 0.004 < measured < 0.009
    assert frame_volume_scatter(count, dim=2) < 0.6 * measured
    assert measured <= frame_volume_scatter(count, dim=3) < 1.5 * measured


def test_a_particle_thrown_over_the_walls_is_not_a_leak(clean_run, tmp_path):
    def thrown(mesh):
        pts = mesh.points.copy()
        pts[material_rows(mesh)[0]] = [0.5, 0.0, 0.35]  # beside the tank, above its walls
        mesh.points = pts
    a = planted(clean_run, tmp_path, thrown)
    assert "leak" not in {f["check"] for f in a.failures}


def test_a_jittered_bulk_is_judged_and_its_compression_caught(tmp_path):
    """In a lattice jittered by 0.2 l0 many inner particles have n < 0.97 n0 with a full
    neighbourhood; the surface is where both criteria hold, so the bulk is still judged (by n
    alone it had no interior and its volume went unjudged). Measured: -0.53 % in the last frame."""
    out = tmp_path / "jittered"
    simulate("hydrostatic", {"l0": "0.02", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.05",
                             "jitter": "0.2"}, out, progress=False, log=lambda *a, **k: None)
    a = audit_run(out)
    assert a.passed, a.failures
    assert np.isfinite(a.volume_last) and abs(a.volume_last) < 0.01
    # at l0 = 2 cm the interior is a few dozen particles: the drift is reported, not judged,
    # and a 3 % compression over the second half is still past the bound by three standard errors
    assert not a.volume_judged and abs(a.volume_drift) < 0.01
    squeezed_run = planted(out, tmp_path, compressed_bulk, second_half=True)
    assert "volume" in {f["check"] for f in squeezed_run.failures}, squeezed_run.failures


def _square(dim, side):
    axes = np.meshgrid(*[np.arange(side, dtype=float)] * dim, indexing="ij")
    return np.stack([a.ravel() for a in axes], axis=1)


def _hexagonal(side):
    """A 2D hexagonal packing with one particle per unit area (spacing (2/sqrt 3)^(1/2))."""
    c = np.sqrt(2.0 / np.sqrt(3.0))
    i, j = np.meshgrid(np.arange(side), np.arange(int(side * 2 / np.sqrt(3))), indexing="ij")
    return np.stack([(i + 0.5 * (j % 2)).ravel() * c, j.ravel() * c * np.sqrt(3) / 2], axis=1)


def _inner(x, margin):
    lo, hi = x.min(axis=0) + margin, x.max(axis=0) - margin
    return np.all((x > lo) & (x < hi), axis=1)


@pytest.mark.parametrize("arrangement", ["square 2D", "hexagonal 2D", "jittered 0.2 2D", "square 3D",
                                         "jittered 0.2 3D"])
def test_the_volume_per_particle_does_not_depend_on_the_arrangement(arrangement):
    """Unit density in every case (l0 = 1): the bulk's mean Delaunay share is 1 to round-off on
    a 2D lattice and within 0.1 % on a jittered one or a 3D one (its cocircular points are cut
    into simplices of unequal shares; over a bulk of 3,375 particles they average out, over 125
    they were up to 3 % off: the bound needs a bulk, which the oracle asks for)."""
    from multiphase_mps.audit import dual_volume

    dim = 3 if "3D" in arrangement else 2
    x = _hexagonal(40) if "hexagonal" in arrangement else _square(dim, 40 if dim == 2 else 25)
    if "jittered" in arrangement:
        x = x + np.random.default_rng(3).uniform(-0.2, 0.2, x.shape)
    share = dual_volume(x)[_inner(x, 4.0)]
    tol = 1e-9 if dim == 2 and "jittered" not in arrangement else 1e-3
    assert abs(share.mean() - 1.0) < tol, share.mean()


def test_n_reads_a_volume_change_that_is_not_there():
    """Why the oracle judges the geometric volume: at the same density a hexagonal packing has a
    number density 1.3 % below the square lattice's n0 (the auditor's weight, re = 2.1 l0), and a
    lattice jittered by 0.2 l0 0.7 % above it, so n / n0 cannot tell reordering from a change of
    volume at the 1 % bound."""
    from multiphase_mps.audit import number_density

    none = np.zeros((0, 2))
    sq = _square(2, 40)
    n0 = number_density(sq, none, 2.1)[_inner(sq, 6.0)].mean()
    hexa = _hexagonal(40)
    jit = sq + np.random.default_rng(3).uniform(-0.2, 0.2, sq.shape)
    hex_dev = number_density(hexa, none, 2.1)[_inner(hexa, 6.0)].mean() / n0 - 1.0
    jit_dev = number_density(jit, none, 2.1)[_inner(jit, 6.0)].mean() / n0 - 1.0
    assert -0.016 < hex_dev < -0.010, hex_dev
    assert 0.004 < jit_dev < 0.010, jit_dev
