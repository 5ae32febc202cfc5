import numpy as np
import pytest

from multiphase_mps.kernel import lattice_constants, weight


def test_weight_positive_inside_and_compact():
    re = 2.1
    r = np.linspace(0, 3, 301)
    w = weight(r, re)
    assert np.all(w[r < re] > 0)
    assert np.all(w[r >= re] == 0)
    assert w[0] == pytest.approx(1.0)
    # (1 - r/re)^3 (1 + r/re)^3 as written in the paper's Eq. 4
    q = r[r < re] / re
    assert np.allclose(w[r < re], (1 - q) ** 3 * (1 + q) ** 3)


@pytest.mark.parametrize("dim, count, shells", [
    (2, 12, [(4, 1.0), (4, 2 ** 0.5), (4, 2.0)]),
    (3, 32, [(6, 1.0), (12, 2 ** 0.5), (8, 3 ** 0.5), (6, 2.0)]),
])
def test_lattice_constants_closed_form(dim, count, shells):
    l0 = 0.01
    L = lattice_constants(dim, l0, 2.1)
    re = 2.1 * l0
    n0 = sum(m * weight(r * l0, re) for m, r in shells)
    lam = sum(m * (r * l0) ** 2 * weight(r * l0, re) for m, r in shells) / n0
    assert L.neighbor_count0 == count
    assert L.n0 == pytest.approx(n0, rel=1e-12)
    assert L.lambda0 == pytest.approx(lam, rel=1e-12)
