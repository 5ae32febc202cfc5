"""Scenario scripts of multiphase-mps (import name ``mps_scenarios``).

Each module exposes ``Params`` (a frozen dataclass of declared parameters), ``build_scene(params)``
returning a :class:`multiphase_mps.Scene`, ``postprocess(result)`` returning the scenario's
metrics, and ``main()`` so that ``python scenarios/NAME.py --set l0=0.005`` works like
``mps run NAME --set l0=0.005``. They are registered under the entry-point group
``multiphase_mps.scenarios``.
"""
