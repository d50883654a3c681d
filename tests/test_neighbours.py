"""The cell list finds exactly the pairs the brute-force search finds."""

import numpy as np
import pytest

from toystar.neighbours import brute, cells


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("radius", [0.05, 0.2, 0.7])
def test_cell_list_counts_equal_brute_force(dim, radius, rng):
    pos = np.zeros((400, 3))
    pos[:, :dim] = rng.uniform(-1, 1, (400, dim))
    np.testing.assert_array_equal(cells.neighbour_counts(pos, radius, dim), brute.neighbour_counts(pos, radius, dim))


def test_cell_grid_is_capped_for_far_flung_particles(rng):
    # two clumps 1e6 apart: the grid grows its cells instead of allocating 1e12 cells
    pos = np.zeros((200, 3))
    pos[:, :2] = rng.uniform(0, 1, (200, 2))
    pos[100:, 0] += 1e6
    perm, start, lo, nc, cs = cells.sort_by_cell(pos, 2, 0.1, 800)
    assert nc.prod() <= 800 and cs >= 0.1
    assert sorted(perm.tolist()) == list(range(200))
    np.testing.assert_array_equal(cells.neighbour_counts(pos, 0.1, 2), brute.neighbour_counts(pos, 0.1, 2))


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_cell_grid_of_positions_near_the_float_range_has_few_cells(dim, rng):
    # a blow-up's positions (1e300 apart, or an extent past the float range): a grid
    # of at most max_cells cells, not an int64 overflow
    pos = np.zeros((50, 3))
    pos[:, :dim] = rng.uniform(-1, 1, (50, dim)) * 1e300
    pos[0, :dim] = 1.7e308
    perm, start, lo, nc, cs = cells.sort_by_cell(pos, dim, 0.1, 800)
    assert nc.prod() <= 800 and start[-1] == 50 and sorted(perm.tolist()) == list(range(50))


def test_sort_is_stable_and_groups_cells(rng):
    pos = np.zeros((300, 3))
    pos[:, :2] = rng.uniform(0, 1, (300, 2))
    perm, start, lo, nc, cs = cells.sort_by_cell(pos, 2, 0.25, 10_000)
    assert start[-1] == 300
    for c in range(len(start) - 1):
        members = perm[start[c] : start[c + 1]]
        assert np.all(np.diff(members) > 0)  # stable: original order inside a cell


@pytest.mark.parametrize("layout", ["C", "F"])
@pytest.mark.parametrize("dim", [2, 3])
def test_parallel_sort_is_the_serial_sort_at_any_chunk_count(layout, dim, rng):
    # the chunked counting sort (one chunk a thread) equals numpy's stable
    # sort of the cell index, for 1 to 7 chunks, on either memory layout; in
    # 3D the innermost axis (z) has SUBDIVISION[3] = 2 cells per side cs
    pos = np.zeros((3001, 3), order=layout)
    pos[:, :dim] = rng.uniform(0, 1, (3001, dim))
    pos[:40] = pos[40:80]  # ties: particles on top of each other
    side = 0.05 if dim == 2 else 0.2
    results = [cells._sort(pos, dim, side, 20_000, threads) for threads in (1, 2, 3, 7)]
    perm, start, lo, nc, cs = results[0]
    assert cs == side
    inv = 1.0 / cs
    sub = {2: 1, 3: 2}[dim]
    assert nc[2] == int((pos[:, dim - 1].max() - lo[2]) / cs * sub) + 1
    cid = np.zeros(len(pos), dtype=np.int64)
    for a, k in enumerate(cells.axes(dim)):  # grid axis a holds component k
        scale = inv * sub if a == 2 else inv
        cid = cid * nc[a] + np.clip(((pos[:, k] - lo[a]) * scale).astype(np.int64), 0, nc[a] - 1)
    np.testing.assert_array_equal(perm, np.argsort(cid, kind="stable"))
    np.testing.assert_array_equal(start, np.searchsorted(np.sort(cid), np.arange(nc.prod() + 1)))
    for other in results[1:]:
        np.testing.assert_array_equal(other[0], perm)
        np.testing.assert_array_equal(other[1], start)


def test_quantile_of_equals_numpys_linear_quantile_to_the_bit():
    """The cell side's quantile of h (cells.quantile_of) against np.quantile,
    including q = 0 and 1, one value, ties and values spanning decades."""
    from toystar.neighbours.cells import quantile_of

    rng = np.random.default_rng(7)
    for trial in range(3000):
        n = int(rng.integers(1, 2000))
        x = rng.lognormal(0.0, rng.uniform(0.01, 2.0), n) * 10.0 ** int(rng.integers(-5, 5))
        if trial % 5 == 0:
            x = np.round(x, 1)
        for q in (0.0, 0.25, 0.5, 0.995, 1.0, float(rng.uniform())):
            assert quantile_of(x, q) == float(np.quantile(x, q)), (n, q)
