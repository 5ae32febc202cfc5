"""The frame auditor (the stability map's oracle): a clean run passes; each defect planted in the
last frame of a copy (NaN, a particle in the floor, one beside the tank below its walls, energy
from nowhere, a compressed bulk) is named; a particle thrown over the walls is not a leak."""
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
    simulate("hydrostatic", {"l0": "0.02", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.1"},
             out, progress=False, log=lambda *a, **k: None)
    return out


def planted(clean_run, tmp_path, change):
    out = tmp_path / "planted"
    shutil.copytree(clean_run, out)
    path = read_pvd(out)[-1][1]
    mesh = pv.read(str(path))
    change(mesh)
    mesh.save(str(path))
    return audit_run(out)


def material_rows(mesh):
    return np.flatnonzero(np.asarray(mesh.point_data["is_boundary"]) == 0)


def test_the_clean_run_passes(clean_run):
    a = audit_run(clean_run)
    assert a.passed, a.failures
    assert a.frames == 4 and abs(a.volume_last) < 0.01 and a.energy_excess_max <= 0.02


def nan_velocity(mesh):
    v = np.asarray(mesh.point_data["velocity"]).copy()
    v[material_rows(mesh)[0], 0] = np.nan
    mesh.point_data["velocity"] = v


def into_the_floor(mesh):
    pts = mesh.points.copy()
    pts[material_rows(mesh)[0], 2] = -0.02  # 1 l0 under the floor face
    mesh.points = pts


def beside_below_the_wall_top(mesh):
    pts = mesh.points.copy()
    pts[material_rows(mesh)[0]] = [0.5, 0.0, 0.1]  # right of the tank, below its 0.3 m walls
    mesh.points = pts


def energy_from_nowhere(mesh):
    v = np.asarray(mesh.point_data["velocity"]).copy()
    v[material_rows(mesh), 2] += 1.0  # 0.5 m^2/s^2 each against g dz of about 1 m^2/s^2
    mesh.point_data["velocity"] = v


def compressed_bulk(mesh):
    pts = mesh.points.copy()
    rows = material_rows(mesh)
    pts[rows, 2] *= 0.97  # the column squeezed 3 % towards the floor
    mesh.points = pts


@pytest.mark.parametrize("change, check", [
    (nan_velocity, "finite"), (into_the_floor, "leak"), (beside_below_the_wall_top, "leak"),
    (energy_from_nowhere, "energy"), (compressed_bulk, "volume"),
])
def test_each_planted_defect_is_named(clean_run, tmp_path, change, check):
    a = planted(clean_run, tmp_path, change)
    assert not a.passed and check in {f["check"] for f in a.failures}, a.failures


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
    simulate("hydrostatic", {"l0": "0.02", "end_time": "0.3", "settle_time": "0.1", "frame_dt": "0.1",
                             "jitter": "0.2"}, out, progress=False, log=lambda *a, **k: None)
    a = audit_run(out)
    assert a.passed, a.failures
    assert np.isfinite(a.volume_last) and abs(a.volume_last) < 0.01
    squeezed = planted(out, tmp_path, compressed_bulk)
    assert "volume" in {f["check"] for f in squeezed.failures}, squeezed.failures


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
