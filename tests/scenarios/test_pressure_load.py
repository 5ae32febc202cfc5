"""The PPE's pressure as the grains' normal load (``overburden = "pressure"``, opt-in; not the
paper's Eq. 8; ``mps_materials.granular``). Default lane, coarse (l0 = 1 cm), paper scaling.

Measured in session 24 (one numba thread): the cargo dump's mu 0.2 fill keeps 99 % of its grains
in the container with Eq. 8 as written (the fill arches over the orifice) and 30 % at 1.0 s with
the pressure (17 % at 4 s, the rest on the ledges); the granular dam break (mu 0.2) keeps a
vertical face as written (its front at 0.157 m after 0.5 s) and collapses into a dune whose face
stands at 35 deg with the pressure, its front at 0.47 m.
"""
import numpy as np

from multiphase_mps.run import prepare, simulate


def _metrics(scenario, **overrides):
    res = simulate(scenario, {k: str(v) for k, v in overrides.items()}, out=None, progress=False,
                   log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    return res.metrics


def test_the_pressure_load_lets_the_fill_drain_where_eq8_arches_over_the_orifice():
    dump = dict(l0=0.01, mu=0.2, end_time=1.0)
    as_written = _metrics("cargo_dump", **dump)
    by_pressure = _metrics("cargo_dump", overburden="pressure", **dump)
    # bounds a third of the way from each measured value (0.99, 0.30) to the other
    assert as_written["fraction_in_container"] > 0.75
    assert by_pressure["fraction_in_container"] < 0.55


def test_with_the_pressure_load_the_granular_column_collapses_into_a_sloping_dune():
    m = _metrics("dam_break", material="grains_mu02", l0=0.01, end_time=0.5, overburden="pressure")
    dune = m["dune"]
    # the bounds of the strict xfail that Eq. 8 as written fails
    # (tests/scenarios/test_granular_scenarios.py): a face at 15 to 60 deg, a front past 0.2 m
    assert dune["angle_mean_deg"] is not None and 15.0 < dune["angle_mean_deg"] < 60.0
    ts, xs = np.array(m["front"]["t"]), np.array(m["front"]["x"])
    assert xs[np.argmin(np.abs(ts - 0.5))] > 0.15 + 0.05


def test_with_the_pressure_load_the_plan_has_no_column_sum():
    """Nothing reads Eq. 8's column sum when the load is the pressure (and no drag runs: dry grains
    only), so the plan leaves it out; as written it is there."""
    _m, _p, sim = prepare("cargo_dump", {"l0": "0.01", "overburden": "pressure"})
    assert sim.plan.keys() == ["granular.friction"]
    _m, _p, sim = prepare("cargo_dump", {"l0": "0.01"})
    assert sim.plan.keys() == ["granular.accumulated_weight", "granular.friction"]
