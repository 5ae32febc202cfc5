"""Periodic boundaries (multiphase_mps.periodic): the neighbour search and the pair kernels take
every separation to its nearest image, and a periodic scene behaves as the infinite one.

Engine level: the neighbour list against a brute-force minimum-image search; a kernel across the
seam against the same pair away from it. End to end: an infinite water layer at rest (the
hydrostatic pressure, the seam included), the frames' wrapped positions and image counts, the
auditor's energy from the unwrapped ones, and the bulk volume of a periodic lattice.
"""
import json

import numpy as np
import pytest

from multiphase_mps import InputError
from multiphase_mps.bulk import frame_volume
from multiphase_mps.geometry import block, periodic_floor
from multiphase_mps.kernel import lattice_constants, weight
from multiphase_mps.neighbors import NeighborList
from multiphase_mps.output import read_frame, read_pvd
from multiphase_mps.periodic import distance2, image_copies, nearest_image, separation, wrap
from multiphase_mps.pressure_gradient import pressure_acceleration
from multiphase_mps.run import simulate


def _brute_force(x, period, re):
    d = x[None, :, :] - x[:, None, :]
    for ax in range(x.shape[1]):
        if period[ax] > 0:
            d[..., ax] -= period[ax] * np.floor(d[..., ax] / period[ax] + 0.5)
    r2 = (d ** 2).sum(-1)
    np.fill_diagonal(r2, np.inf)
    return r2


@pytest.mark.parametrize("dim", [2, 3])
def test_neighbour_list_finds_the_nearest_images(dim):
    """Unwrapped positions (a tenth of them several periods away) give the neighbours and
    weights of the brute-force minimum-image search, row by row."""
    rng = np.random.default_rng(dim)
    period = np.array([0.5, 0.0]) if dim == 2 else np.array([0.5, 0.3, 0.0])
    extent = np.where(period > 0, period, 0.4)
    x = rng.random((1500, dim)) * extent
    x[::10, 0] += 3 * period[0]
    x[1::10, 0] -= 2 * period[0]
    re = 0.05
    nl = NeighborList(re, period=period, origin=np.zeros(dim))
    nl.build(x)
    r2 = _brute_force(x, period, re)
    for i in range(len(x)):
        expected = np.flatnonzero(r2[i] < re * re)
        got = nl.j[nl.start[i]:nl.start[i + 1]]
        assert np.array_equal(np.sort(got), expected), i
        np.testing.assert_allclose(nl.w[nl.start[i]:nl.start[i + 1]],
                                   weight(np.sqrt(r2[i, got]), re), rtol=1e-12, atol=1e-15)
    # pairs across a seam were found at all (the test is not vacuous)
    across = [(i, j) for i in range(len(x)) for j in nl.j[nl.start[i]:nl.start[i + 1]]
              if abs(x[j, 0] - x[i, 0]) > re]
    assert len(across) > 100


def test_nearest_image_and_wrap():
    assert nearest_image(0.9, 1.0) == pytest.approx(-0.1)
    assert nearest_image(-0.6, 1.0) == pytest.approx(0.4)
    assert nearest_image(0.9, 0.0) == 0.9  # not periodic
    x = np.array([[2.3, 0.5], [-0.2, 0.1]])
    xw, image = wrap(x, np.zeros(2), np.array([1.0, 0.0]))
    np.testing.assert_allclose(xw, [[0.3, 0.5], [0.8, 0.1]])
    assert image.tolist() == [[2, 0], [-1, 0]]
    xa, src = image_copies(xw, np.zeros(2), np.array([1.0, 0.0]), 0.25)
    # the particle at 0.8 is within 0.25 of the upper seam: one copy at -0.2
    assert src.tolist() == [0, 1, 1] and xa[2].tolist() == pytest.approx([-0.2, 0.1])


def test_separation_and_distance2_are_the_nearest_images():
    """The pair kernels' separation helpers against the brute-force minimum image, for unwrapped
    positions several periods apart; without a period (None) they are the plain differences."""
    rng = np.random.default_rng(7)
    period = np.array([0.5, 0.0, 0.3])
    x = rng.random((200, 3)) * [0.5, 0.4, 0.3]
    x[::3, 0] += 4 * period[0]
    x[1::3, 2] -= 3 * period[2]
    d_ref = x[None, :, :] - x[:, None, :]
    for ax in (0, 2):
        d_ref[..., ax] -= period[ax] * np.floor(d_ref[..., ax] / period[ax] + 0.5)
    for i, j in rng.integers(0, len(x), size=(300, 2)):
        got = [separation(x, i, j, ax, period) for ax in range(3)]
        np.testing.assert_allclose(got, d_ref[i, j], rtol=0, atol=1e-12)
        assert distance2(x, i, j, period) == pytest.approx((d_ref[i, j] ** 2).sum(), rel=1e-12)
        plain = x[j] - x[i]
        assert [separation(x, i, j, ax, None) for ax in range(3)] == plain.tolist()
        assert distance2(x, i, j, None) == pytest.approx((plain ** 2).sum(), rel=1e-14)
    # the wrapped axes moved some pairs by whole periods (the test is not vacuous)
    assert np.abs(x[None, :, 0] - x[:, None, 0]).max() > 2 * period[0]


def test_wrap_lands_inside_the_period_also_a_few_ulp_below_a_seam():
    """floor() of a quotient that rounds up would put such a position just below lo."""
    L = 0.2
    x = np.array([[np.nextafter(k * L, 0.0), 0.0] for k in range(1, 2000)])
    xw, image = wrap(x, np.zeros(2), np.array([L, 0.0]))
    assert (xw[:, 0] >= 0.0).all() and (xw[:, 0] < L).all()
    np.testing.assert_allclose(xw[:, 0] + image[:, 0] * L, x[:, 0], rtol=0, atol=1e-12)


def test_pressure_gradient_across_the_seam_equals_the_gradient_inside():
    """A linear pressure along z on a periodic lattice: each particle's pressure acceleration is
    the same, those beside the seam included (without the nearest image their neighbours across
    the seam would sit a period away and fall out of the kernel's support)."""
    l0 = 0.01
    lat = lattice_constants(2, l0)
    x = block([0.0, 0.0], [0.2, 0.1], l0)
    period = np.array([0.2, 0.0])
    nl = NeighborList(lat.re, period=period, origin=np.zeros(2))
    x[:, 0] += 0.2 * (np.arange(len(x)) % 3 - 1)  # unwrapped by -1, 0 or +1 period
    nl.build(x)
    n = len(x)
    rho = np.full(n, 1000.0)
    p = 1000.0 * 9.81 * (0.1 - x[:, 1])
    inner = np.flatnonzero((x[:, 1] > 3 * l0) & (x[:, 1] < 0.1 - 3 * l0))
    acc = np.zeros_like(x)
    pressure_acceleration(inner, x, p, rho, np.zeros(n, np.int8), np.zeros(n, np.int32),
                          np.array([False, False]), np.zeros(n, bool), False, nl.start, nl.j, nl.w,
                          lat.grad_coef, acc, period)
    az = acc[inner, 1]
    np.testing.assert_allclose(az, az[0], rtol=1e-9)
    np.testing.assert_allclose(acc[inner, 0], 0.0, atol=1e-9 * abs(az[0]))
    # -(1/rho) dp/dz: exact for a linear field where the neighbourhood is a full lattice
    # (sum_j r_ij r_ij / r^2 w_ij = n0 / d I), so a seam that lost or doubled a pair shows
    assert az[0] == pytest.approx(9.81, rel=1e-9)


def test_bulk_volume_of_a_periodic_lattice_is_exact():
    """A square lattice spanning the period over its floor: the interior (beside the seams too)
    holds exactly l0^2 per particle, and the interior includes the particles at the seam."""
    l0 = 0.01
    lat = lattice_constants(2, l0)
    x = block([0.0, 0.0], [0.3, 0.2], l0)
    x[::2, 0] += 0.3  # unwrapped
    walls, _kind, _solids = periodic_floor([0.3], l0)
    fv = frame_volume(x, walls, lat.re, lat.n0, lat.neighbor_count0, l0,
                      np.array([0.3, 0.0]), np.zeros(2))
    assert abs(fv.volume) < 1e-9
    xw = wrap(x, np.zeros(2), np.array([0.3, 0.0]))[0]
    assert (xw[fv.by_share, 0] < 2 * l0).any() and (xw[fv.by_share, 0] > 0.3 - 2 * l0).any()


def _hydrostatic(periodic, out=None):
    res = simulate("hydrostatic", {"l0": "0.01", "periodic": periodic}, out=out, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed"
    return res.metrics


def test_infinite_water_layer_is_hydrostatic_and_at_rest(tmp_path):
    """The periodic water layer (no side walls) against rho g (h - z): 2.49 % RMS measured (the
    column in its tank: 2.74 %, l0 = 1 cm), within the column's 3 % bound, and at rest (max speed
    1.5e-7 sqrt(g h) measured, against 2.3e-3 for the column: there is no wall corner to drive a
    circulation). The frames hold wrapped positions with their image counts, and the audit,
    which reads only the frames, passes."""
    from multiphase_mps.audit import audit_run

    m = _hydrostatic("true", out=tmp_path / "run")
    assert m["pressure"]["rms_relative"] <= 0.03
    assert m["max_speed_ratio"] < 1e-4
    assert m["particles_outside_tank"] == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["geometry"]["period"] == [0.2, 0.0]
    assert "peak_speed" not in summary["velocity_scale"]  # a layer at rest: U bounds it
    f = read_frame(read_pvd(tmp_path / "run")[-1][1])
    assert "image" in f and f["points"][:, 0].min() >= 0.0 and f["points"][:, 0].max() < 0.2
    assert audit_run(tmp_path / "run").passed


def test_a_period_shorter_than_two_kernel_radii_is_refused():
    """The minimum image needs L > 2 re (no particle may see two images of another); a scene
    with a shorter period is refused before any compute, naming the field and the limit."""
    from multiphase_mps import ParticleBlock, Scene
    from multiphase_mps.config import SolverConfig
    from multiphase_mps.integrator import Simulation
    from multiphase_mps.registry import load_material
    from multiphase_mps.scene import WallBlock

    l0, width = 0.01, 0.04  # 2 re = 0.042 m
    fx, fkind, fsolids = periodic_floor([width], l0)
    water = load_material("water")
    scene = Scene(name="short", dim=2, l0=l0, materials=[water],
                  blocks=[ParticleBlock("water", block([0.0, 0.0], [width, 0.1], l0))],
                  walls=[WallBlock("floor", fx, fkind, solids=fsolids)],
                  domain=(np.array([0.0, -0.04]), np.array([width, 0.2])), velocity_scale=1.4,
                  periodic=(True, False))
    with pytest.raises(InputError) as exc:
        Simulation(scene, SolverConfig())
    assert exc.value.field == "periodic" and "2 re" in str(exc.value)


def test_a_period_of_a_fraction_of_l0_is_refused():
    with pytest.raises(InputError) as exc:
        simulate("hydrostatic", {"l0": "0.01", "periodic": "true", "width": "0.205"}, out=None,
                 progress=False, log=lambda *a, **k: None)
    assert exc.value.field == "width"


def test_a_material_without_periodic_support_is_refused_in_a_periodic_scene():
    """A plugin whose pair kernels do not take the nearest image (``periodic_ready`` False, the
    base class's default) would get the pairs across the seam wrong silently: refused."""
    from mps_materials.fluid import NewtonianFluid
    from mps_scenarios import hydrostatic

    class PlainFluid(NewtonianFluid):
        periodic_ready = False

    params = hydrostatic.Params(l0=0.01, periodic=True)
    scene = hydrostatic.build_scene(params)
    water = scene.materials[0]
    scene.materials = [PlainFluid(water.name, dict(water.values))]
    from multiphase_mps.config import SolverConfig
    from multiphase_mps.integrator import Simulation

    with pytest.raises(InputError) as exc:
        Simulation(scene, SolverConfig())
    assert exc.value.field == "periodic" and water.name in str(exc.value)


def test_an_infinite_layer_with_a_period_of_a_fraction_of_l0_is_refused():
    with pytest.raises(InputError) as exc:
        simulate("inclined_plane", {"l0": "0.01", "periodic": "true", "layer_length": "0.205",
                                    "layer_depth": "0.1"}, out=None, progress=False,
                 log=lambda *a, **k: None)
    assert exc.value.field == "layer_length"


def test_an_infinite_layer_has_no_end_walls_and_spans_its_period():
    """The periodic inclined plane: the layer and its floor tile one period, no other wall."""
    from mps_scenarios import inclined_plane

    scene = inclined_plane.build_scene(inclined_plane.Params(l0=0.01, periodic=True, layer_length=0.2,
                                                             layer_depth=0.1, dim=3, depth=0.05))
    assert scene.periodic == (True, True, False)
    assert [w.name for w in scene.walls] == ["floor"]
    lo, hi = scene.domain
    assert lo[:2].tolist() == [0.0, 0.0] and hi[:2].tolist() == pytest.approx([0.2, 0.05])
    x = scene.blocks[0].x
    assert len(x) == 20 * 5 * 10 and len(scene.walls[0].x) == 20 * 5 * 3


def test_an_infinite_layers_step_does_not_depend_on_the_run_length():
    """The step's speed floor U is the layer's own (sqrt(2 g depth)), whatever ``end_time``; the
    free-sliding speed over the run, g sin(alpha) end_time, bounds only the blow-up check
    (``Scene.peak_speed``). Until session 27 it was U, so a longer run took a shorter step."""
    from mps_scenarios import inclined_plane

    def scene(end_time):
        return inclined_plane.build_scene(inclined_plane.Params(
            l0=0.01, periodic=True, layer_length=0.2, layer_depth=0.1, tilt_deg=30.0,
            end_time=end_time))

    short, long = scene(1.0), scene(4.0)
    assert short.velocity_scale == long.velocity_scale == pytest.approx(np.sqrt(2 * 9.81 * 0.1))
    assert long.peak_speed == pytest.approx(9.81 * 0.5 * 4.0)
    assert short.peak_speed == pytest.approx(9.81 * 0.5 * 1.0)


def test_the_summary_extends_the_velocity_scale_with_the_peak_speed(tmp_path):
    """summary.json -> velocity_scale keeps value, unit and basis, and gains peak_speed and its
    basis where a scene sets one (the output contract, extended)."""
    res = simulate("inclined_plane", {"l0": "0.01", "periodic": "true", "layer_length": "0.2",
                                      "layer_depth": "0.1", "tilt_deg": "30", "end_time": "0.02",
                                      "settle_time": "0", "initial_speed": "2"},
                   out=tmp_path / "run", progress=False, log=lambda *a, **k: None)
    assert res.status == "completed"
    vs = json.loads((tmp_path / "run" / "summary.json").read_text())["velocity_scale"]
    assert vs["value"] == pytest.approx(2.0) and vs["unit"] == "m/s"  # the launch speed
    assert vs["peak_speed"] == pytest.approx(2.0 + 9.81 * 0.5 * 0.02)
    assert "free sliding" in vs["peak_speed_basis"]


def test_a_frictionless_infinite_layer_slides_freely_past_five_times_its_step_scale():
    """mu = 0 at 30 deg: the layer accelerates at g sin(alpha) = 4.905 m/s^2 and passes
    5 U = 7.0 m/s (U = sqrt(2 g depth)) before 2 s, where the speed check would stop it if it
    bounded U rather than the scene's peak speed (9.8 m/s); the adaptive step follows the speed.
    Nothing but the floor resists it: over its first 0.7 s (up to 3.4 m/s) the layer's mean speed
    is within 1 % of g sin(alpha) t (measured 0.2 to 0.6 %). Faster, it lags free sliding (6 %
    at 1.5 s, 6.8 m/s): by then the collisions have taken 37.5 J/m of the 521.6 J/m of potential
    energy released and the pressure correction 9.2 (the energy ledger), the bottom row bumping
    over the floor's lattice of wall particles; with C = 0.1 the same layer gains energy instead
    and stops on the energy check at 0.76 s (docs/grains.md, "Session 27")."""
    res = simulate("inclined_plane", {"l0": "0.01", "periodic": "true", "layer_length": "0.2",
                                      "layer_depth": "0.1", "tilt_deg": "30", "mu": "0",
                                      "end_time": "2.0"},
                   out=None, progress=False, log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    m = res.metrics
    assert m["wall_mu"] == 0.0
    t, u = (np.asarray(m["velocity_history"][k]) for k in ("t", "u"))
    early = (t > 0.05) & (t <= 0.7)
    np.testing.assert_allclose(u[early], 9.81 * 0.5 * t[early], rtol=0.01)
    assert u[-1] > 5 * np.sqrt(2 * 9.81 * 0.1)


@pytest.mark.parametrize("column", ["step", "tent"])
def test_accumulated_weight_is_the_same_beside_the_seam_as_inside(column):
    """Eq. 8 on a periodic lattice under gravity tilted by 10 deg (the infinite layer's frame):
    the lattice is invariant under a shift along the period, so every grain of a row carries the
    same column weight, those whose column crosses the seam included (without the copies one
    period away their columns would end at the seam)."""
    from mps_materials.granular import accumulated_weight

    l0, length, depth, rho, g = 0.01, 0.2, 0.1, 1000.0, 9.81
    lat = lattice_constants(2, l0)
    grains = block([0.0, 0.0], [length, depth], l0)
    floor, floor_kind, _ = periodic_floor([length], l0)
    x = np.concatenate([grains, floor])
    x[: len(grains): 3, 0] += length  # some unwrapped
    kind = np.concatenate([np.zeros(len(grains), np.int8), floor_kind])
    mat = np.concatenate([np.zeros(len(grains), np.int32), np.ones(len(floor), np.int32)])
    period = np.array([length, 0.0])
    nl = NeighborList(lat.re, period=period, origin=np.zeros(2))
    nl.build(x)
    a = np.radians(10.0)
    gravity = g * np.array([np.sin(a), -np.cos(a)])
    out = np.zeros(len(x))
    accumulated_weight(x, kind, mat, np.array([True, False]), np.array([rho * g, 0.0]), nl.start,
                       nl.j, gravity, l0, 0.65, out, column=column, period=period,
                       origin=np.zeros(2))
    p_h = out[: len(grains)]
    rows = np.round(grains[:, 1] / l0 - 0.5).astype(int)
    for r in range(rows.max() + 1):
        row = p_h[rows == r]
        np.testing.assert_allclose(row, row[0], rtol=1e-9)  # the window sums round off
    # and the columns are whole across the seam: the base row carries the nine rows above it
    # along the vertical, 9 / cos(alpha) (tent; within 2 % as in tests/materials/test_granular.py),
    # or Eq. 8's step window's overcount of 1.3 grains per row where the tilted column passes
    # between two lattice columns (12 rows at 5 and 11 deg on a level lattice; 11.0 here)
    base = p_h[rows == 0][0] / (rho * g)
    if column == "tent":
        assert base == pytest.approx(9.0 / np.cos(a), rel=0.02)
    else:
        assert 9.0 / np.cos(a) < base < 1.3 * 9.0 / np.cos(a)


@pytest.mark.parametrize("tilt_deg, period_rows, depth_rows", [(30.0, 5, 20), (10.0, 6, 40)])
def test_a_column_leaning_across_several_periods_is_counted_whole(tilt_deg, period_rows, depth_rows):
    """A short period under a deep layer and a tilted gravity: each column leans across more than
    one period (20 rows at 30 deg drift 11.5 l0 over a period of 5 l0). The periodic column sum
    equals that of the same layer tiled 13 times without periodicity (its middle copy), grain by
    grain. With the copies of one period only it was up to 8 rho g l0 low (of 22)."""
    from mps_materials.granular import accumulated_weight

    l0 = 0.01
    lat = lattice_constants(2, l0)
    L, D = period_rows * l0, depth_rows * l0
    a = np.radians(tilt_deg)
    gravity = 9.81 * np.array([np.sin(a), -np.cos(a)])

    def layer(copies):
        xs, kinds = [], []
        for c in range(-copies, copies + 1):
            grains = block([0.0, 0.0], [L, D], l0)
            floor, floor_kind, _ = periodic_floor([L], l0)
            grains[:, 0] += c * L
            floor = floor + np.array([c * L, 0.0])
            xs += [grains, floor]
            kinds += [np.zeros(len(grains), np.int8), floor_kind]
        return np.concatenate(xs), np.concatenate(kinds)

    def weights(x, kind, period):
        mat = np.where(kind == 0, 0, 1).astype(np.int32)
        nl = NeighborList(lat.re, period=period, origin=np.zeros(2))
        nl.build(x)
        out = np.zeros(len(x))
        accumulated_weight(x, kind, mat, np.array([True, False]), np.array([1000 * 9.81, 0.0]),
                           nl.start, nl.j, gravity, l0, 0.65, out, period=period,
                           origin=np.zeros(2))
        return out

    x1, k1 = layer(0)
    periodic = weights(x1, k1, np.array([L, 0.0]))
    xr, kr = layer(6)
    tiled = weights(xr, kr, None)
    middle = (xr[:, 0] >= 0.0) & (xr[:, 0] < L)
    order = lambda x: np.lexsort((np.round(x[:, 1] / l0, 6), np.round(x[:, 0] / l0, 6)))  # noqa: E731
    i1, i2 = order(x1), order(xr[middle])
    np.testing.assert_allclose(x1[i1], xr[middle][i2])
    np.testing.assert_allclose(periodic[i1], tiled[middle][i2], rtol=1e-9, atol=1e-6)
    assert tiled[middle].max() > 15 * 1000 * 9.81  # deep columns (15 grains): not vacuous
