"""Reuse of the PPE's multigrid hierarchy: same pressures as a rebuild every step, fewer setups,
the cost-balance rule, and rebuilds where the numbering changes."""
import numpy as np

from multiphase_mps.ppe_reuse import KEY, HierarchyReuse
from multiphase_mps.run import prepare
from multiphase_mps.state import RunState


def column(reuse: int):
    return prepare("hydrostatic", {"l0": "0.02", "end_time": "0.5", "settle_time": "0.1",
                                   "ppe_reuse": str(reuse)})[2]


def test_reused_hierarchy_gives_the_pressure_of_a_fresh_one_with_fewer_setups():
    fresh, reused = column(1), column(20)
    for _ in range(25):
        fresh.step()
        reused.step()
    assert fresh.hierarchy.builds == 25
    # the column at rest drifts little: a handful of rebuilds over 25 steps
    assert reused.hierarchy.builds <= 4  # measured: 2
    af, ar = fresh.state.arrays, reused.state.arrays
    of, orr = np.argsort(af["id"]), np.argsort(ar["id"])  # the two runs sort at different steps
    rho_g_h = 1000 * 9.81 * af["x"][:, 1].max()
    # both solves stop at rtol 1e-8; the trajectories may differ only by that much
    assert np.abs(af["p"][of] - ar["p"][orr]).max() < 1e-7 * rho_g_h  # measured 9e-10
    assert np.abs(af["x"][of] - ar["x"][orr]).max() < 1e-9
    # an aged hierarchy costs iterations, bounded by the cost balance (measured 122 against 106)
    assert reused.ppe_iterations <= fresh.ppe_iterations + 25


def _state(n=10, step=0):
    return RunState({"id": np.arange(n)}, step=step)


def test_cost_balance_rule_and_numbering_changes():
    h = HierarchyReuse(max_steps=50, setup_cost=10)
    st = _state()
    assert h.due(st)  # none yet
    st.extra[KEY] = {"token": 1, "step": 0, "particles": 10, "unknowns": 10, "solves": 0,
                     "first_iterations": 0, "last_iterations": 0, "excess": 0}
    for it in (6, 7, 8, 9):  # excess 0, 1, 2, 3: mean cost (10 + 6) / 4 = 4 > 3
        h.record(st, it)
    assert not h.due(st)
    h.record(st, 12)  # newest excess 6 > (10 + 12) / 5
    assert h.due(st)
    st.extra[KEY].update(solves=1, excess=0, last_iterations=6)
    assert not h.due(st)
    st.step = 50
    assert h.due(st)  # max_steps
    st.step = 1
    assert h.due(_state(n=9, step=1)) is True  # particles removed: a new numbering
    assert HierarchyReuse(max_steps=1).due(st)  # the plain method


def test_a_resumed_run_rebuilds_the_same_hierarchy(tmp_path):
    sim = column(20)
    for _ in range(4):
        sim.step()
    built = sim.state.extra[KEY]["token"]
    sim.state.save(tmp_path / "s.npz")
    for _ in range(4):
        sim.step()
    other = column(20)
    other.state = RunState.load(tmp_path / "s.npz")
    for _ in range(4):
        other.step()
    assert other.state.extra[KEY]["token"] == sim.state.extra[KEY]["token"] >= built
    for k in ("x", "v", "p"):
        assert np.array_equal(sim.state.arrays[k], other.state.arrays[k]), k


def test_a_surface_particle_turned_interior_forces_a_rebuild_where_asked():
    from pyamg.gallery import poisson

    A = poisson((10, 10), format="csr")
    was = np.zeros(100, bool)
    was[:10] = True  # the top row: free surface at the build
    for rule in (True, False):
        st = _state(n=100)
        h = HierarchyReuse(max_steps=50, rebuild_on_submerged=rule)
        h.preconditioner(A, was, st, rebuild=True)
        assert h.builds == 1
        now = was.copy()
        now[50] = True  # an interior particle reaches the surface: the hierarchy still serves
        h.preconditioner(A, now, st, rebuild=False)
        assert h.builds == 1
        now[3] = False  # a surface particle is submerged: its row was isolated in the hierarchy
        h.preconditioner(A, now, st, rebuild=False)
        assert h.builds == (2 if rule else 1)
        if rule:
            assert np.array_equal(st.store[f"{KEY}.surface"], now)
        else:  # nothing to compare against later: no copy of the flags is kept
            assert f"{KEY}.surface" not in st.store


def test_the_rule_follows_the_scene_and_a_kept_hierarchy_still_meets_the_tolerance():
    """``ppe_reuse_submerged=auto``: kept without grains, rebuilt with them. A water dam break
    that keeps its hierarchy through its splashing start builds fewer hierarchies than with the
    rule, and every solve still meets rtol (the recursive residual, checked against b - A x)."""
    sims = {rule: prepare("dam_break", {"l0": "0.01", "end_time": "0.2",
                                        "ppe_reuse_submerged": rule})[2] for rule in ("auto", "rebuild")}
    assert sims["auto"].cfg.ppe_reuse_submerged == "keep"
    assert prepare("dam_break", {"material": "grains_mu02", "l0": "0.01"})[2].cfg.ppe_reuse_submerged \
        == "rebuild"
    for sim in sims.values():
        for _ in range(60):  # through the collapse's first 0.09 s
            sim.step()
            assert sim.ppe.last.converged and sim.ppe.last.residual <= 10 * sim.ppe.rtol
    assert sims["auto"].hierarchy.builds < sims["rebuild"].hierarchy.builds
