"""The paper's dumping apparatus: a container over a tank floor, its bottom opening released at t = 0.

Shared by ``cargo_dump`` (one material), ``lamination`` (three grain populations) and
``liquid_layering`` (three liquids). The paper does not give the container's shape (its Fig. 4
is missing); the defaults are method.md section 4's reading, every dimension a parameter:

- tank: floor at z = 0, side walls at x = +-tank_width/2 (1.0 m inner width), no lid;
- container: inner width 0.20 m, its floor at ``drop_height`` above the tank floor; walls
  four particles thick with PPE layers on both faces (material meets them inside and out);
- opening: a central orifice ``|x| < opening_width/2`` (0.06 m) in the container floor, snapped
  to whole cells, closed by a gate removed at t = 0; the ledges beside it stay;
- fill: the container filled to ``fill_height`` (0.34 m) above its floor: 0.068 m^2, and at the
  default l0 = 0.2/42 m (4.76 mm) 42 x 71 = 2,982 particles (the paper: 2,938).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, WallBlock, param
from multiphase_mps.geometry import block, jitter, solid_lattice
from multiphase_mps.operators import MATERIAL

from mps_scenarios.common import domain_around, fall_velocity, require_resolution, tank_walls

WALL_CELLS = 4  # container walls: PPE layer, two dummy layers, PPE layer


@dataclass(frozen=True)
class ApparatusParams(RunParams):
    l0: float = param(0.2 / 42, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(5.0, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    drop_height: float = param(0.17, "m", "height of the container floor above the tank floor",
                               lo=0.0, lo_open=True, hi=100.0)
    fill_height: float = param(0.34, "m", "height of the fill above the container floor", lo=0.0,
                               lo_open=True, hi=100.0)
    container_width: float = param(0.20, "m", "inner width of the container", lo=0.0, lo_open=True, hi=100.0)
    opening_width: float = param(0.06, "m", "width of the central opening in the container floor",
                                 lo=0.0, lo_open=True, hi=100.0)
    tank_width: float = param(1.0, "m", "inner width of the tank", lo=0.0, lo_open=True, hi=1000.0)
    tank_height: float = param(0.3, "m", "height of the tank walls", lo=0.0, lo_open=True, hi=1000.0)
    depth: float = param(0.1, "m", "depth of tank and container (3D only)", lo=0.0, lo_open=True, hi=100.0,
                         dims=(3,))

    def resolution_checks(self) -> list[tuple[float, str, int]]:
        """What l0 must resolve: ``(length [m], what, least particles across it)``."""
        checks = [(self.opening_width, "opening", 4), (self.container_width, "container", 8)]
        if self.dim == 3:
            checks.append((self.depth, "tank depth", 8))
        return checks

    def __post_init__(self):
        super().__post_init__()
        if self.opening_width >= self.container_width:
            raise InputError("opening_width", f"got {self.opening_width:g} m: allowed (0, "
                             f"{self.container_width:g}) m (narrower than the container)")
        # l0 before the checks below that depend on it: too coarse an l0 made the container's
        # walls too thick to fit the tank, and the error blamed container_width, a default
        first, *more = self.resolution_checks()
        require_resolution(self.l0, *first, *more)
        wall = WALL_CELLS * self.l0
        if self.container_width + 2 * wall >= self.tank_width:
            raise InputError("container_width", f"got {self.container_width:g} m: allowed (0, "
                             f"{self.tank_width - 2 * wall:g}) m (the container must fit in the tank)")
        if self.drop_height <= wall:
            raise InputError("drop_height", f"got {self.drop_height:g} m: allowed ({wall:g}, 100] m "
                             f"(above the container floor's thickness)")


def _container(p: ApparatusParams, dim: int):
    """Wall particles of the container (sides and ledges) and of the gate in its floor."""
    l0, W, t = p.l0, p.container_width / 2, WALL_CELLS * p.l0
    z0 = p.drop_height
    top = z0 + p.fill_height + 3 * l0
    y = [(0.0, p.depth)] if dim == 3 else []

    def box(x_lo, x_hi, z_lo, z_hi):
        lo = [x_lo] + [a for a, _ in y] + [z_lo]
        hi = [x_hi] + [b for _, b in y] + [z_hi]
        return np.array(lo), np.array(hi)

    # the lattice of the fill: x = -W + (k + 1/2) l0, z = z0 + (m + 1/2) l0
    origin = np.array([-W] + [0.0] * (dim - 2) + [z0])
    # snap the opening to whole cells, symmetric about the centre
    half_cells = max(int(round(p.opening_width / 2 / l0)), 1)
    o = half_cells * l0
    sides = [box(-W - t, -W, z0 - t, top), box(W, W + t, z0 - t, top)]
    ledges = [box(-W, -o, z0 - t, z0), box(o, W, z0 - t, z0)]
    gate = [box(-o, o, z0 - t, z0)]
    xw, kw = solid_lattice(sides + ledges, origin, l0)
    # the gate's kinds are those of the whole floor (PPE layers on its two faces only), the
    # ledges' those of the floor without the gate (their ends at the opening are PPE layers)
    xg, kg = solid_lattice(gate, origin, l0, kind_boxes=sides + ledges + gate)
    return (xw, kw, sides + ledges), (xg, kg, gate), 2 * o


def fill_lattice(p: ApparatusParams) -> np.ndarray:
    """Positions of the fill (the container's inside up to ``fill_height``), jittered by seed."""
    dim = p.dim
    W = p.container_width / 2
    f_lo = np.array([-W] + ([0.0] if dim == 3 else []) + [p.drop_height])
    f_hi = np.array([W] + ([p.depth] if dim == 3 else []) + [p.drop_height + p.fill_height])
    return jitter(block(f_lo, f_hi, p.l0), p.jitter * p.l0, p.seed)


def layer_index(x: np.ndarray, p: ApparatusParams, layers: int) -> np.ndarray:
    """Index (0 at the bottom) of the horizontal fill layer of equal thickness holding each point."""
    k = ((x[:, -1] - p.drop_height) / (p.fill_height / layers)).astype(np.int64)
    return np.clip(k, 0, layers - 1)


def layered_fill(p: ApparatusParams, materials, layers: int) -> list[ParticleBlock]:
    """The fill cut into ``layers`` layers of equal thickness, layer k (0 at the bottom) holding
    material k mod (number of materials)."""
    x = fill_lattice(p)
    k = layer_index(x, p, layers) % len(materials)
    return [ParticleBlock(m.name, x[k == q], f"layers of {m.name}") for q, m in enumerate(materials)
            if np.any(k == q)]


def in_container(x: np.ndarray, p: ApparatusParams) -> np.ndarray:
    """Mask of the points inside the container (above its floor, between its side walls)."""
    return (x[:, -1] > p.drop_height) & (np.abs(x[:, 0]) < p.container_width / 2)


def below_container(x: np.ndarray, p: ApparatusParams) -> np.ndarray:
    """Mask of the points under the container floor (the stream and the pile)."""
    return x[:, -1] < p.drop_height - WALL_CELLS * p.l0


def pile_and_flight(sim, p: ApparatusParams) -> tuple[np.ndarray, np.ndarray]:
    """Masks over the material particles (in array order): in the pile, and still in flight.

    Both lie under the container floor; a particle with fewer than a quarter of the interior
    neighbour count is not part of a packing (it is in the air, or a lone splash).
    """
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    below = below_container(a["x"][rows], p)
    touching = a["neighbor_count"][rows] >= 0.25 * sim.lattice.neighbor_count0
    return below & touching, below & ~touching


def build_apparatus(p: ApparatusParams, name: str, materials, blocks: list[ParticleBlock],
                    probes=(), info=None) -> Scene:
    """The scene of the apparatus holding ``blocks`` (which fill the container) of ``materials``."""
    dim = p.dim
    l0 = p.l0
    half = p.tank_width / 2
    lo = np.array([-half] + ([0.0] if dim == 3 else []) + [0.0])
    hi = np.array([half] + ([p.depth] if dim == 3 else []) + [p.tank_height])
    (xw, kw, wsolids), (xg, kg, gsolids), opening = _container(p, dim)
    container = WallBlock("container", xw, kw, solids=wsolids)
    gate = WallBlock("gate", xg, kg, solids=gsolids, remove_at=0.0)
    top = p.drop_height + p.fill_height
    dom_hi = hi.copy()
    dom_hi[-1] = max(hi[-1], top + 4 * l0)
    fall = top  # the highest particle falls from the top of the fill to the floor

    def count_in_container(sim):
        a = sim.state.arrays
        r = a["kind"] == MATERIAL
        return float(np.sum(in_container(a["x"][r], p)))

    return Scene(
        name=name, dim=dim, l0=l0, materials=list(materials), blocks=blocks,
        walls=[tank_walls(lo, hi, l0), container, gate],
        domain=domain_around(lo, dom_hi, l0, headroom=4 * l0), escape_above=float(hi[-1]),
        velocity_scale=fall_velocity(fall),
        velocity_scale_basis=f"sqrt(2 g H), H = top of the fill {fall:g} m above the floor",
        probes=[Probe("in_container", count_in_container, every=0.05), *probes],
        info={"opening": opening, "container_half_width": p.container_width / 2,
              "tank_half_width": half, **(info or {})},
    )


def container_history(result) -> dict:
    """The probe's count of particles left in the container against time."""
    t, n_in = result.probes.get("in_container", (np.zeros(0), np.zeros(0)))
    return {"t": list(map(float, t)), "count": list(map(float, n_in))}
