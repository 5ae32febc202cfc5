import numpy as np

from multiphase_mps.neighbors import CELL_REACH, NeighborList, cell_sort_permutation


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


def test_cell_sort_is_a_permutation_grouping_the_search_cells():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 10, size=(1000, 2))
    order = cell_sort_permutation(x, 2.1)
    assert np.array_equal(np.sort(order), np.arange(1000))
    xs = x[order]
    h = 2.1 / CELL_REACH  # the cells the neighbour search reads
    cid = (np.floor((xs[:, 0] - x[:, 0].min()) / h) * 1000 + np.floor((xs[:, 1] - x[:, 1].min()) / h))
    assert np.all(np.diff(cid) >= 0)


def test_in_search_cell_order_the_rows_match_brute_force_after_the_particles_move(dim):
    """The engine sorts only now and then (at multigrid rebuilds): the rows must stay exact and
    sorted by index however far the particles have moved since the sort."""
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 8, size=(700, dim))
    x = x[cell_sort_permutation(x, 2.1)]
    x += rng.uniform(-1.5, 1.5, size=x.shape)  # most particles are in another cell now
    nl = NeighborList(2.1)
    nl.build(x)
    ref = brute(x, 2.1)
    for i in range(len(x)):
        assert np.array_equal(nl.j[nl.start[i]:nl.start[i + 1]], ref[i])
        d2 = ((x[ref[i]] - x[i]) ** 2).sum(-1)
        assert np.allclose(nl.w[nl.start[i]:nl.start[i + 1]], (1 - d2 / 2.1 ** 2) ** 3, rtol=0, atol=1e-14)


def test_empty_rows_are_left_empty_and_still_found_by_the_others(dim):
    """``build(x, empty=mask)``: the masked particles' own rows are empty, every other row is the
    full one, the masked particles included as neighbours (the engine's dummies)."""
    rng = np.random.default_rng(6)
    x = rng.uniform(0, 8, size=(500, dim))
    empty = rng.uniform(size=500) < 0.4
    full, part = NeighborList(2.1), NeighborList(2.1)
    full.build(x)
    part.build(x, empty=empty)
    assert np.all(part.count[empty] == 0)
    assert np.all(part.start[1:][empty] == part.start[:-1][empty])
    for i in np.flatnonzero(~empty):
        row = slice(part.start[i], part.start[i + 1])
        ref = slice(full.start[i], full.start[i + 1])
        assert np.array_equal(part.j[row], full.j[ref])
        assert np.array_equal(part.w[row], full.w[ref])
    assert np.isin(np.flatnonzero(empty), part.j[:part.n_pairs]).any()
    part.build(x)  # without the mask again: every row
    assert np.array_equal(part.count, full.count)
