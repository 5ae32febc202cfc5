"""multiphase-mps: fine solid grains and liquids together with the Moving Particle Semi-implicit
method (Kim, Kim, Jang & Cho), one engine in 2D and 3D with material plugins."""
from __future__ import annotations

import os as _os

# One BLAS thread: numba's kernels already use every core, and BLAS threads competing with
# numba's spinning OpenMP workers made a granular step 2.9x slower on 2 cores (10.4 against
# 29.8 ms per step, cargo dump at l0 = 1 cm, measured in one session). Must precede numpy's import.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
# OpenMP workers that sleep at once after a parallel region instead of spinning: between numba's
# regions the step runs serial code (pyamg's V-cycles, scipy, numpy), and a spinning worker took
# the second core from it: the 23.6k-particle dam break ran 89 ms per step with spinning workers
# against 46 ms with passive ones on 2 cores (benchmarks/dam_break_speed.py, one session).
# Read when numba first loads libgomp, so it must precede the first parallel kernel.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

__version__ = "0.1.0"

from .config import SolverConfig  # noqa: E402
from .errors import InputError, SimulationUnstable  # noqa: E402
from .integrator import Simulation  # noqa: E402
from .material import MaterialModel, SceneInfo  # noqa: E402
from .params import Parameter, RunParams, param  # noqa: E402
from .registry import (load_material, register_material, register_scenario,  # noqa: E402
                       unregister_material, unregister_scenario)
from .scene import ParticleBlock, Probe, Scene, WallBlock  # noqa: E402
from .state import RunState  # noqa: E402
from .terms import Context, FieldSpec, Form, Stage, Term  # noqa: E402

__all__ = ["Context", "FieldSpec", "Form", "InputError", "MaterialModel", "Parameter",
           "ParticleBlock", "Probe", "RunParams", "RunState", "Scene", "SceneInfo",
           "Simulation", "SimulationUnstable", "SolverConfig", "Stage", "Term", "WallBlock",
           "load_material", "param", "register_material", "register_scenario",
           "unregister_material", "unregister_scenario", "__version__"]
