"""Scenarios and material models registered in code (a script or notebook), and taken back."""
import types

import pytest

from multiphase_mps import (InputError, register_material, register_scenario, unregister_material,
                            unregister_scenario)
from multiphase_mps import registry
from multiphase_mps.material import MaterialModel
from multiphase_mps.run import simulate
from mps_scenarios import hydrostatic


def column_module(name="shallow_column", module_name="my_notebook_scenarios"):
    """A scenario written in a notebook: the hydrostatic scene with its own name and defaults."""
    mod = types.ModuleType(module_name)
    mod.NAME = name
    mod.DESCRIPTION = "a shallow resting column, registered in code"
    mod.Params = hydrostatic.Params
    mod.build_scene = hydrostatic.build_scene
    return mod


def test_a_scenario_registered_in_code_runs_and_is_taken_back():
    mod = register_scenario(column_module())
    try:
        assert "shallow_column" in registry.scenarios()
        assert registry.scenario("shallow_column") is mod
        res = simulate("shallow_column", {"l0": "0.02", "end_time": "0.05", "settle_time": "0"},
                       out=None, progress=False, log=lambda *a, **k: None)
        assert res.status == "completed" and res.sim.state.step > 0
        register_scenario(mod)  # the same module again is not a clash
    finally:
        unregister_scenario("shallow_column")
    with pytest.raises(InputError, match="unknown scenario 'shallow_column'"):
        registry.scenario("shallow_column")


def test_a_scenario_module_missing_its_parts_is_refused_by_name():
    mod = types.ModuleType("half_written")
    mod.NAME = "half"
    mod.Params = hydrostatic.Params
    with pytest.raises(InputError, match="lacks DESCRIPTION, build_scene") as info:
        register_scenario(mod)
    assert info.value.field == "scenario"
    assert "half" not in registry.scenarios()


def test_a_scenario_name_held_by_an_entry_point_is_a_clash_naming_both():
    with pytest.raises(InputError, match="provided twice: by the entry point "
                                         "mps_scenarios.hydrostatic and by code"):
        register_scenario(column_module(name="hydrostatic"))
    assert registry.scenario("hydrostatic") is hydrostatic


def test_an_unknown_scenario_module_path_and_an_unregistered_name_are_errors():
    with pytest.raises(InputError, match="cannot import scenario module 'no_such_module_xyz'"):
        register_scenario("no_such_module_xyz")
    with pytest.raises(InputError, match="'never_registered' was not registered in code"):
        unregister_scenario("never_registered")


def test_a_material_model_registered_in_code_is_taken_back():
    class Inert(MaterialModel):
        """A model with no terms (only what the base class declares)."""
        model = "inert_test_model"
        kind = "fluid"

    register_material(Inert)
    assert registry.model("inert_test_model") is Inert
    unregister_material("inert_test_model")
    with pytest.raises(InputError, match="unknown material model 'inert_test_model'"):
        registry.model("inert_test_model")
    with pytest.raises(InputError, match="was not registered in code"):
        unregister_material("inert_test_model")
