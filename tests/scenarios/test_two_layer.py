"""Two fluid layers at rest (multiphase issue): the one variable-density PPE against rho g h.

Default lane, 2D l0 = 1 cm (20 x 10 particles per layer), and one 3D case, 2 s, pressures averaged
over the last second; the slow lane adds 3D at ratios 2 to 1000. Measured when the 2D test was
written (pair stabilisation on, the scenario's default): overall RMS 1.0-1.1 % at ratios 2 to 10, 0.9 % at 100 and 1000; with the buoyancy correction
(session 6) 0.89, 0.84, 0.90 and 0.90 % at ratios 2, 10, 100 and 1000; the interface stays within
0.4 mm of its start. Bounds: the issue's 3 % RMS, the interface within l0/2, nothing misplaced.
"""
import pytest

from multiphase_mps import InputError
from multiphase_mps.config import MAX_DENSITY_RATIO
from multiphase_mps.run import prepare, simulate


def run(**sets):
    res = simulate("two_layer_hydrostatic", {k: str(v) for k, v in sets.items()}, out=None,
                   progress=False, log=lambda *a, **k: None)
    assert res.status == "completed", res.diagnostic
    return res.metrics


def _assert_layered_and_hydrostatic(m, l0):
    assert m["pressure"]["samples"] > 100
    assert m["pressure"]["rms_relative"] <= 0.03
    assert abs(m["interface_level"] - m["interface_initial"]) <= 0.5 * l0
    assert m["misplaced_particles"] == 0
    assert m["particles_outside_tank"] == 0


@pytest.mark.parametrize("ratio", [2, 4, 10, 100, 1000])
def test_two_layers_stay_layered_with_piecewise_hydrostatic_pressure(ratio):
    m = run(density_ratio=ratio)
    _assert_layered_and_hydrostatic(m, 0.01)
    # the heavy layer, where most of the pressure is, on its own scale too
    assert m["pressure"]["layers"]["0"]["rms_relative_to_own_base"] <= 0.03


def test_two_layers_in_3d_stay_layered_with_piecewise_hydrostatic_pressure():
    """3D, density ratio 10, l0 = 1.66 cm in a tank 0.166 m square (6 particles per layer, the
    coarsest the scenario admits). Measured in session 10: overall RMS 1.93 % (ratios 2, 100 and
    1000 at this l0: 2.30, 2.84, 2.94 %; the slow lane checks them finer), the interface 0.4 mm
    below its start. The error falls with l0 (ratio 100: 2.84 % here, 2.31 % at l0 = 1.25 cm), a
    resolution error of the 3D PPE at 6 particles per layer rather than of the interface."""
    l0 = 0.0166
    _assert_layered_and_hydrostatic(run(dim=3, l0=l0, width=0.166, density_ratio=10), l0)


@pytest.mark.slow
@pytest.mark.parametrize("ratio", [2, 100, 1000])
def test_two_layers_in_3d_at_high_density_ratios(ratio):
    """3D at l0 = 1.25 cm (8 particles per layer, about 2.5 min each on one core). Measured in
    session 10: overall RMS 1.65, 2.31 and 2.37 % at ratios 2, 100 and 1000 (the heavy layer on
    its own scale 1.1, 3.1 and 3.1 %), the interface within 0.02 mm of its start."""
    l0 = 0.0125
    _assert_layered_and_hydrostatic(run(dim=3, l0=l0, density_ratio=ratio), l0)


def test_density_ratio_past_the_validated_limit_is_refused_before_compute():
    with pytest.raises(InputError) as e:
        prepare("two_layer_hydrostatic", {"density_ratio": str(2 * MAX_DENSITY_RATIO)})
    assert "density_ratio" in str(e.value) and f"{MAX_DENSITY_RATIO:g}" in str(e.value)


def test_engine_refuses_any_scene_past_the_density_ratio_limit():
    """The limit is the engine's, not only the scenario's: a scene of two arbitrary materials."""
    from multiphase_mps.config import check_density_ratio

    check_density_ratio({"water": 1000.0, "air": 1.0})
    with pytest.raises(InputError) as e:
        check_density_ratio({"water": 1000.0, "vapour": 0.5})
    assert "materials.vapour.density" in str(e.value) and "2000" in str(e.value)
