"""Free-surface detection (two criteria, AND): interior particles of a jittered lattice are not flagged."""
import numpy as np
import pytest

from multiphase_mps import operators as ops
from multiphase_mps.geometry import jitter
from multiphase_mps.kernel import lattice_constants
from multiphase_mps.neighbors import NeighborList

from ..conftest import lattice


# amplitudes up to the scenarios' packing jitter (0.05 l0); at +-0.1 l0 the 2D share measured 1.1 %
@pytest.mark.parametrize("amp", [0.02, 0.05])
def test_jittered_interior_rarely_flagged_and_surface_always(dim, amp):
    n = 24 if dim == 2 else 12
    x = jitter(lattice(dim, n), amp, seed=7)
    L = lattice_constants(dim, 1.0)
    nl = NeighborList(L.re)
    nl.build(np.ascontiguousarray(x))
    nd = np.zeros(len(x))
    ops.number_density(nl.start, nl.w, nd)
    flag = np.zeros(len(x), np.bool_)
    beta = 0.97 if dim == 2 else 0.98
    ops.free_surface(nd, nl.count, np.zeros(len(x), np.int8), beta * L.n0, 0.85 * L.neighbor_count0, flag)
    interior = np.all((x > 2.5) & (x < n - 2.5), axis=1)
    assert flag[interior].mean() < 0.01
    outer = np.any((x < 1.0) | (x > n - 1.0), axis=1)
    assert flag[outer].mean() > 0.95
