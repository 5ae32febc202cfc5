import numpy as np

from multiphase_mps.neighbors import NeighborList, cell_sort_permutation


def brute(x, re):
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    return [np.flatnonzero(row < re * re) for row in d2]


def test_cell_list_matches_brute_force(dim):
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 8, size=(600, dim))
    nl = NeighborList(2.1, capacity=10)  # far too small: must grow, never truncate
    nl.build(x)
    ref = brute(x, 2.1)
    assert nl.regrowths >= 1
    for i in range(len(x)):
        got = nl.j[nl.start[i]:nl.start[i + 1]]
        assert np.array_equal(got, ref[i])  # rows are sorted by index
    assert nl.n_pairs == sum(len(r) for r in ref)


def test_cell_sort_is_a_permutation_grouping_cells():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 10, size=(1000, 2))
    order = cell_sort_permutation(x, 2.1)
    assert np.array_equal(np.sort(order), np.arange(1000))
    xs = x[order]
    cid = (np.floor((xs[:, 0] - x[:, 0].min()) / 2.1) * 1000 + np.floor((xs[:, 1] - x[:, 1].min()) / 2.1))
    assert np.all(np.diff(cid) >= 0)
