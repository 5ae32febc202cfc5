"""Dam break (foundation issue): surge front against the original MPS curve and Martin & Moyce.

Bounds (RMS of Z over T <= 2.8): the issue's own, 0.10 against Koshizuka-Oka and 0.30 against
Martin-Moyce, at the default resolution, in the default lane (about 15 s on 2 cores since the
PPE hierarchy reuse). Measured (2D, C = 0.2), over runs that differ only by the PPE tolerance
(1e-10 to 1e-6) or by round-off, which shows how much of a figure is the realization:

| l0 | particles | vs Koshizuka-Oka MPS | vs Martin-Moyce |
|---|---|---|---|
| 0.15/20 | 800 | 0.135 | 0.185 |
| 0.15/30 | 1,800 | 0.068 to 0.111 | 0.182 to 0.196 |
| 0.15/46 (default) | 4,232 | 0.062 to 0.075 | 0.210 to 0.223 |

The front (the farthest particle) is an extreme statistic: at 0.15/30 one splashing particle
moves it enough that no bound between the spread and the issue's 0.10 can be defended, so the
coarse level is not a test.
"""
import numpy as np
import pytest

from multiphase_mps.run import simulate

T_END = 0.27  # s: T = t sqrt(2 g / a) = 3.09 > 2.8


def front_errors(cells):
    res = simulate("dam_break", {"l0": str(0.15 / cells), "end_time": str(T_END), "frame_dt": "0.1"},
                   out=None, progress=False, log=lambda *a, **k: None)
    assert res.status == "completed"
    return res.metrics


def check(m):
    assert m["T_range"][1] >= 2.8
    assert m["rms_Z_vs_koshizuka_oka_mps"] <= 0.10
    assert m["rms_Z_vs_martin_moyce"] <= 0.30
    Z = np.array(m["front"]["Z"])
    # the front tracker reads the column's face at t = 0 (a check of the metric, whose Z feeds
    # both RMS errors above, not of the flow)
    assert abs(Z[0] - 1.0) < 0.03


def test_dam_break_front_default_resolution():
    check(front_errors(46))


def test_a_very_viscous_dam_break_keeps_its_particles_apart(tmp_path):
    """nu = 0.1 m2/s at l0 = 1 cm: the viscous limit makes the step 5.2 times shorter than the
    Courant step, and the pair stabilisation's cap (3 g per step) then scaled with it, too weak
    against a viscous term that damps most relative velocity every step: by 0.3 s the interior
    had paired up (mean nearest-neighbour distance 0.75 l0, against 0.90 in the inviscid run) and
    its volume was 2 % short. With the cap at the Courant step
    (``Simulation.stabilization_step``), measured at 0.3 s: 0.86 l0 and -0.9 %."""
    from scipy.spatial import cKDTree

    from multiphase_mps.audit import dual_volume, interior, number_density

    mat = tmp_path / "honey.toml"
    mat.write_text('model = "fluid"\n[parameters]\ndensity = { value = 1000.0, unit = "kg/m3" }\n'
                   'kinematic_viscosity = { value = 0.1, unit = "m2/s" }\n')
    res = simulate("dam_break", {"l0": "0.01", "end_time": "0.3", "material": str(mat)}, out=None,
                   progress=False, log=lambda *a, **k: None)
    assert res.status == "completed"
    sim = res.sim
    assert sim.stabilization_step(sim.state.dt) > 5 * sim.state.dt  # the viscous limit binds
    a = sim.state.arrays
    rows = a["kind"] == 0
    x, walls = a["x"][rows], a["x"][a["kind"] == 1]
    n, count = number_density(x, walls, sim.lattice.re, with_count=True)
    inner = interior(x, n, sim.lattice.n0, 3 * 0.01, count=count, count0=sim.lattice.neighbor_count0)
    assert inner.sum() > 200
    d, _ = cKDTree(np.concatenate([x, walls])).query(x[inner], k=2)
    assert d[:, 1].mean() > 0.82 * 0.01
    share = dual_volume(np.concatenate([x, walls]))[: len(x)]
    assert abs(share[inner].mean() / 0.01 ** 2 - 1) < 0.015


def test_the_stabilisation_cap_follows_dt_where_the_courant_step_limits_it():
    """The default dam break: the same step as before the viscous rule, bit for bit."""
    from multiphase_mps.run import prepare

    _m, _p, sim = prepare("dam_break", {})
    assert sim.stabilization_step(sim.state.dt) == sim.state.dt
    assert sim.stabilization_step(0.5 * sim.state.dt) == 0.5 * sim.state.dt
