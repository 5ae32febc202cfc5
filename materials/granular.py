"""Fine grains as a frictional continuum: the paper's friction with accumulated weight.

No viscosity and no surface tension run for grains; they share the one PPE with every other
material (incompressible packing) and add two terms (Kim et al., section 2; method.md section 3
"Granular"), for all granular materials of a scene together:

1. **Accumulated weight** (PREPARE, a whole-scene column sum, paper Eq. 8)

   .. math::  p_{h,i} = \\sum_{j \\text{ above } i,\\ |s_j - s_i| < r_f l_0} \\rho_j g \\quad [N/m^3]

   over the grains of i's *connected* column: the column ends at a gap of more than
   ``1.5 l0``, at a wall, and at a grain that approaches (or leaves) the one under it faster
   than ``sqrt(g l0)`` along their line of centres, so the container's fill, its floor and a
   falling stream do not load the pile under them. (A stream of grains leaving the orifice stays
   dense, so the gap alone does not end its column, and the whole fill loads the pile under the
   mouth: its friction grows until the grains stack into a tower that chokes the mouth. A grain
   resting on another moves with it, at most 0.01 sqrt(g l0) apart in a pile at rest, while a
   stream lands at several sqrt(g l0). A stream that slows onto the pile smoothly still loads
   it: the velocity test ends its column only where the landing is a jump.) Heights and the
   horizontal offset ``s`` are taken along and across gravity. Wall particles get the weight
   above them as well (for the grain-wall pairs of Eq. 9). Computed by links to the nearest
   grain above (neighbour list) and an offline height sweep with a Fenwick tree (2D,
   O(N log N)), or sorted horizontal cells (3D).

2. **Friction** (CORRECT, after the pressure correction, paper Eqs. 7, 9-11), force per unit
   volume on grain i

   .. math::  F_{f,i} = \\sum_j \\tfrac12(\\mu_i+\\mu_j)
              \\left[ |\\rho_j a_{n,j} - \\rho_i a_{n,i}| + p_{s,ij} \\sin\\theta_{ij} \\right] t_{ij},
              \\qquad p_{s,ij} = \\tfrac12 (p_{h,i} + p_{h,j})

   with the inertial bracket only for a pair pressed together, ``a`` the previous step's total
   acceleration (collision impulses excluded), ``sin(theta_ij) = |e_ij . g_hat|`` and ``t_ij``
   opposite to the pair's relative tangential velocity. It acts on the velocity ``u**`` that
   already holds gravity and pressure, so a grain at rest is held by static friction: each
   pair's impulse ``dt |F_f,ij|`` is a budget that may cancel the pair's sliding but never
   reverse it, equal and opposite on the pair, resolved by projected Gauss-Seidel sweeps
   (see ``granular_kernels.friction_sweeps``) so that many contacts cannot overshoot together;
   with ``friction_blocks`` > 1, blocks of grains that share no pair are swept in parallel,
   then the pairs between them (``granular_kernels.friction_blocks``).
   Against a wall particle the grain's ``wall_mu`` applies (default: its own ``mu``).

3. **Drag in a liquid** (EXPLICIT, only when the scene has a fluid and a grain has
   ``grain_diameter`` > 0; method.md section 3 "Drag"): each grain and the fluid mass it claims
   from its neighbours relax towards their common velocity, exactly for the pair (so stable at
   any dt, also where several grains share one fluid particle), with the Richardson-Zaki law
   written as a drag rate
   ``k = (rho_s - rho_f) g / (rho_s w0 (1 - c)^(n - 1))``: ``w0`` of Ferguson & Church (2004)
   for the physical diameter, ``n`` of Rowe (1987), ``c`` the grain share of the neighbourhood.
   The grain's momentum change goes back to those fluid neighbours (momentum conserved). In a
   liquid the accumulated weight counts the buoyant weight ``(rho_j - rho_fluid) g``
   (``drag_kernels``).

**Scaling of mu.** ``paper`` uses the equations as written. Summed over the neighbours of a
lattice, they resist shear on a horizontal plane with ``tau = K mu sigma_n``: per particle column
the pairs crossing the plane give ``K = sum_{o_z<0} |o_z| sin(theta) sqrt(1 - e_x^2)`` over the
lattice offsets ``o`` within ``re`` (``p_h = sigma_n / l0``); K = 4 in 2D and 7.3 in 3D at
``re = 2.1 l0``; against a wall layer (dummies take no part) each offset counts once, K_wall = 3
(2D) and 6.3 (3D) (:func:`shear_neighbour_factors`). That is why the paper's cargo dump at
``mu = 0.1`` stands at about 22 deg. ``coulomb`` divides the friction by these factors so that
``mu`` is the bulk friction coefficient ``tan(phi)`` of a real sand, and (since session 20) takes
the two settings that make every plane hold ``mu sigma_n`` whatever its orientation against the
lattice: the contact overburden (below) and the tent column (:func:`accumulated_weight`: Eq. 8's
step window counts 1.3 grains per row of a lattice tilted against gravity). Measured on the
inclined plane (2D, l0 = 1 cm, mu 0.2, a layer 240 rows long): at rest 2.5 deg below atan(mu),
sliding 2.5 deg above it at 0.37 m/s^2 against Coulomb's 0.44, and, launched at 0.5 m/s on
5 deg, slowing at -1.27 m/s^2 against -1.10 (-1.57 with the step window and Eq. 9 as written).
Its friction follows the vertical column, so on a slope it holds ``mu / cos(alpha)`` of the
normal stress: an infinite layer would yield at ``sin(alpha) = mu`` (23.6 deg at mu 0.4, atan:
21.8). A finite one fails first from its free face, whose thrust is a liquid's (the PPE's
pressure is isotropic): measured at mu 0.4, rest at 21.0 and 21.8 deg, sliding at 22.6 (README, Grains).

**The overburden a pair carries.** Eq. 8 leaves out the grain itself, so on a lattice a grain
with m rows above it has ``p_h = m rho g`` and a pair across the plane under R rows has
``p_s = (R - 1/2) rho g``. The plane holds (R - 1/2)/R of the ``K mu sigma_n`` that the factors
above assume: half under the top row, 3/4 under the next (``benchmarks/friction_capacity.py``).
With ``overburden = "contact"`` each grain adds half of its own weight, ``p_s`` is the weight
above the contact, and every interior plane holds ``K mu sigma_n`` (the top plane 7/8: no
two-row pair reaches over it). Measured (session 15, default cargo dump, mu 0.1, low drop, paper
scaling, 5 s): the packing of seed 1 (jitter 0.05 l0) empties the container (4.2 % left) and
stands at 21.0 deg (15.9 deg as written in session 12; the paper's 22.3), but seeds 0 and 2
choke the mouth (81 and 70 % left, a tower 0.06 to 0.07 m wide at half height). The paper
scaling's default stays Eq. 8 as written; the coulomb scaling's is the contact.

**The PPE's pressure as the normal load** (``overburden = "pressure"``, opt-in; not the paper's
Eq. 8). Eq. 8 is the weight of the column above a grain, a geometric stand-in for the normal
stress that the grain carries; the pressure of the step's PPE is that stress itself, zero in free
fall and at a free surface, and in a resting layer it is the weight above the contact
(``p / l0 = p_h + rho g / 2``, the ``contact`` value) within 10 %
(``tests/scenarios/test_granular_scenarios.py``). With this setting each grain's load in
Eq. 9 is ``max(p, 0) / l0`` [N/m^3]; Eqs. 7, 10 and 11 are unchanged. It is where the two differ
that matters: over an orifice that opens, or at the free face of a collapsing column, the grains
still have the whole column above them (Eq. 8 keeps loading their pairs, a cohesion that a
Coulomb material does not have), while the stress that held them is gone. Measured in session 24
(paper scaling, C = 0.2, one numba thread each):

- the coarse cargo dump (l0 = 1 cm, 4 s), mu 0.1 / 0.2 / 0.3: 3.4 / 17 / 52 % of the fill left in
  the container (as written: 76 % (the mouth chokes), 99 %, 100 % (the fill arches)), piles at
  9.7 / 23.7 / 38.8 deg, at rest;
- the default cargo dump (l0 = 0.2/42 m, 5 s, seed 1 jittered by 0.05 l0), mu 0.1 / 0.2 / 0.3:
  2.0 / 2.9 / 6.0 % left, flanks at 0.2 / 16.5 / 24.2 deg: mu 0.1 spreads flat over the floor
  (seed 0 too, 0.1 deg), mu 0.3 is still settling at 5 s; mu 0.2 over seeds 0 / 1 / 2: 14.4 /
  16.5 / 16.3 deg (mean 15.7), at rest;
- the granular dam break (mu 0.2, l0 = 1 cm): the column collapses into a dune whose face stands
  at 35 deg, its front at 0.37 m at 0.4 s (as written: a vertical face, the front at 0.157 m); at
  the paper's 1,800 grains, 10 s: a dune 0.205 m high with a 24.5 deg face, at rest;
- the lamination (l0 = 1 cm, 4 s): 60 % of the fill stays on the ledges, segregation index 0.29
  against 0.22 for its passive-tracer control, 1.3 laminae per transect against 0.7; at the
  default l0 (5 s) 0.276 against 0.275 and 1.8 against 1.0: no segregation beyond the control.

So the arches and the vertical face come from Eq. 8's load, not from static friction as such.
The angles rise with mu, but each falls by 7 to 15 deg from l0 = 1 cm to the default l0, and at
mu 0.1 nothing is left standing; in the settled dump's pile the pressure is about 0.8 of the
weight above the contact (the median over its interior), since the Poisson wall rows of
a granular scene lose flux up the side walls and static friction carries part of the weight.
The paper's scaling keeps Eq. 8 as written by default.

Parameters
----------
density : float
    [kg/m^3], (0, 100000].
mu : float
    Friction coefficient [-], [0, 10].
wall_mu : float or None
    Grain-wall friction coefficient [-], [0, 10]; ``None``: the grain's ``mu``.
r_f : float
    Half-width of the accumulated-weight column [l0], (0, 1]; the paper's 0.65. Above 1 the
    window would take in the next lattice column.
scaling : str
    ``paper`` (default) or ``coulomb``.
overburden : str or None
    ``above``: Eq. 9 averages the p_h of Eq. 8, the weight of the grains above each grain, as the
    paper writes it. ``contact``: each grain adds half of its own (buoyant) weight, so that the
    pair carries the overburden at the contact between the two (see above). ``pressure``: the
    load is the step's PPE pressure, ``max(p, 0) / l0`` (see above; dry grains only: in a scene
    with a fluid the shared pressure includes the liquid's, not the grains' effective stress, and
    the setting is refused). None (default): the scaling's (``SCALING_DEFAULTS``: above for paper,
    contact for coulomb).
column : str or None
    The accumulated-weight column: ``step``, Eq. 8 as written (``|s| < r_f l0``), or ``tent``,
    weights ``1 - |s|/l0`` that count one grain per row in any arrangement
    (:func:`accumulated_weight`). None (default): the scaling's (step for paper, tent for
    coulomb).
friction_sweeps : int
    Largest number of Gauss-Seidel sweeps per step, [1, 10000].
friction_blocks : int
    Blocks of grains (strips of space) whose pairs the sweeps update in parallel, then the pairs
    between blocks, [1, 64]; 1 (default): one sequential sweep in pair order. Any value is a
    Gauss-Seidel sweep in another pair order, the same on any thread count; where the sweeps end
    at their cap (a flowing dump) the order changes the realization: with 2, the default cargo
    dump's seed 0 chokes its orifice where the pair order of 1 empties it (docs/speed.md).
grain_diameter : float
    Physical grain diameter d_g [m], [0, 0.1], for the drag in a liquid; 0 (default): no drag.
collision_distance, restitution
    The collision model's ``a`` [l0] and ``b``; grains use the paper's 0.97 and 0.2.

References
----------
Kim K.S., Kim M.H., Jang H., Cho H. (2018), Comput. Model. Eng. Sci., the source paper: Eqs. 7-11.
Richardson J.F., Zaki W.N. (1954), Trans. Inst. Chem. Eng. 32:35-53.
Ferguson R.I., Church M. (2004), J. Sediment. Res. 74:933-937.
Rowe P.N. (1987), Chem. Eng. Sci. 42:2795-2796.
Jean M. (1999), The non-smooth contact dynamics method, Comput. Methods Appl. Mech. Engrg.
177:235-257 (projected Gauss-Seidel for frictional contact impulses).
"""
from __future__ import annotations

import itertools
from types import MappingProxyType

import numpy as np

from multiphase_mps.errors import InputError
from multiphase_mps.material import MaterialModel, SceneInfo
from multiphase_mps.params import Parameter
from multiphase_mps.periodic import wrap
from multiphase_mps.terms import FieldSpec, Form, Stage, Term

from . import drag_kernels as dk
from . import granular_kernels as gk

COLUMN_GAP = 1.5  # [l0] a larger gap in a column ends it (method.md section 3)
#: [sqrt(g l0)] a grain approaching or leaving the one under it faster than this is landing or
#: falling, not resting on it, and ends its column: sqrt(g l0) is the speed a grain gains falling
#: half its own size, a hundred times the rest criterion of a pile (0.01 sqrt(g l0))
COLUMN_CONTACT_SPEED = 1.0
#: [l0] the tent column reaches this far above its connected column's top: the chain of links
#: climbs to the lowest grain of the top row on a tilted surface (the nearest grain above is
#: the lowest one), whose row neighbours within the tent lie higher; without the margin the
#: base of the 10-row layer tilted by 5 deg counted 8.25 rows instead of 9.04
TENT_TOP_MARGIN = 0.5
#: the grain-wall friction factor of a scene whose walls all leave ``WallBlock.friction`` unset
NO_FACTORS = np.zeros(0)


#: the pair loads of Eq. 9 a material may choose (``overburden``; module docstring)
OVERBURDENS = ("above", "contact", "pressure")

#: what ``overburden`` and ``column`` are where a material leaves them unset: the paper's Eqs. 8
#: and 9 as written for ``paper``; for ``coulomb``, whose promise is ``mu sigma_n`` on every
#: plane, the overburden at the contact and the tent column (module docstring)
SCALING_DEFAULTS = MappingProxyType({
    "paper": MappingProxyType({"overburden": "above", "column": "step"}),
    "coulomb": MappingProxyType({"overburden": "contact", "column": "tent"}),
})


def shear_neighbour_factors(dim: int, re_factor: float = 2.1) -> tuple[float, float]:
    """(K_bulk, K_wall): shear resistance of a lattice per ``mu sigma_n`` (module docstring).

    A horizontal plane sheared along x: a pair with unit normal ``e`` above/below the plane
    resists with ``mu p_s sin(theta) sqrt(1 - e_x^2)`` per unit volume (the x-part of the unit
    vector opposite to the tangential relative velocity); a bulk pair spanning ``|o_z|`` rows
    crosses ``|o_z|`` planes, a grain-wall pair crosses the wall face once.
    """
    reach = int(np.ceil(re_factor))
    k_bulk = k_wall = 0.0
    for o in itertools.product(range(-reach, reach + 1), repeat=dim):
        o = np.array(o, float)
        r = float(np.linalg.norm(o))
        if r == 0.0 or r >= re_factor or o[-1] >= 0:
            continue
        e = o / r
        f = abs(e[-1]) * np.sqrt(max(1.0 - e[0] ** 2, 0.0))
        k_bulk += abs(o[-1]) * f
        k_wall += f
    return k_bulk, k_wall


def _frame(g_hat: np.ndarray) -> np.ndarray:
    """Orthonormal horizontal axes (rows) normal to gravity."""
    dim = g_hat.shape[0]
    if dim == 2:
        return np.array([[-g_hat[1], g_hat[0]]])
    a = np.array([1.0, 0.0, 0.0]) if abs(g_hat[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = a - (a @ g_hat) * g_hat
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(g_hat, t1)
    return np.stack([t1, t2])


def accumulated_weight(x, kind, mat, is_granular_mat, weight_of_mat, start, nbr, gravity, l0, r_f, out,
                       ambient_density=None, v=None, column="step", period=None, origin=None):
    """Fill ``out`` with p_h [N/m^3] for grains and wall particles (0 elsewhere); paper Eq. 8.

    ``v`` [m/s]: the velocities, for the contact test of the column links
    (:data:`COLUMN_CONTACT_SPEED`); None treats every particle as at rest.

    ``column``: ``step``, Eq. 8 as written, every grain of the connected column with
    ``|s_j - s_i| < r_f l0``; ``tent``, each such grain within ``|s_j - s_i| < l0`` weighted by
    ``1 - |s_j - s_i| / l0`` (3D: the product over both horizontal axes), up to half a row above
    the column's top (:data:`TENT_TOP_MARGIN`). The step window holds one grain per row only on a
    lattice aligned with gravity; on a lattice tilted against it, and on average in any other
    arrangement, it holds ``2 r_f = 1.3`` (measured: 12 grains above the base grain of a 10-row
    layer tilted by 5 or 11 deg, 9 on a level floor). The tent weights sum to one per row at any
    horizontal offset, so the tent column is ``(R - z)/cos(alpha)`` rows on that tilted layer,
    the vertical overburden of the continuum. The links of the connected column keep the
    ``r_f`` window in both cases.

    ``ambient_density`` [kg/m^3] per particle (0 where no liquid is near): an immersed grain
    weighs ``(rho_j - rho_fluid) g`` (method.md section 3, buoyant weight).

    ``period``, ``origin``: a periodic scene's per-axis period and domain corner
    (:mod:`multiphase_mps.periodic`). The links then take each pair at its nearest image, a
    column's height is summed link by link, and the window sums read the grains wrapped into the
    domain together with their copies one period away, so that a column crossing a seam counts
    the grains beyond it.
    """
    g = float(np.linalg.norm(gravity))
    g_hat = gravity / g
    frame = _frame(g_hat)
    if period is not None:  # heights and offsets of the wrapped positions; links by nearest image
        x = wrap(x, origin, period)[0]
    h = np.ascontiguousarray(-(x @ g_hat))
    s = np.ascontiguousarray(x @ frame.T)
    is_grain = (kind == gk.MATERIAL) & is_granular_mat[mat]
    r_window = r_f * l0
    up = np.empty(x.shape[0], dtype=np.int64)
    rise = np.empty(x.shape[0])
    if v is None:
        v = np.zeros_like(x)
    gk.column_links(h, s, x, v, kind, is_grain, start, nbr, r_window, COLUMN_GAP * l0,
                    COLUMN_CONTACT_SPEED * np.sqrt(g * l0), up, rise, g_hat, frame, period)
    query = np.flatnonzero(is_grain | (kind == gk.WALL))
    if period is None:
        top = np.array(h)  # heights of the column tops; only grains and walls are used
        order = query[np.argsort(-h[query], kind="stable")]
        gk.column_tops(h, up, order, top)
    else:
        # the column's height above each particle, link by link: a wrapped height jumps by a
        # period's projection at a seam, so neither the order by height nor a top's own height
        # can be used
        above = np.zeros(x.shape[0])
        gk.column_heights(up, rise, above)
        # a top summed link by link lands on the top grain's own height only to round-off, and
        # the window includes the grain at its top: a margin of 1e-9 l0 keeps it in
        top = h + above + 1e-9 * l0
    src = np.flatnonzero(is_grain)
    w = weight_of_mat[mat[src]]
    if ambient_density is not None:
        w = w - g * ambient_density[src]
    src_s, src_h = s[src], h[src]
    if period is not None and len(src):
        # every grain also as many periods away across each periodic axis as a column can lean
        # across: under a tilted gravity a column runs along g_hat and drifts sideways by its
        # height times the tilt, which may span several periods of a short, deep layer
        height = float(x[src, -1].max() - x[src, -1].min()) + 2.0 * l0
        for ax in np.flatnonzero(period > 0.0):
            lean = height * abs(g_hat[ax]) / max(abs(g_hat[-1]), 1e-12)
            reach = 1 + int(np.ceil(lean / period[ax]))
            shift = np.zeros(x.shape[1])
            shift[ax] = period[ax]
            ds, dh = frame @ shift, -(shift @ g_hat)
            ks = [0] + [sign * k for k in range(1, reach + 1) for sign in (1, -1)]
            src_s = np.concatenate([src_s + k * ds for k in ks])
            src_h = np.concatenate([src_h + k * dh for k in ks])
            w = np.concatenate([w] * len(ks))
    vals = np.empty(query.shape[0])
    tent = column == "tent"
    half_width = l0 if tent else r_window
    top_q = top[query] + TENT_TOP_MARGIN * l0 if tent else top[query]
    if x.shape[1] == 2:
        gk.window_sums_2d(np.ascontiguousarray(src_s[:, 0]), np.ascontiguousarray(src_h), w,
                          np.ascontiguousarray(s[query, 0]), h[query], top_q, half_width, vals, tent)
    else:
        gk.window_sums_3d(np.ascontiguousarray(src_s), np.ascontiguousarray(src_h), w,
                          np.ascontiguousarray(s[query]), h[query], top_q, half_width, vals, tent)
    out[:] = 0.0
    out[query] = vals


class Granular(MaterialModel):
    """Fine grains as a frictional continuum (see the module docstring)."""

    model = "granular"
    kind = "granular"
    description = "fine grains: friction with accumulated weight (paper Eqs. 7-11), static friction"
    #: its pair kernels take ``ctx.period`` (the column links' and the friction budget's; the
    #: drag reads only the neighbour list's weights)
    periodic_ready = True
    parameters = (
        Parameter("density", 1000.0, "kg/m3", "mass density of the grain packing", lo=0.0,
                  lo_open=True, hi=1e5),
        Parameter("mu", 0.2, "", "friction coefficient between grains", lo=0.0, hi=10.0),
        Parameter("wall_mu", None, "", "grain-wall friction coefficient (none: mu)", lo=0.0,
                  hi=10.0, optional=True),
        Parameter("r_f", 0.65, "l0", "half-width of the accumulated-weight column (paper 0.65)",
                  lo=0.0, lo_open=True, hi=1.0),
        Parameter("scaling", "paper", "", "paper: Eqs. 7-11 as written; coulomb: mu is the bulk "
                  "friction tan(phi)", type=str, choices=("paper", "coulomb")),
        Parameter("overburden", None, "", "pair value of Eq. 9: above (the grains above each "
                  "grain, Eq. 8 as written), contact (plus half of each grain's own weight) or "
                  "pressure (the step's PPE pressure / l0, dry grains only; not the paper's); "
                  "none: the scaling's (paper: above, coulomb: contact)",
                  type=str, choices=OVERBURDENS, optional=True),
        Parameter("column", None, "", "weights of the accumulated-weight column: step (Eq. 8 as "
                  "written, |s| < r_f l0) or tent (1 - |s|/l0, one grain per row in any "
                  "arrangement); none: the scaling's (paper: step, coulomb: tent)",
                  type=str, choices=("step", "tent"), optional=True),
        Parameter("friction_sweeps", 100, "", "largest number of Gauss-Seidel friction sweeps per step",
                  type=int, lo=1, hi=10000),
        Parameter("friction_blocks", 1, "", "blocks of grains whose friction pairs are swept in "
                  "parallel (1: one sequential sweep in pair order)", type=int, lo=1, hi=64),
        Parameter("grain_diameter", 0.0, "m", "physical grain diameter d_g for the drag in a liquid "
                  "(0: no drag)", lo=0.0, hi=0.1),
    )
    collision_defaults = MappingProxyType({"collision_distance": 0.97, "restitution": 0.2})
    #: repulsive pair terms only (multiphase_mps.pressure_gradient): a resting layer of grains
    #: held by friction needs no neutrality to shear, and with the consistent form the coulomb
    #: mu 0.2 layer 2.5 deg below atan(mu) crept (p99 speed 3.2 mm/s against the 0.01 sqrt(g l0)
    #: bound of 3.1 mm/s, tests/scenarios/test_granular_scenarios.py)
    pressure_gradient = "minimum"
    mixing = MappingProxyType({
        "mu": "arithmetic mean (mu_i + mu_j)/2 between grains (paper Eq. 7); wall_mu of the grain "
              "against a wall; no friction against a fluid",
        "r_f": "the scene's first granular material's value for the column sum",
        "column": "the scene's first granular material's column (step or tent) for the column sum",
        "grain_diameter": "drag against the weighted mean of the fluid neighbours (velocity, density, "
                          "viscosity); its reaction goes back to those fluid particles",
        "collision": "arithmetic mean of a and b; the material's own against a wall",
    })

    @property
    def wall_mu(self) -> float:
        v = self.values["wall_mu"]
        return float(self.values["mu"] if v is None else v)

    @property
    def overburden(self) -> str:
        """The pair value of Eq. 9 in use: the parameter, or the scaling's (``SCALING_DEFAULTS``)."""
        return self.values["overburden"] or SCALING_DEFAULTS[self.values["scaling"]]["overburden"]

    @property
    def column(self) -> str:
        """The accumulated-weight column in use: the parameter, or the scaling's."""
        return self.values["column"] or SCALING_DEFAULTS[self.values["scaling"]]["column"]

    def fields(self):
        return {"accumulated_weight": FieldSpec(
            "accumulated_weight", 1, doc="p_h, weight of the connected column above [N/m3] (paper Eq. 8)")}

    def terms(self, scene: SceneInfo):
        grains = scene.names_of_kind("granular")
        if self.name != grains[0]:
            return []  # the scene's first granular material runs the shared passes for all grains
        mats = tuple(m for m in scene.materials if m.kind == "granular")
        if len({m.values["scaling"] for m in mats}) > 1:
            raise InputError(f"materials.{self.name}.scaling",
                             "all granular materials of a scene must use the same scaling")
        r_f = float(self.values["r_f"])
        sweeps = int(max(m.values["friction_sweeps"] for m in mats))
        blocks = int(max(m.values["friction_blocks"] for m in mats))
        if self.values["scaling"] == "coulomb":
            k_bulk, k_wall = shear_neighbour_factors(scene.dim)
        else:
            k_bulk = k_wall = 1.0

        def granular_mask(ctx):
            return np.array([n in grains for n in ctx.material_names] + [False])

        fluids = scene.names_of_kind("fluid")
        # the grains' fluid surroundings at x^n, found once per step by the weight pass (PREPARE)
        # and read by the drag (EXPLICIT, same step, same neighbour list and velocities)
        surroundings = {}
        contact = tuple(m.name for m in mats if m.overburden == "contact")
        # the load of Eq. 9 from the PPE's pressure (overburden = "pressure"): a choice for the whole
        # scene, grains and walls alike, and for dry grains only
        by_pressure = [m.overburden == "pressure" for m in mats]
        if any(by_pressure) and not all(by_pressure):
            raise InputError(f"materials.{mats[by_pressure.index(True)].name}.overburden",
                             "got 'pressure': all granular materials of a scene must then use it "
                             "(the walls' load is the pressure too)")
        if any(by_pressure) and fluids:
            raise InputError(f"materials.{mats[0].name}.overburden",
                             "got 'pressure': in a scene with a fluid the shared PPE pressure "
                             "includes the liquid's, not the grains' effective stress; allowed "
                             "here: above or contact")
        by_pressure = all(by_pressure)
        column = self.column
        # per-particle buffers kept between steps (no allocation per step), by name
        buffers = {}

        def buffer(name, n):
            """The buffer ``name`` of ``n`` values, zero when (re)allocated."""
            buf = buffers.get(name)
            if buf is None or buf.shape[0] != n:
                buf = buffers[name] = np.zeros(n)
            return buf

        def half_weights(n):
            """Half of each grain's own (buoyant) weight where its material counts the overburden
            at the contact, else zero; written by the weight pass, read by the friction (CORRECT)
            of the same step."""
            return buffer("half", n)

        def pressure_load(ctx):
            """Every particle's load of Eq. 9 [N/m^3] under ``overburden = "pressure"``:
            ``max(p, 0) / l0``, this step's PPE pressure (a wall's too, in place of the weight
            above it). ``half`` stays zero (``contact`` only)."""
            buf = buffer("load", len(ctx.x))
            np.maximum(ctx.p, 0.0, out=buf)
            buf /= ctx.lattice.l0
            return buf

        def weight_run(ctx):
            g = float(np.linalg.norm(ctx.gravity))
            weight = ctx.table("density") * g
            nbr = ctx.nbr
            ambient = None
            if fluids:  # immersed grains weigh their buoyant weight
                surroundings.update(self._surroundings(ctx, grains, fluids))
                ambient = surroundings["rho_fluid"]
            accumulated_weight(ctx.x, ctx.kind, ctx.mat, granular_mask(ctx), weight, nbr.start,
                               nbr.j, ctx.gravity, ctx.lattice.l0, r_f, ctx.accumulated_weight, ambient,
                               v=ctx.v, column=column, period=ctx.period, origin=ctx.origin)
            if contact:
                half = half_weights(len(ctx.x))
                half[:] = 0.0
                for name in contact:
                    rows = ctx.indices(name)
                    w = weight[ctx.mat[rows]]
                    if ambient is not None:
                        w = w - g * ambient[rows]
                    half[rows] = 0.5 * w

        def friction_run(ctx):
            nbr = ctx.nbr
            dest = np.concatenate([ctx.indices(n) for n in grains])
            cap = int(nbr.start[-1])
            # unsigned: numba wraps a negative signed index around (a compare and a select on
            # every v[i], v[j] of the sweeps)
            pi = np.empty(cap, dtype=np.uint32)
            pj = np.empty(cap, dtype=np.uint32)
            npairs = gk.friction_pairs(dest, ctx.kind, ctx.mat, granular_mask(ctx), nbr.start, nbr.j,
                                       pi, pj)
            # blocks of pairs that share no grain, swept in parallel (friction_blocks)
            bounds = (gk.friction_blocks(pi, pj, npairs, ctx.kind, dest, blocks) if blocks > 1
                      else None)
            normal = np.empty((npairs, ctx.x.shape[1]))
            budget = np.empty(npairs)
            g = float(np.linalg.norm(ctx.gravity))
            mu = ctx.table("mu")
            wall_mu = np.array([m.wall_mu if m.kind == "granular" else 0.0
                                for m in ctx._tables["__materials__"].values()] + [0.0])
            # filled by this step's weight pass; zero for Eq. 9 as written
            half = half_weights(len(ctx.x))
            load = pressure_load(ctx) if by_pressure else ctx.accumulated_weight
            gk.friction_budget(pi, pj, npairs, ctx.x, ctx.rho, ctx.kind, ctx.mat, ctx.acc_last,
                               load, half, mu, wall_mu, k_bulk, k_wall, ctx.gravity / g,
                               ctx.dt, normal, budget, ctx.arrays.get("wall_friction", NO_FACTORS),
                               ctx.period)
            keys = np.empty(npairs, dtype=np.int64)
            sign = np.empty(npairs)
            gk.pair_keys(pi, pj, npairs, ctx.id, keys, sign)
            lam = np.empty((npairs, ctx.x.shape[1]))
            store = ctx.store
            old_keys = store.get("granular.friction.keys", np.zeros(0, dtype=np.int64))
            old_lam = store.get("granular.friction.impulse", np.zeros((0, ctx.x.shape[1])))
            # one sort of the keys serves the warm start's merge and the stored, sorted impulses
            order = np.argsort(keys)
            gk.warm_start(keys, order, sign, npairs, old_keys, old_lam, pi, pj, ctx.v, ctx.rho,
                          ctx.kind, normal, budget, lam)
            # stop when a sweep changes no velocity by more than 5 % of one step of gravity
            # (for a pile at rest: 0.3 mm/s at l0 = 1 cm, a tenth of the rest criterion)
            gk.friction_sweeps(pi, pj, npairs, ctx.v, ctx.rho, ctx.kind, normal, budget, lam,
                               sweeps, 5e-2 * g * ctx.dt, bounds)
            store["granular.friction.keys"] = keys[order]
            store["granular.friction.impulse"] = lam[order] * sign[order, None]

        params = {"mu": {m.name: m.values["mu"] for m in mats},
                  "wall_mu": {m.name: m.wall_mu for m in mats},
                  "r_f": r_f, "scaling": self.values["scaling"], "K_bulk": k_bulk, "K_wall": k_wall,
                  "overburden": {m.name: m.overburden for m in mats}, "column": column}
        if by_pressure:  # no column sum: its window and column do not apply
            del params["r_f"], params["column"]
        terms = []
        drag_on = bool(fluids) and any(m.values["grain_diameter"] > 0 for m in mats)
        if drag_on:
            def drag_run(ctx):
                sur = surroundings
                g = float(np.linalg.norm(ctx.gravity))
                dest = np.concatenate([ctx.indices(n) for n in grains])
                fluid_rows = np.concatenate([ctx.indices(n) for n in fluids])
                nbr = ctx.nbr
                is_grain, is_fluid = sur["is_grain"], sur["is_fluid"]
                claims = np.zeros(len(ctx.v))
                mass = np.zeros(len(ctx.v))
                dk.fluid_claims(fluid_rows, ctx.mat, ctx.kind, is_grain, nbr.start, nbr.j, nbr.w,
                                sur["wsum"], claims)
                dk.claimed_fluid_mass(dest, ctx.inv_mass, ctx.mat, ctx.kind, is_fluid, nbr.start,
                                      nbr.j, nbr.w, sur["wsum"], claims, mass)
                dv = np.zeros_like(ctx.v)
                dk.drag_on_grains(dest, ctx.v, ctx.rho, ctx.inv_mass, ctx.mat,
                                  ctx.table("grain_diameter"), g, ctx.dt, sur["wsum"],
                                  sur["u_fluid"], sur["rho_fluid"], sur["nu_fluid"], sur["conc"],
                                  mass, ctx.acc, dv)
                dk.drag_reaction_on_fluid(fluid_rows, ctx.inv_mass, ctx.mat, ctx.kind, is_grain,
                                          nbr.start, nbr.j, nbr.w, sur["wsum"], claims, mass, dv,
                                          ctx.dt, ctx.acc)

            terms.append(Term(
                key="granular.drag", stage=Stage.EXPLICIT, material=self.name, group=grains + fluids,
                run=drag_run, sources=grains + fluids, form=Form.PAIR, reads=("v", "x"),
                writes=("acc",), doc="Richardson-Zaki drag from the slip to the fluid neighbours, "
                "exact relaxation; reaction on the fluid",
                parameters={"grain_diameter": {m.name: m.values["grain_diameter"] for m in mats}}))
        friction = Term(key="granular.friction", stage=Stage.CORRECT, material=self.name,
                        group=grains, run=friction_run, sources=grains + ("wall",), form=Form.PAIR,
                        reads=("v", "acc_last", "p" if by_pressure else "accumulated_weight"),
                        writes=("v",), doc="static friction of Eqs. 7, 9-11 on u**, projected "
                        "Gauss-Seidel" + (", the PPE's pressure as the load" if by_pressure else ""),
                        parameters=params)
        if by_pressure:
            # the friction's load is the PPE's pressure and no drag runs (dry grains only), so
            # nothing reads the column sum: it is not computed
            return [friction] + terms
        return [
            Term(key="granular.accumulated_weight", stage=Stage.PREPARE, material=self.name,
                 group=grains, run=weight_run, sources=grains + ("wall",), form=Form.SCENE,
                 reads=("x", "v"), writes=("accumulated_weight",),
                 doc="p_h: column sum of rho g over the connected column above (Eq. 8)",
                 parameters={"r_f": r_f, "column_gap_l0": COLUMN_GAP,
                             "column_contact_speed_sqrt_g_l0": COLUMN_CONTACT_SPEED}),
            friction,
        ] + terms

    @staticmethod
    def _surroundings(ctx, grains, fluids) -> dict:
        """Fluid neighbourhood of every grain (:func:`drag_kernels.fluid_surroundings`)."""
        n, dim = ctx.x.shape
        names = ctx.material_names
        is_fluid = np.array([m in fluids for m in names] + [False])
        is_grain = np.array([m in grains for m in names] + [False])
        out = {"wsum": np.zeros(n), "u_fluid": np.zeros((n, dim)), "rho_fluid": np.zeros(n),
               "nu_fluid": np.zeros(n), "conc": np.zeros(n), "is_fluid": is_fluid, "is_grain": is_grain}
        dest = np.concatenate([ctx.indices(m) for m in grains])
        nbr = ctx.nbr
        dk.fluid_surroundings(dest, ctx.v, ctx.rho, ctx.mat, ctx.kind, is_fluid, is_grain,
                              ctx.table("kinematic_viscosity"), nbr.start, nbr.j, nbr.w,
                              out["wsum"], out["u_fluid"], out["rho_fluid"], out["nu_fluid"],
                              out["conc"])
        return out
