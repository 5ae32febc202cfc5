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
