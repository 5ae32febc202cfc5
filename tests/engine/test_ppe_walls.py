"""The PPE's wall rows on a resting column: one direct solve on the perfect lattice.

The column of the ``hydrostatic`` scenario (tank walls: a PPE layer and two dummy layers), every
liquid particle predicted at u* = -g dt, gamma = 0. Below its surface the pressure must drop by
rho g l0 per layer. Measured (multiphase_mps/ppe.py): the Neumann wall rows (a scene of liquids)
give 0.998 to 0.999 rho g l0 in every layer in 2D and 3D; the Poisson wall rows (a scene with
grains) 0.93 (2D, 20 across) and 0.70 (3D, 8 across), why liquids do not use them.
"""
import numpy as np
import pytest

from multiphase_mps import InputError
from multiphase_mps import operators as ops
from multiphase_mps.neighbors import NeighborList
from multiphase_mps.ppe import PressureSolver
from multiphase_mps.run import prepare

G, RHO = 9.81, 1000.0


def resting_column(dim, l0, walls, gap_rate=None, lift=None, gamma=0.0, dt=1e-3):
    """One direct solve on the column's perfect lattice; ``lift(x, kind)`` may move particles."""
    sim = prepare("hydrostatic", {"dim": str(dim), "l0": str(l0)})[2]  # walls chosen below
    a, L = sim.state.arrays, sim.lattice
    x, kind = a["x"].copy(), a["kind"]
    if lift is not None:
        lift(x, kind)
    nl = NeighborList(L.re)
    nl.build(x)
    n = np.zeros(len(x))
    ops.number_density(nl.start, nl.w, n)
    surface = np.zeros(len(x), np.bool_)
    ops.free_surface(n, nl.count, kind, sim.cfg.beta(dim) * L.n0, 0.85 * L.neighbor_count0, surface)
    u = np.zeros_like(x)
    u[kind == ops.MATERIAL, -1] = -G * dt
    p = np.zeros(len(x))
    rate = sim.cfg.ppe_wall_gap_rate if gap_rate is None else gap_rate
    ppe = PressureSolver(L.lap_coef, L.grad_coef, L.n0, gamma=gamma, compressibility=0.0,
                         method="direct", walls=walls, spacing=l0, wall_gap_rate=rate)
    ppe.solve(x, u, n, np.full(len(x), RHO), kind, surface, nl, dt, p, u_old=np.zeros_like(x))
    return x, kind, p, nl


def layer_drops(dim, l0, walls):
    x, kind, p, _nl = resting_column(dim, l0, walls)
    # the mean pressure of each liquid layer, from the surface down
    liquid = kind == ops.MATERIAL
    z = np.round(x[liquid, -1] / l0 - 0.5).astype(int)
    means = np.array([p[liquid][z == k].mean() for k in range(z.max(), -1, -1)])
    return np.diff(means)[1:] / (RHO * G * l0)  # below the surface layer


@pytest.mark.parametrize("dim,l0", [(2, 0.01), (3, 0.025)])
def test_neumann_wall_rows_give_the_hydrostatic_field(dim, l0):
    drops = layer_drops(dim, l0, "neumann")
    assert np.all(np.abs(drops - 1.0) < 0.005), drops


def test_poisson_wall_rows_lose_flux_up_the_side_walls_in_3d():
    """The known defect, pinned: a third of the weight missing per layer at 8 across."""
    drops = layer_drops(3, 0.025, "poisson")
    assert np.all(drops < 0.8), drops


def _press_into_floor(x, kind):
    """Push the bottom-row liquid particle nearest the middle 0.4 l0 towards the floor."""
    liquid = np.flatnonzero(kind == ops.MATERIAL)
    bottom = liquid[x[liquid, -1] == x[liquid, -1].min()]
    i = bottom[np.argmin(np.abs(x[bottom, 0] - np.median(x[bottom, 0])))]
    x[i, -1] -= 0.4 * 0.01
    return i


@pytest.mark.parametrize("gap_rate", [None, 0.0])
def test_a_particle_pressed_into_the_wall_is_pushed_back(gap_rate):
    """With the liquids' consistent gradient an intruder is pushed out of the wall only by wall
    particles at a pressure above its own by more than the hydrostatic rho g dz. The Neumann
    rows alone give the floor below it just that extrapolation (in a run, with the intruder's
    density source and approach velocity, less: the pull that stopped the water cargo dump at
    0.34 s); the gap term (default rate 0.1) adds a repulsion. Measured on the lattice, the
    intruder 0.6 l0 above the floor layer: wall - intruder 56 Pa without the gap term (rho g dz =
    59 Pa), 1544 Pa with it."""
    box = {}
    x, kind, p, nl = resting_column(
        2, 0.01, "neumann", gap_rate,
        lift=lambda x, kind: box.setdefault("i", _press_into_floor(x, kind)))
    i = box["i"]
    js = nl.j[nl.start[i]:nl.start[i + 1]]
    below = js[(kind[js] == ops.WALL) & (np.linalg.norm(x[js] - x[i], axis=1) < 0.01)]
    assert below.size == 1
    excess = (p[below[0]] - p[i]) / (RHO * G * (x[i, -1] - x[below[0], -1]))
    if gap_rate is None:
        assert excess > 10.0, excess  # a repulsion, not only the weight of the gap
    else:
        assert abs(excess - 1.0) < 0.2, excess  # only the hydrostatic extrapolation


@pytest.mark.parametrize("scenario, sets, walls", [
    ("hydrostatic", {}, "neumann"),                          # a liquid: consistent gradient
    ("cargo_dump", {"material": "water"}, "neumann"),
    ("cargo_dump", {}, "poisson"),                           # grains: minimum form
    ("sediment_into_water", {}, "poisson"),                  # water and grains together
    ("droplet", {}, "poisson"),                              # surface tension: minimum form
])
def test_the_wall_rows_follow_the_scenes_gradient_forms(scenario, sets, walls):
    """``ppe_walls="auto"`` (the default, config.wall_rows_for): Neumann rows only where every
    material uses the consistent gradient; the resolved choice is the run's config (summary)."""
    sim = prepare(scenario, sets)[2]
    assert sim.cfg.ppe_walls == walls and sim.ppe.walls == walls


def test_the_wall_rows_can_be_chosen_and_a_bad_choice_is_refused():
    assert prepare("hydrostatic", {"ppe_walls": "poisson"})[2].ppe.walls == "poisson"
    assert prepare("cargo_dump", {"ppe_walls": "neumann"})[2].ppe.walls == "neumann"
    with pytest.raises(InputError) as e:
        prepare("hydrostatic", {"ppe_walls": "dirichlet"})
    assert e.value.field == "ppe_walls" and "neumann" in e.value.message
