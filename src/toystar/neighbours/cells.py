"""Cell-list neighbour search, O(N).

Space is cut into cells of side ``cell_size`` (the interaction radius
divided by an integer ``reach``; in 3D half as wide along the innermost axis,
:data:`SUBDIVISION`), particles are counting-sorted by cell, and
a particle's neighbours are looked for in the (2 reach + 1)^d cells around
its own (:func:`stencil`). The
sort is stable, so the order it produces depends only on the positions and
the order before the sort: the simulation keeps its particle arrays in this
sorted order (memory locality), and a run restarted from a snapshot, which
stores the arrays in that order, repeats the same arithmetic bit for bit.

The grid always has three axes; axis a holds position component
``(a + dim) % 3``, so inactive components (always zero) come first with one
cell each and the last active component is the innermost axis. Cells that
are neighbours along the innermost axis are contiguous in the sorted order,
so each row of the stencil is a single range of particles: with reach 1,
1 range in 1D, 3 in 2D, 9 in 3D.

An infinite ``cell_size`` puts every particle in one cell: the same loops then
visit all pairs (the report's exact Gaussian).

With a smoothing length per particle the cells follow a high quantile of h
(:func:`cell_side`), not the largest h: an adaptive h spans a factor of 10 or
more between a star's centre and its edge (and 100 for the spray of a
collision), and cells sized for the largest would hand the typical particle
(largest / typical)^d times the candidates it needs. The few *large*
particles whose radius reaches past the stencil (h above :func:`large_cut`)
get a wider stencil for their own sums and a grid of their own
(:func:`large_grid`) for the sums of the others (:mod:`toystar.sph.traversal`).
"""

import math

import numba
import numpy as np

from .._numba import inline, jit, pjit, prange
from ..integrators import position_bounds

#: cells along the innermost grid axis per side ``cs``, by dimension (index
#: ``dim``): in 3D the innermost axis is cut twice as fine, so that a row of
#: the stencil spans 2.5 sides instead of 3 (a sixth fewer candidates in the
#: same number of rows; ball3d at N = 1e6, 2 threads: 0.350 -> 0.318 s a
#: step). In 2D the shorter rows cost more than the candidates they save
#: (disc2d: 0.081 -> 0.087 s), and three times as fine is no better in 3D.
SUBDIVISION = (1, 1, 1, 2)


@inline
def axes(dim):
    """Position components held by grid axes 0, 1, 2."""
    return dim % 3, (dim + 1) % 3, (dim + 2) % 3


@inline
def grid_point(x, y, z, dim):
    """A position's components in grid-axis order (see :func:`axes`)."""
    if dim == 3:
        return x, y, z
    if dim == 2:
        return z, x, y
    return y, z, x


@pjit
def _bin(pos, dim, lo, nc, cs, cid, counts):
    """Linear cell index of every particle into ``cid``, and ``counts[t, c]``:
    how many particles of chunk t lie in cell c. Chunk t is the particles
    t * size .. (t + 1) * size - 1, one chunk a thread (:func:`sort_by_cell`)."""
    k0, k1, k2 = axes(dim)
    inv_cs = 1.0 / cs
    inv_cs2 = inv_cs * SUBDIVISION[dim]
    n = pos.shape[0]
    nchunk = counts.shape[0]
    size = (n + nchunk - 1) // nchunk
    n1 = np.int32(nc[1])  # (int32 arithmetic: every index is below 2^31, _sort)
    n2 = np.int32(nc[2])
    for t in prange(nchunk):
        for i in range(t * size, min(n, (t + 1) * size)):
            # (axes holding an inactive component have one cell: not read)
            ca = _coord32(pos[i, k0], lo[0], inv_cs, nc[0]) if dim == 3 else np.int32(0)
            cb = _coord32(pos[i, k1], lo[1], inv_cs, nc[1]) if dim >= 2 else np.int32(0)
            cc = _coord32(pos[i, k2], lo[2], inv_cs2, nc[2])
            c = (ca * n1 + cb) * n2 + cc
            cid[i] = c
            counts[t, c] += 1


@inline
def _coord32(x, lo, inv_cs, nc):
    """:func:`cell_coord` as an int32, for the sort's positions only. They
    lie within the grid's bounds (the bounds are theirs), so (x - lo) / cs
    is at most the axis's cells, below 2^31 (:func:`_sort`), and the cell is
    :func:`cell_coord`'s; a non-finite value converts to the smallest
    integer in either width and clips to 0. (A stencil's edges x +- r can
    lie far past the grid, where an int32 would wrap: :func:`cell_coord`
    keeps int64.) The conversion of a float64 to an int32 has a vector
    instruction on AVX2 and the int64 one does not: the binning pass
    1.65 -> 1.42 ms at N = 1e6 in 2D, 2 threads (benchmarks/RESULTS.md,
    session 28)."""
    c = np.int32((x - lo) * inv_cs)
    if c < np.int32(0):
        return np.int32(0)
    top = np.int32(nc - 1)
    if c > top:
        return top
    return c


@pjit
def _place(cid, counts, perm):
    """perm[counts[t, c]++] = i for the particles i of each chunk t in order;
    ``counts`` holds each (chunk, cell)'s first slot (:func:`sort_by_cell`).
    (Indices unsigned, so no test for a negative one: 1.54 -> 1.42 ms at
    N = 1e6 in 2D, 2 threads.)"""
    n = cid.shape[0]
    nchunk = counts.shape[0]
    size = (n + nchunk - 1) // nchunk
    for t in prange(nchunk):
        slots = counts[t]
        for i in range(t * size, min(n, (t + 1) * size)):
            c = np.uint64(cid[i])  # (unsigned: no test for a negative index, here and below)
            k = slots[c]
            perm[np.uint64(k)] = i
            slots[c] = k + 1


def grid(pos, dim, cell_size, max_cells, bounds=None):
    """Choose the grid: origin ``lo`` (3,), cells per axis ``nc`` (3,), side ``cs``.

    Cells are ``cs`` wide on the outer axes and ``cs / SUBDIVISION[dim]`` on
    the innermost one (:data:`SUBDIVISION`). The side is ``cell_size`` unless the bounding box would need more than
    ``max_cells`` cells (particles flying apart); then it grows until it fits,
    which keeps memory O(N) and the search correct (larger cells only add
    candidates). (Python: a handful of operations once a step, on the bounds
    from one parallel pass, :func:`toystar.integrators.position_bounds`, or
    the ``bounds`` given.)
    """
    lo = np.zeros(3)
    ext = np.zeros(3)
    nc = np.ones(3, dtype=np.int64)
    if bounds is None:
        bounds = position_bounds(pos, dim)
    for a in range(3 - dim, 3):
        c = (a + dim) % 3  # the component on grid axis a (see axes)
        lo_a, hi_a = bounds[c], bounds[3 + c]
        if math.isfinite(lo_a) and math.isfinite(hi_a) and math.isfinite(hi_a - lo_a):
            lo[a] = lo_a
            ext[a] = hi_a - lo_a
        # else: non-finite positions (a blow-up the driver reports after the
        # step): one cell on this axis, so the sort still ends
    cs = float(cell_size)
    if not math.isfinite(cs):
        return lo, nc, cs
    sub = SUBDIVISION[dim]
    while True:
        total = 1.0
        for a in range(3 - dim, 3):
            side = cs if a < 2 else cs / sub
            if ext[a] / max_cells > side:  # (positions flung far in one step: no count past int64's range)
                cs *= 1.01 * (ext[a] / max_cells) / side
                total = math.inf
                break
            nc[a] = int(ext[a] / cs) + 1 if a < 2 else int(ext[a] / cs * sub) + 1
            total *= float(nc[a])
        if total <= max_cells:
            return lo, nc, cs
        if math.isfinite(total):
            cs *= 1.01 * (total / max_cells) ** (1.0 / dim)


@inline
def cell_coord(x, lo, inv_cs, nc):
    """Cell coordinate of position component ``x`` on one axis, clipped.

    Takes the inverse cell side (a multiplication, not a division, per
    particle); every caller derives it as ``1.0 / cs``, so the sort and the
    loops agree on every particle's cell.
    """
    c = int((x - lo) * inv_cs)
    if c < 0:
        return 0
    if c >= nc:
        return nc - 1
    return c


@inline
def cell_of(g0, g1, g2, lo, nc, cs, dim):
    """Cell coordinates (on grid axes 0, 1, 2) of grid point (g0, g1, g2),
    as :func:`sort_by_cell` assigns them."""
    inv_cs = 1.0 / cs
    return (
        cell_coord(g0, lo[0], inv_cs, nc[0]),
        cell_coord(g1, lo[1], inv_cs, nc[1]),
        cell_coord(g2, lo[2], inv_cs * SUBDIVISION[dim], nc[2]),
    )


@inline
def stencil(g0, g1, g2, lo, nc, cs, reach, dim):
    """The cells within ``reach`` sides ``cs`` of grid point (g0, g1, g2)
    (``reach`` cells on the outer axes, ``reach * SUBDIVISION[dim]`` on the
    innermost).

    With cells of side (interaction radius) / ``reach`` every neighbour lies
    in this stencil. Reach 2 visits about 30% fewer candidates in 2D than
    reach 1 (the area searched is (2 reach + 1)^2 / reach^2 radii^2) but in
    5 shorter rows instead of 3: the simulation chooses per kernel
    (:attr:`toystar.simulation.Simulation.REACH`).

    Returns ``a0, a1, b0, b1, c0, c1``: the stencil is cells
    [a0, a1) x [b0, b1) on the two outer axes, and for each such (a, b) the
    innermost cells c0 .. c1 - 1, whose particles are the one range
    ``start[(a * nc[1] + b) * nc[2] + c0] : start[(a * nc[1] + b) * nc[2] + c1]``.
    """
    sub = SUBDIVISION[dim]
    ca, cb, cc = cell_of(g0, g1, g2, lo, nc, cs, dim)
    return (
        max(ca - reach, 0),
        min(ca + reach + 1, nc[0]),
        max(cb - reach, 0),
        min(cb + reach + 1, nc[1]),
        max(cc - reach * sub, 0),
        min(cc + reach * sub + 1, nc[2]),
    )


@inline
def box(g0, g1, g2, r, lo, nc, cs, dim):
    """The cells holding every point within ``r`` of grid point
    (g0, g1, g2) on each axis (a box of side 2 r), as :func:`stencil`
    returns them: for a radius r below the cell side, about (1 + 2 r / cs)
    cells an axis rather than the stencil's 3. ``r`` finite.

    Exact at the edges: cell coordinates grow with the coordinate, and a
    point within r of g on an axis lies between the rounded g - r and
    g + r, so its cell lies between theirs."""
    inv_cs = 1.0 / cs
    inv_cs2 = inv_cs * SUBDIVISION[dim]
    return (
        cell_coord(g0 - r, lo[0], inv_cs, nc[0]),
        cell_coord(g0 + r, lo[0], inv_cs, nc[0]) + 1,
        cell_coord(g1 - r, lo[1], inv_cs, nc[1]),
        cell_coord(g1 + r, lo[1], inv_cs, nc[1]) + 1,
        cell_coord(g2 - r, lo[2], inv_cs2, nc[2]),
        cell_coord(g2 + r, lo[2], inv_cs2, nc[2]) + 1,
    )


@jit
def clear_around_grown(idx, x, y, z, h, h_kept, factor, lo, nc, cs, dim, ok):
    """ok[c] = False for every cell c within the stencil of reach 1 (one cell
    on the outer axes, SUBDIVISION[dim] on the innermost) of a particle of
    ``idx`` whose h exceeds ``factor`` times its ``h_kept``; returns how
    many do (an index given twice counts twice). (The pair-once blocks that
    may hold such a particle's pairs: see
    :meth:`toystar.sph.build.Traversal.keep_partners`; ``idx``: the
    particles whose h changed since, the only ones that can have grown.)"""
    count = 0
    for k in range(idx.shape[0]):
        i = idx[k]
        if not h[i] <= factor * h_kept[i]:
            count += 1
            g0, g1, g2 = grid_point(x[i], y[i], z[i], dim)
            a0, a1, b0, b1, c0, c1 = stencil(g0, g1, g2, lo, nc, cs, 1, dim)
            for a in range(a0, a1):
                for b in range(b0, b1):
                    for c in range(c0, c1):
                        ok[(a * nc[1] + b) * nc[2] + c] = False
    return count


def sort_by_cell(pos, dim, cell_size, max_cells, bounds=None):
    """Counting sort of particles by cell.

    Parameters
    ----------
    pos : (N, 3) float64 positions.
    dim : number of active components.
    cell_size : smallest allowed cell side (inf: one cell).
    max_cells : upper bound on the number of cells.
    bounds : the positions' bounds (lo0, lo1, lo2, hi0, hi1, hi2) where they
        are known (:func:`toystar.integrators.kick_drift`), else found here.

    Returns
    -------
    perm : (N,) int32, ``pos[perm]`` is sorted by cell (stable).
    start : (ncells + 1,) int64, particles of cell c are ``start[c]:start[c+1]``
        in the sorted order.
    lo, nc, cs : the grid (see :func:`grid`).
    """
    return _sort(pos, dim, cell_size, max_cells, numba.get_num_threads(), bounds)


def _sort(pos, dim, cell_size, max_cells, threads, bounds=None):
    """:func:`sort_by_cell` with ``threads`` chunks."""
    n = pos.shape[0]
    lo, nc, cs = grid(pos, dim, cell_size, max_cells, bounds)
    ncell = int(nc.prod())
    if ncell >= 2**31 or n >= 2**31:
        raise ValueError(f"sort_by_cell: {n} particles in {ncell} cells; at most 2^31 - 1 of each")
    # a stable parallel counting sort: each thread counts one chunk of the
    # particles per cell, the slots are laid out cell by cell and, within a
    # cell, chunk by chunk, and each thread places its chunk in order. The
    # result is that of a serial counting sort, at any number of chunks.
    # (One chunk where the per-chunk counts would outweigh the particles.)
    nchunk = threads if ncell <= n else 1
    cid = np.empty(n, dtype=np.int32)
    counts = np.zeros((nchunk, ncell), dtype=np.int32)
    _bin(pos, dim, lo, nc, cs, cid, counts)
    start = np.empty(ncell + 1, dtype=np.int64)
    _slots(counts, start)
    perm = np.empty(n, dtype=np.int32)
    _place(cid, counts, perm)
    return perm, start, lo, nc, cs


@jit
def _slots(counts, start):
    """Each (chunk, cell)'s first slot into ``counts`` (cell by cell, chunk
    by chunk within a cell) and each cell's first slot into ``start``."""
    nchunk, ncell = counts.shape
    slot = 0
    for c in range(ncell):
        start[c] = slot
        for t in range(nchunk):
            k = counts[t, c]
            counts[t, c] = slot
            slot += k
    start[ncell] = slot


@jit
def _count_pairs(pos, dim, radius, start, lo, nc, cs, counts):
    # one cell side >= radius: reach 1
    n = pos.shape[0]
    r2max = radius * radius
    k0, k1, k2 = axes(dim)
    for i in range(n):
        a0, a1, b0, b1, c0, c1 = stencil(pos[i, k0], pos[i, k1], pos[i, k2], lo, nc, cs, 1, dim)
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * nc[1] + b) * nc[2]
                for j in range(start[row + c0], start[row + c1]):
                    if j == i:
                        continue
                    dx = pos[i, 0] - pos[j, 0]
                    dy = pos[i, 1] - pos[j, 1]
                    dz = pos[i, 2] - pos[j, 2]
                    if dx * dx + dy * dy + dz * dz < r2max:
                        counts[i] += 1


def neighbour_counts(pos, radius, dim):
    """Number of other particles closer than ``radius`` to each particle.

    Uses the cell list; returns counts in the original particle order.
    The brute-force twin is :func:`toystar.neighbours.brute.neighbour_counts`.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    perm, start, lo, nc, cs = sort_by_cell(pos, dim, float(radius), max(4 * len(pos), 64))
    sorted_pos = pos[perm]
    counts = np.zeros(len(pos), dtype=np.int64)
    _count_pairs(sorted_pos, dim, float(radius), start, lo, nc, cs, counts)
    out = np.empty_like(counts)
    out[perm] = counts
    return out


#: with a smoothing length per particle, cells follow this quantile of h
#: (measured on disc2d-full at N = 1e6 and a 3D ball at 3e5 since the
#: partners are found by mask words: 0.995 against 0.98, 0.734 against
#: 0.778 s and 0.80 against 0.91 s a step; benchmarks/RESULTS.md)
CELL_QUANTILE = 0.995
#: particles sampled for the quantile (evenly in the cell order)
_QUANTILE_SAMPLE = 8192
#: relative margin between a small particle's radius and its stencil, far
#: above the rounding of the cell coordinates
_MARGIN = 1e-9


def cell_side(h, cutoff, reach, quantile=None, extent=None):
    """Cell side for radii ``cutoff * h`` searched ``reach`` cells wide.

    One h for all: cutoff h / reach. Else the same of the ``quantile`` of h
    (default :data:`CELL_QUANTILE`; estimated from an even sample of the
    particles; 1 takes the largest),
    widened by a relative 1e-9 so that a particle at the quantile is small
    (:func:`large_cut`) by a margin above rounding. inf for all pairs.
    ``extent``: the smallest and largest h, where known (else found here).
    """
    if not math.isfinite(cutoff):
        return math.inf
    quantile = CELL_QUANTILE if quantile is None else quantile
    hmin, hmax = (float(h.min()), float(h.max())) if extent is None else (float(extent[0]), float(extent[1]))
    if hmin == hmax:
        return cutoff * hmax / reach
    if quantile >= 1.0:
        hq = hmax
    else:
        sample = h[:: max(1, len(h) // _QUANTILE_SAMPLE)]
        hq = (
            quantile_of(sample, quantile)
            if math.isfinite(hmin) and math.isfinite(hmax)
            else float(np.quantile(sample, quantile))
        )
    return cutoff * hq / reach * (1.0 + _MARGIN)


def quantile_of(sample, q):
    """``np.quantile(sample, q)`` (its default method, "linear") of a 1D
    array of finite values, 0 <= ``q`` <= 1, with numpy's arithmetic: the
    order statistics at floor((n - 1) q) and the next, found by a
    partition, and numpy's lerp between them (from the upper one where the
    weight is 1/2 or more). numpy's general path took about 0.1 ms a call,
    a tenth of a small adaptive-h run's time (`toystar validate --quick`);
    this one a few us (RESULTS.md, session 27)."""
    n = len(sample)
    v = (n - 1) * q
    lo = math.floor(v)
    if lo >= n - 1:
        return float(np.max(sample))
    part = np.partition(sample, (lo, lo + 1))
    a = float(part[lo])
    b = float(part[lo + 1])
    t = v - lo
    d = b - a
    return b - d * (1.0 - t) if t >= 0.5 else a + d * t


def large_cut(cs, reach, cutoff):
    """The largest h of a *small* particle: one whose radius cutoff h lies
    within ``reach`` cells of side ``cs`` (by a relative 1e-10, above the
    rounding of cell coordinates). inf for one cell."""
    if not math.isfinite(cs):
        return math.inf
    return cs * reach / cutoff / (1.0 + 0.1 * _MARGIN)


def large_grid(x, y, z, h, large, dim, cutoff):
    """The grid of the large particles ``large`` (indices, ascending): cells
    of side cutoff * (their largest h), searched with reach 1.

    Returns ``(bidx, bstart, blo, bnc, bcs, bpos)``: ``bidx`` the indices in
    that grid's cell order, the next four as :func:`sort_by_cell` returns
    them, and ``bpos`` (4, M) their x, y, z and h in that order, so that a
    scan of this grid tests its candidates on contiguous data (no faster at
    disc2d-full, N = 1e6, where the scan is a small part of the step).
    An empty grid when there are none.
    """
    if len(large) == 0:
        empty = (np.empty(0, np.int64), np.zeros(2, np.int64), np.zeros(3), np.ones(3, np.int64), math.inf)
        return (*empty, np.zeros((4, 0)))
    pos = np.stack((x[large], y[large], z[large]), axis=1)
    perm, start, lo, nc, cs = sort_by_cell(pos, dim, cutoff * float(h[large].max()), 4 * len(large) + 64)
    bidx = np.ascontiguousarray(large[perm])
    bpos = np.stack((x[bidx], y[bidx], z[bidx], h[bidx]))
    return bidx, start, lo, nc, float(cs), bpos
