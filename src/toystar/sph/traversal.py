"""The neighbour traversals, written once for every scheme and kernel.

These are templates: :func:`toystar.sph.build.build` copies them with five
names bound to one run's choices and compiles each copy (numba), so the
scheme's pair interactions and the kernel inline into the loops:

- ``S``: the scheme (a namespace of compiled pair and per-particle
  functions, :mod:`toystar.sph.schemes`),
- ``K``: the kernel module (``f``, ``df``, ``sigma``),
- ``DIM``: 1, 2 or 3,
- ``COMPACT``: the kernel vanishes at its support, so no cut is tested
  (else the loops cut at the ``cutoff`` they are given),
- ``UNIFORM_H``: every particle has the same h.

A scheme sees one pair at a time; it never sees cells or threads
(SWIFT's split of ``runner_doiact_functions_hydro.h`` and
``hydro/*/hydro_iact.h``). What the traversal hands to a scheme:

- density loop: ``dx, dy, dz = r_i - r_j`` (components beyond ``DIM`` are
  the constant 0.0), ``r``, and the kernel *shapes* ``fi = f(r / h_i)``,
  ``dfi = f'(r / h_i)`` (and ``fj, dfj`` with h_j in the pair-once loops).
  Every density-loop sum of particle i uses h_i only, so the scheme
  normalises once per particle (sigma_d / h_i^d) in ``density_finish``.
- force loop: the masses, ``dx, dy, dz``, ``r``, ``inv_r = 1 / r`` (0 for
  r = 0 in effect: r is floored at 1e-300, or inv_r is 0 where r^2 is,
  and every term carries a dx),
  ``Fi = dW/dr(r, h_i) / r`` and ``Fj = dW/dr(r, h_j) / r``, so that
  grad_i W(r_ij, h) = F (r_i - r_j). The scheme returns the symmetric
  coefficient g of the central pair acceleration,
  a_i -= m_j g (r_i - r_j) and a_j += m_i g (r_i - r_j), which the
  traversal applies: linear and angular momentum are conserved by
  construction for every scheme.

Two families, equal to round-off and both independent of the thread count:

- gather (``density_gather``, ``force_gather``): parallel over particles i,
  candidates j from the ``reach`` cells around i's cell (cells of side at
  least the interaction radius / reach, see
  :func:`toystar.neighbours.cells.sort_by_cell`), each i writes only its own
  outputs. The pair j = i is visited (r = 0): it is the self term of a
  density sum, and adds nothing to a force (grad W(0) = 0).
- pair-once (``density_pairs``, ``force_pairs``): a compact kernel, or the
  Gaussian cut at ``cutoff`` h (each side's shapes set to 0 past its own
  radius, by a select that keeps the loop vectorisable), and cells at least
  as wide as the interaction radius; each pair evaluated once and
  added to both particles (2x fewer kernel evaluations); see the comment
  above :func:`_row_span` for the order that keeps results independent of
  the thread count. Per-particle h is allowed (``UNIFORM_H`` false): each
  side of a pair then uses its own h.

Arrays are in the cell-sorted order; positions come as three contiguous
component arrays ``x, y, z`` (N,) (unused components zero), which lets LLVM
vectorise the inner loops. ``inv_h`` (N,) holds 1 / h, computed outside the
loops: given 1.0 / h[i] in the same function, LLVM's reassociation turns
r * (1 / h) back into a division per pair (measured: 1.5x slower loops). Candidate indices are unsigned so numba emits
plain loads without the negative-index wrap-around. A particle index handed
from a parallel loop to a compiled function is cast to int64: numba types a
prange index as int64 in one compiler pass and uint64 in another, and would
compile the function twice.
"""

import math

import numpy as np
from numba.cpython.unsafe.numbers import trailing_zeros

from .._numba import fetch_add, popcount, prange
from ..neighbours.cells import SUBDIVISION, box, cell_of, grid_point, stencil

# Bound by toystar.sph.build for each compiled copy (see the module docstring).
S = None
K = None
DIM = 0
COMPACT = False
UNIFORM_H = False
#: one h, a compact kernel and a scheme with cheap pair terms
#: (``CHEAP_PAIRS``): the pair-once rows sum every candidate (past the
#: support zeros, in loops without a branch); else they find each
#: particle's partners first
SUM_ALL = False
#: the rows that walk kept masks keep each pair's 1 / r and kernel gradients
#: from the density loop for the force loop (:func:`_density_row`): in 1D
#: and 2D (in 3D the pairs are many, 30 a particle with the cubic, the
#: cache would take more memory than :class:`toystar.sph.build.Traversal`
#: allows, and the code for it slowed the rows without it)
PAIR_CACHE = False


def _reach(hi, cutoff, cs, reach, hcut):
    """Stencil half-width for a particle of smoothing length ``hi``: ``reach``
    for a small particle (h_i <= hcut, its radius within ``reach`` cells),
    else enough cells of side ``cs`` to hold its radius cutoff h_i."""
    if UNIFORM_H or hi <= hcut:
        return reach
    return max(reach, int(math.ceil(cutoff * hi / cs)))


def density_gather(x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, D):
    """Density loop, gather form: for every i the scheme's density sums over
    the j with r_ij < cutoff h_i (the kernel's support when ``COMPACT``)."""
    n = x.shape[0]
    for t in prange((n + CHUNK - 1) // CHUNK):
        buf = np.empty(0 if UNIFORM_H else 256, dtype=np.uint64)
        for i in range(t * CHUNK, min(n, (t + 1) * CHUNK)):
            buf = _density_gather_one(
                np.int64(i), x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs,
                _reach(h[i], cutoff, cs, reach, hcut), D, buf,
            )  # fmt: skip


def density_subset(idx, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, D):
    """:func:`density_gather` for the particles ``idx`` only (the others'
    fields are left as they are): the later sweeps of an adaptive h, and the
    large particles of :func:`density_pairs`."""
    n = idx.shape[0]
    for t in prange((n + CHUNK - 1) // CHUNK):
        buf = np.empty(0 if UNIFORM_H else 256, dtype=np.uint64)
        for k in range(t * CHUNK, min(n, (t + 1) * CHUNK)):
            i = idx[k]
            buf = _density_gather_one(
                i, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, _reach(h[i], cutoff, cs, reach, hcut), D, buf
            )


#: particles a task of the gather loops (each allocates one buffer for its
#: particles' neighbours)
CHUNK = 64


def _density_gather_one(i, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, D, buf):
    """Particle i of :func:`density_gather` (a compiled function of its own:
    the parallel loop then holds no tuples, which numba's parfor analysis
    mishandles, and compiles faster). Returns ``buf``, the work space of a
    per-particle h, grown if it had too little room.

    One h: every candidate of the stencil is summed (a compact kernel is 0
    past its support), a loop that vectorises. Per-particle h: the cells
    follow a high quantile of h, so most candidates of the stencil lie past
    a typical h_i's support: only the cells of the box around the support
    are searched, and the neighbours found first (branch-free, as in
    :func:`_partners`), then summed."""
    xi = x[i]
    yi = y[i]
    zi = z[i]
    hi = h[i]
    inv_hi = inv_h[i]
    rc2 = (cutoff * hi) ** 2
    g0, g1, g2 = grid_point(xi, yi, zi, DIM)
    ci = S.density_start(i, D)
    s = S.density_zero()
    if UNIFORM_H or not cutoff < math.inf:
        a0, a1, b0, b1, c0, c1 = stencil(g0, g1, g2, lo, nc, cs, reach, DIM)
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * nc[1] + b) * nc[2]
                for j in range(np.uint64(start[row + c0]), np.uint64(start[row + c1])):
                    dx = xi - x[j]
                    dy = yi - y[j] if DIM >= 2 else 0.0
                    dz = zi - z[j] if DIM == 3 else 0.0
                    r2 = dx * dx + dy * dy + dz * dz
                    if COMPACT or r2 < rc2:
                        r = math.sqrt(r2)
                        q = r * inv_hi
                        s = S.density_gather(s, ci, j, m[j], dx, dy, dz, r, K.f(q, DIM), K.df(q, DIM), D)
    else:
        a0, a1, b0, b1, c0, c1 = box(g0, g1, g2, cutoff * hi * (1.0 + 1e-12), lo, nc, cs, DIM)
        room = 0
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * nc[1] + b) * nc[2]
                room += start[row + c1] - start[row + c0]
        if room > buf.shape[0]:
            buf = np.empty(2 * room, dtype=np.uint64)
        count = np.uint64(0)
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * nc[1] + b) * nc[2]
                for j in range(np.uint64(start[row + c0]), np.uint64(start[row + c1])):
                    dx = xi - x[j]
                    dy = yi - y[j] if DIM >= 2 else 0.0
                    dz = zi - z[j] if DIM == 3 else 0.0
                    buf[count] = j
                    count += np.uint64(1) if dx * dx + dy * dy + dz * dz < rc2 else np.uint64(0)
        for k in range(count):
            j = buf[k]
            dx = xi - x[j]
            dy = yi - y[j] if DIM >= 2 else 0.0
            dz = zi - z[j] if DIM == 3 else 0.0
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            q = r * inv_hi
            s = S.density_gather(s, ci, j, m[j], dx, dy, dz, r, K.f(q, DIM), K.df(q, DIM), D)
    S.density_clear(i, D)
    S.density_add(i, s, D)
    S.density_finish(i, hi, D)
    return buf


def force_gather(x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, B, F, acc):
    """Force loop, gather form: for every i the pairs with
    r_ij < cutoff max(h_i, h_j); each side's kernel gradient is cut at its
    own h. ``acc`` (N, 3) is overwritten with the pair accelerations.
    Partners come from the cell list when both particles are small
    (h <= ``hcut``) and from the large particles' grid ``B`` (see
    :func:`_force_sum`) otherwise."""
    for i in prange(x.shape[0]):
        _force_gather_one(np.int64(i), x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, B, F, acc)


def _force_gather_one(i, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, B, F, acc):
    """Particle i of :func:`force_gather`."""
    ci = S.force_start(i, F)
    s = S.force_zero()
    ax = 0.0
    ay = 0.0
    az = 0.0
    if UNIFORM_H:
        sig = K.sigma(DIM)
        xi = x[i]
        yi = y[i]
        zi = z[i]
        inv_hi = inv_h[i]
        norm_i = sig * inv_hi ** (DIM + 1)  # dW/dr = norm f'(q)
        rci2 = (cutoff * h[i]) ** 2
        g0, g1, g2 = grid_point(xi, yi, zi, DIM)
        a0, a1, b0, b1, c0, c1 = stencil(g0, g1, g2, lo, nc, cs, reach, DIM)
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * nc[1] + b) * nc[2]
                for j in range(np.uint64(start[row + c0]), np.uint64(start[row + c1])):
                    dx = xi - x[j]
                    dy = yi - y[j] if DIM >= 2 else 0.0
                    dz = zi - z[j] if DIM == 3 else 0.0
                    r2 = dx * dx + dy * dy + dz * dz
                    if COMPACT or r2 < rci2:
                        r = math.sqrt(r2)
                        inv_r = 1.0 / max(r, 1e-300)
                        fi = norm_i * K.df(r * inv_hi, DIM) * inv_r
                        g, s = S.force_gather(s, ci, j, m[j], dx, dy, dz, r, inv_r, fi, fi, F)
                        ax -= m[j] * g * dx
                        ay -= m[j] * g * dy
                        az -= m[j] * g * dz
    else:
        s, ax, ay, az = _force_sum(
            i, True, False, ci, s, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, B, F
        )
    acc[i, 0] = ax
    acc[i, 1] = ay
    acc[i, 2] = az
    S.force_clear(i, F)
    S.force_add(i, s, F)
    S.force_finish(i, F)


# ---------------------------------------------------------------------------
# Large particles. With a per-particle h the cells follow a quantile of h
# (toystar.neighbours.cells.cell_side), not the largest: a particle whose
# radius cutoff h exceeds ``reach`` cells is *large* (h > hcut). Its own sums
# take a wider stencil (:func:`_reach`), and its pairs with the small
# particles' sums come from a second grid holding only the large particles,
# ``B = (bidx, bstart, blo, bnc, bcs, bpos, mark)``: ``bidx`` their indices
# in that grid's cell order, ``bpos`` their x, y, z and h in that order, cells
# of side cutoff * (their largest h), searched with reach 1
# (toystar.neighbours.cells.large_grid); ``mark`` (N,) the flags of
# :func:`force_pairs` (toystar.sph.build.Traversal.large_grid). Every pair with a large
# particle is then summed by each side for itself (a gather), in an order
# fixed by the grids alone.


def _force_sum(i, own, apart, ci, s, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, reach, hcut, B, F):
    """Particle i's force sums with a per-particle h, gathered: with ``own``
    its pairs with the small particles of the cell list (stencil of
    :func:`_reach`), then always its pairs with the large particles j != i
    (grid ``B``); pairs with r_ij < cutoff max(h_i, h_j), each side's kernel
    gradient cut at its own h. Returns the scheme's accumulators ``s`` and
    the pair acceleration (ax, ay, az).

    With ``apart`` only the partners outside i's pair-once block (the cells
    the pair-once loop pairs i with, :func:`_in_block`; the others it has
    summed already), and the small partners found are flagged in ``mark``
    (B's last array; their side of the pair is then added by
    :func:`_force_extra`).

    One loop nest serves both grids (part 0 the cell list, part 1 the large
    particles' grid), so the scheme's pair terms are compiled once here."""
    bidx, bstart, blo, bnc, bcs, bpos, mark = B
    sig = K.sigma(DIM)
    xi = x[i]
    yi = y[i]
    zi = z[i]
    inv_hi = inv_h[i]
    norm_i = sig * inv_hi ** (DIM + 1)
    rci2 = (cutoff * h[i]) ** 2
    g0, g1, g2 = grid_point(xi, yi, zi, DIM)
    ca, cb, cc = cell_of(g0, g1, g2, lo, nc, cs, DIM)
    sub = SUBDIVISION[DIM]
    ax = 0.0
    ay = 0.0
    az = 0.0
    for part in range(0 if own else 1, 2 if bidx.shape[0] > 0 else 1):
        # candidates' x, y, z and h: the particle arrays, or the large grid's copies
        if part == 0:
            st, gnc = start, nc
            px, py, pz, ph = x, y, z, h
            a0, a1, b0, b1, c0, c1 = stencil(g0, g1, g2, lo, nc, cs, _reach(h[i], cutoff, cs, reach, hcut), DIM)
        else:
            st, gnc = bstart, bnc
            px, py, pz, ph = bpos[0], bpos[1], bpos[2], bpos[3]
            a0, a1, b0, b1, c0, c1 = stencil(g0, g1, g2, blo, bnc, bcs, 1, DIM)
        for a in range(a0, a1):
            for b in range(b0, b1):
                row = (a * gnc[1] + b) * gnc[2]
                # the row's cells, less (part 0, apart) those of i's block: two ranges
                e0, e1 = c1, c1
                if part == 0 and apart and abs(a - ca) <= 1 and abs(b - cb) <= 1:
                    e0 = max(min(cc + sub + 1, c1), c0)
                    c1_ = min(max(cc - sub, c0), c1)
                else:
                    c1_ = c1
                for k0, k1 in ((st[row + c0], st[row + c1_]), (st[row + e0], st[row + e1])):
                    for k in range(k0, k1):
                        dx = xi - px[k]
                        dy = yi - py[k] if DIM >= 2 else 0.0
                        dz = zi - pz[k] if DIM == 3 else 0.0
                        r2 = dx * dx + dy * dy + dz * dz
                        hj = ph[k]
                        rcj2 = (cutoff * hj) ** 2
                        if (r2 < rci2 or r2 < rcj2) and r2 > 0.0 and (part == 1 or hj <= hcut):
                            if part == 1 and apart and _in_block(ca, cb, cc, px[k], py[k], pz[k], lo, nc, cs):
                                continue
                            j = k if part == 0 else bidx[k]
                            if part == 0 and apart:
                                mark[j] = True
                            r = math.sqrt(r2)
                            inv_r = 1.0 / r
                            fi = norm_i * K.df(r * inv_hi, DIM) * inv_r if r2 < rci2 else 0.0
                            inv_hj = inv_h[j]
                            fj = sig * inv_hj ** (DIM + 1) * K.df(r * inv_hj, DIM) * inv_r if r2 < rcj2 else 0.0
                            g, s = S.force_gather(s, ci, j, m[j], dx, dy, dz, r, inv_r, fi, fj, F)
                            ax -= m[j] * g * dx
                            ay -= m[j] * g * dy
                            az -= m[j] * g * dz
    return s, ax, ay, az


def _in_block(ca, cb, cc, xj, yj, zj, lo, nc, cs):
    """Whether the particle at (xj, yj, zj) lies in the pair-once block of
    cell (ca, cb, cc): cells within 1 on the outer axes and SUBDIVISION[DIM]
    on the innermost (the pairs :func:`_cell_spans` hands out, either way)."""
    g0, g1, g2 = grid_point(xj, yj, zj, DIM)
    ja, jb, jc = cell_of(g0, g1, g2, lo, nc, cs, DIM)
    return abs(ja - ca) <= 1 and abs(jb - cb) <= 1 and abs(jc - cc) <= SUBDIVISION[DIM]


def _force_extra(i, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, hcut, B, F, ax, ay, az):
    """The pairs of particle i that the pair-once force loop leaves out,
    those across its block with a large particle (:func:`_force_sum` with
    ``apart``), added to its sums; a large i's with small partners too,
    which are flagged in ``B``'s ``mark``. (Whether i is large is decided
    here, not passed as a constant: numba would compile one copy for each
    constant.)"""
    ci = S.force_start(i, F)
    s, sx, sy, sz = _force_sum(
        i, h[i] > hcut, True, ci, S.force_zero(), x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, 1, hcut, B, F
    )
    ax[i] += sx
    if DIM >= 2:
        ay[i] += sy
    if DIM == 3:
        az[i] += sz
    S.force_add(i, s, F)


# ---------------------------------------------------------------------------
# Each pair once. Cells are visited row by row (a row is the cells of fixed
# grid axes 0 and 1); a particle's partners are the later particles of its
# own cell, the next cell of its row, and the three cells of each "forward"
# row: (a, b+1), and in 3D also (a+1, b-1), (a+1, b), (a+1, b+1) (in 1D and
# 2D axis 0 has a single cell). In 3D the cells of a row are half as wide
# (toystar.neighbours.cells.SUBDIVISION): "next" and "three" are then the
# next 2 and the 5 cells within one side. Processing row (a, b) writes to particles of
# rows with the same or the next index on the outermost active axis only, so
# rows of even index on that axis are processed in parallel, then rows of
# odd index. Each particle then receives its contributions in a fixed order
# (its phase-0 writer, then its phase-1 writer, each a single thread going
# through its row in order): results do not depend on the thread count, as
# with the gather loops, and are equal to them to round-off. In 1D the
# single row is processed by one thread.
#
# Within a phase the rows are handed out one at a time to whichever thread
# is free (a shared counter, toystar._numba.fetch_add; OpenMP's
# schedule(dynamic, 1)), not split into one fixed block of rows a thread:
# where the particles lie unevenly along the rows' axis (two unequal stars
# side by side), one block held most of the work and the other thread
# waited at the phase's end (8e5 and 2e5 particles in 2D, 2 threads: a step
# 0.114 s -> 0.081 s; the symmetric disc2d level, ball3d 3% faster;
# benchmarks/RESULTS.md, session 27). Which thread takes a row
# does not change what the row writes, or in what order, so results stay
# independent of the thread count. numba's own chunk size is not used: set
# inside a compiled loop it stops numba's caching, and set from Python it
# applies to the per-particle loops too.


def _row_span(a, b, c, nc, start):
    """Candidates in cells c-s .. c+s of row (a, b) (s = SUBDIVISION[DIM],
    the innermost axis's cells per side, so one side either way): one range
    of particles, empty when the row lies outside the grid."""
    if a >= nc[0] or b < 0 or b >= nc[1]:
        return 0, 0
    sub = SUBDIVISION[DIM]
    row = (a * nc[1] + b) * nc[2]
    return start[row + max(c - sub, 0)], start[row + min(c + sub + 1, nc[2])]


def _cell_spans(a, b, c, nc, start):
    """Partners of the particles of cell c of row (a, b): the end of the own
    and next s cells of the row (one side; the range starts after each
    particle), then the spans of the forward rows (a, b+1), (a+1, b-1),
    (a+1, b), (a+1, b+1)."""
    row = (a * nc[1] + b) * nc[2]
    end = start[row + min(c + SUBDIVISION[DIM] + 1, nc[2])]
    return (
        end,
        _row_span(a, b + 1, c, nc, start),
        _row_span(a + 1, b - 1, c, nc, start),
        _row_span(a + 1, b, c, nc, start),
        _row_span(a + 1, b + 1, c, nc, start),
    )


def _span_room(first, end, s1, s2, s3, s4):
    """How many candidates the spans of a cell hold at most (the own row's
    from the cell's ``first`` particle on): the room :func:`_partners` needs."""
    total = end - first
    for j0, j1 in (s1, s2, s3, s4):
        total += max(j1 - j0, 0)
    return total


# Where the rows find partners (not SUM_ALL: the cut Gaussian, the standard
# scheme, a per-particle h), the force loop takes the partners the density
# loop found, as masks (one bit a candidate, 1 for a partner:
# in 3D about 5 candidates a partner, so 13 bytes for each 20 partners, where
# a list of uint32 would take 80). Each span of a particle's candidates
# (:func:`_cell_spans`) starts a new 32-bit word; all particles of a cell get
# the words of its first (whose own-row span is the longest), from the
# cell's offset in ``moff`` (:func:`mask_layout`). Decoded in order, the
# masks give the partners in the order the search found them: results are
# identical to the bit. (With a per-particle h the density loop keeps those
# within KEEP_GROW times the radius, a superset whose extra pairs add zeros:
# toystar.sph.build.Traversal.keep_partners.)


def _words(n):
    """32-bit words for ``n`` >= 0 bits."""
    return (n + 31) // 32


def _mask_words(l0, s1, s2, s3, s4):
    """Mask words of a particle of a cell whose own-row span holds ``l0``
    candidates at most, and whose forward spans are ``s1`` .. ``s4``."""
    total = _words(l0)
    for j0, j1 in (s1, s2, s3, s4):
        total += _words(max(j1 - j0, 0))
    return total


def mask_layout(start, nc, moff):
    """The first mask word of each cell's particles into ``moff``
    (cells + 1,): cell after cell in their order, each with
    :func:`_mask_words` per particle. Returns the words in all. (Each
    cell's words are counted in parallel, row by row, then summed up in
    order: a serial pass over the cells' spans took 24 ms a step in
    disc2d-full at 1e6.)"""
    rows = nc[0] * nc[1]
    for t in prange(rows):
        a = t // nc[1]
        b = t - a * nc[1]
        row = t * nc[2]
        for c in range(nc[2]):
            end, s1, s2, s3, s4 = _cell_spans(a, b, c, nc, start)
            first = start[row + c]
            moff[row + c + 1] = (start[row + c + 1] - first) * _mask_words(end - first - 1, s1, s2, s3, s4)
    total = 0
    moff[0] = 0
    for k in range(1, moff.shape[0]):
        total += moff[k]
        moff[k] = total
    return total


def _dist2(xi, yi, zi, x, y, z, j):
    """r_ij^2 over the first ``DIM`` components (the candidate searches)."""
    dx = xi - x[j]
    dy = yi - y[j] if DIM >= 2 else 0.0
    dz = zi - z[j] if DIM == 3 else 0.0
    return dx * dx + dy * dy + dz * dz


def _mask_word(xi, yi, zi, rci2, x, y, z, rc2, j0, j1):
    """The mask word of candidates ``j0`` .. ``j1`` - 1 (at most 32): bit
    j - j0 set for a partner, as :func:`_partners` finds them: one h, the
    candidates within the radius (squared: ``rci2``); a per-particle h,
    r_ij^2 < max(``rci2``, ``rc2[j]``), each particle's grown squared radius
    (:func:`mask_pass`). A reduction without a branch or a store, which LLVM
    vectorises."""
    word = np.uint64(0)
    for j in range(np.uint64(j0), np.uint64(j1)):
        r2 = _dist2(xi, yi, zi, x, y, z, j)
        if UNIFORM_H:
            flag = np.uint64(1) if r2 < rci2 else np.uint64(0)
        else:
            flag = np.uint64(1) if r2 < max(rci2, rc2[j]) else np.uint64(0)
        word |= flag << (j - np.uint64(j0))
    return word


def _partners(i, xi, yi, zi, rci2, cutoff, x, y, z, h, spans, buf, grow2):
    """Per-particle h: the candidates j of ``spans`` with
    r_ij^2 < ``grow2`` (cutoff max(h_i, h_j))^2, into ``buf`` (room for all,
    :func:`_span_room`); returns their number.

    Branch-free: every candidate is written and the count advances by the
    test's outcome. About one candidate in five is a partner, at random, so
    a branch per candidate mispredicted often; the pair terms then run over
    partners only."""
    count = np.uint64(0)
    for j0, j1 in spans:
        for j in range(np.uint64(j0), np.uint64(j1)):
            r2 = _dist2(xi, yi, zi, x, y, z, j)
            buf[count] = j
            count += np.uint64(1) if r2 < grow2 * max(rci2, (cutoff * h[j]) ** 2) else np.uint64(0)
    return count


def _density_shapes(xi, yi, zi, inv_hi, rci2, cutoff, xj, yj, zj, hj, inv_hj):
    """The pair (i, j) of :func:`_density_row`: (dx, dy, dz, r, fi, dfi, fj,
    dfj), the separation and each side's kernel shapes.

    The scheme's pair terms are called from the row itself, not from here:
    with them inside this inlined function, LLVM's loop vectoriser (numba
    0.68) refused the rows that sum every candidate ("value that could not
    be identified as reduction is used outside the loop") and they ran one
    pair at a time; called from the row, they vectorise (2D disc at 1e6, 2
    threads: density and force loops about 5% faster, RESULTS.md)."""
    dx = xi - xj
    dy = yi - yj if DIM >= 2 else 0.0
    dz = zi - zj if DIM == 3 else 0.0
    r2 = dx * dx + dy * dy + dz * dz
    r = math.sqrt(r2)
    qi = r * inv_hi
    fi = K.f(qi, DIM)
    dfi = K.df(qi, DIM)
    if not COMPACT:
        fi = fi if r2 < rci2 else 0.0
        dfi = dfi if r2 < rci2 else 0.0
    if UNIFORM_H:
        return dx, dy, dz, r, fi, dfi, fi, dfi
    rcj2 = (cutoff * hj) ** 2
    qj = r * inv_hj
    fj = K.f(qj, DIM)
    dfj = K.df(qj, DIM)
    if not COMPACT:
        fj = fj if r2 < rcj2 else 0.0
        dfj = dfj if r2 < rcj2 else 0.0
    return dx, dy, dz, r, fi, dfi, fj, dfj


def _density_row(x, y, z, m, h, inv_h, cutoff, start, nc, a, b, D, plist, pcount, grow2, poff, pc):
    """Each pair once for the particles of row (a, b): the scheme's density
    terms of both particles (W(r, h_i) for i, W(r, h_j) for j), each side's
    kernel cut at ``cutoff`` times its own h (a compact kernel vanishes
    there by itself; a cut Gaussian's shapes are set to 0 past it, without a
    branch). A compact kernel with one h for all and a scheme with cheap
    pair terms (``SUM_ALL``): every candidate is summed (past the support
    zeros); per-particle h, the standard scheme, or the cut Gaussian
    (whose exp is most of a pair's cost, and two candidates in three lie
    past the cut: 2D step 0.44 -> 0.34 s at N = 1e6): the partners of
    :func:`_partners` within
    ``grow2`` times the squared radius, or, when ``pcount`` is not empty,
    the same partners from the mask words :func:`_mask_row` wrote before
    (:meth:`toystar.sph.build.Traversal.keep_partners`): ``plist``
    (1, words) the masks, ``pcount`` the cells' first words (see
    :func:`mask_layout`).
    The partners past the radius add zeros (each side's kernel vanishes or
    is cut past its own radius).

    With the masks and a pair cache ``pc`` (rows: at least ``poff[-1]``),
    each pair's 1 / r, F_i and F_j (dW/dr / r of each side, as
    :func:`_force_shapes` gives them; F_j only with a per-particle h) go to
    row ``poff[i]`` + k for i's k-th partner: the force loop takes them
    where neither h has changed since (:func:`_force_row`)."""
    row = (a * nc[1] + b) * nc[2]
    cache = PAIR_CACHE and pc.shape[0] > 0
    sig = K.sigma(DIM)
    search = not SUM_ALL and pcount.shape[0] == 0  # (partners found here, into buf)
    buf = np.empty(256 if search else 0, dtype=np.uint32)
    for c in range(nc[2]):
        end, s1, s2, s3, s4 = _cell_spans(a, b, c, nc, start)
        if search:
            room = _span_room(start[row + c], end, s1, s2, s3, s4)
            if room > buf.shape[0]:
                buf = np.empty(2 * room, dtype=np.uint32)
        for i in range(start[row + c], start[row + c + 1]):
            xi = x[i]
            yi = y[i]
            zi = z[i]
            mi = m[i]
            inv_hi = inv_h[i]
            rci2 = (cutoff * h[i]) ** 2
            ci = S.density_start(i, D)
            s = S.density_zero()
            if DIM == 3:
                spans = ((i + 1, end), s1, s2, s3, s4)
            else:  # (one cell on axis 0: the rows a + 1 are empty)
                spans = ((i + 1, end), s1)
            if SUM_ALL:
                for j0, j1 in spans:
                    for j in range(np.uint64(j0), np.uint64(j1)):
                        dx, dy, dz, r, fi, dfi, fj, dfj = _density_shapes(
                            xi, yi, zi, inv_hi, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                        )
                        s = S.density_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, fi, dfi, fj, dfj, D)
            else:
                if pcount.shape[0] > 0:  # the partners by the mask words of _mask_row (see mask_layout)
                    first = start[row + c]
                    l0 = end - first - 1
                    w = np.int64(pcount[row + c]) + (i - first) * _mask_words(l0, s1, s2, s3, s4)
                    head = True
                    p = np.uint64(poff[i] if cache else 0)  # (unsigned: no wrap-around test a pair)
                    norm_i = sig * inv_hi ** (DIM + 1)
                    for j0, j1 in spans:
                        nw = _words(l0 if head else max(j1 - j0, 0))
                        for q in range(nw):  # (the own-row span's words past this particle's: 0)
                            k0 = j0 + 32 * q
                            word = np.uint64(plist[0, w + q])
                            while word != np.uint64(0):
                                j = np.uint64(k0) + trailing_zeros(word)
                                dx, dy, dz, r, fi, dfi, fj, dfj = _density_shapes(
                                    xi, yi, zi, inv_hi, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                                )
                                s = S.density_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, fi, dfi, fj, dfj, D)
                                if cache:  # (1 / r as the scheme's density terms have it)
                                    inv_r = 1.0 / max(r, 1e-300)
                                    pc[p, 0] = inv_r
                                    pc[p, 1] = norm_i * dfi * inv_r
                                    if not UNIFORM_H:
                                        pc[p, 2] = sig * inv_h[j] ** (DIM + 1) * dfj * inv_r
                                    p += np.uint64(1)
                                word &= word - np.uint64(1)
                        w += nw
                        head = False
                else:
                    count = _partners(i, xi, yi, zi, rci2, cutoff, x, y, z, h, spans, buf, grow2)
                    for k in range(count):
                        j = np.uint64(buf[k])
                        dx, dy, dz, r, fi, dfi, fj, dfj = _density_shapes(
                            xi, yi, zi, inv_hi, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                        )
                        s = S.density_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, fi, dfi, fj, dfj, D)
            S.density_add(i, s, D)


def _mask_row(x, y, z, h, cutoff, start, nc, a, b, plist, pcount, rc2, poff):
    """The mask words (:func:`_mask_word`) of every particle of row (a, b)
    into ``plist`` at the offsets of ``pcount`` (:func:`mask_layout`), for
    :func:`mask_pass`, which runs before :func:`density_pairs` when
    partners are kept.

    A pass of its own, before the pair terms, not interleaved with them:
    each word is then found by a short loop without the pair terms' long
    chains of arithmetic in flight, and the rows' pair terms walk set bits
    as the force loop does (disc2d-full at N = 1e6, 2 threads: density loop
    about 10% faster, benchmarks/RESULTS.md, session 18). Every particle
    writes only its own words, so all rows run in parallel. Particle i's
    partners (set bits) go to ``poff[i + 1]`` (:func:`mask_pass` sums them
    into the offsets of the pair cache). ``rc2``: each particle's grown
    squared radius with a per-particle h (:func:`mask_pass`)."""
    row = (a * nc[1] + b) * nc[2]
    for c in range(nc[2]):
        end, s1, s2, s3, s4 = _cell_spans(a, b, c, nc, start)
        first = start[row + c]
        l0 = end - first - 1
        per = _mask_words(l0, s1, s2, s3, s4)
        for i in range(first, start[row + c + 1]):
            xi = x[i]
            yi = y[i]
            zi = z[i]
            rci2 = (cutoff * h[i]) ** 2 if UNIFORM_H else rc2[i]
            if DIM == 3:
                spans = ((i + 1, end), s1, s2, s3, s4)
            else:  # (one cell on axis 0: the rows a + 1 are empty)
                spans = ((i + 1, end), s1)
            w = np.int64(pcount[row + c]) + (i - first) * per
            head = True
            bits = np.uint64(0)
            for j0, j1 in spans:
                nw = _words(l0 if head else max(j1 - j0, 0))
                for q in range(nw):  # (the own-row span's words past this particle's: 0)
                    k0 = j0 + 32 * q
                    word = _mask_word(xi, yi, zi, rci2, x, y, z, rc2, k0, min(k0 + 32, j1))
                    plist[0, w + q] = word
                    if PAIR_CACHE:
                        bits += popcount(word)
                w += nw
                head = False
            if PAIR_CACHE:
                poff[i + 1] = bits


def mask_pass(x, y, z, h, cutoff, start, nc, plist, pcount, grow2, poff, rc2):
    """The kept partners' mask words of every particle (:func:`_mask_row`,
    all rows at once, in parallel) into ``plist`` at the offsets of
    ``pcount``, and into ``poff`` (N + 1,) the offsets of each particle's
    pairs in the pair cache (:func:`_density_row`): particle i's pairs are
    ``poff[i]`` .. ``poff[i + 1]`` - 1, in the order of its set bits.
    Returns the pairs in all (0 and no offsets without ``PAIR_CACHE``). Called before :func:`density_pairs`, which then
    walks the masks (:meth:`toystar.sph.build.Traversal.keep_partners`).

    With a per-particle h the partners are those with
    r_ij^2 < ``grow2`` (cutoff max(h_i, h_j))^2 = max(rc2_i, rc2_j), where
    rc2 = ``grow2`` (cutoff h)^2 goes to ``rc2`` (N,) first: two products a
    candidate fewer (disc2d-full at 1e6: benchmarks/RESULTS.md, session
    20), and the same test to the bit (rounding is monotonic, so the
    product of the larger is the larger product)."""
    if not UNIFORM_H:
        for i in prange(x.shape[0]):
            rc2[i] = grow2 * (cutoff * h[i]) ** 2
    rows = nc[0] * nc[1]
    taken = np.empty(1, dtype=np.int64)
    taken[0] = 0  # (see density_pairs)
    for _ in prange(rows):  # (rows handed out one at a time, as in density_pairs)
        while True:
            t = fetch_add(taken, 0)
            if t >= rows:
                break
            _mask_row(x, y, z, h, cutoff, start, nc, t // nc[1], t % nc[1], plist, pcount, rc2, poff)
    total = np.int64(0)
    if not PAIR_CACHE:  # (no cache: no offsets)
        return total
    poff[0] = 0
    for i in range(1, poff.shape[0]):
        total += poff[i]
        poff[i] = total
    return total


def _density_self(i, m, f0, df0, D):
    """Clear particle i's density fields and add its pair with itself (r = 0)."""
    S.density_clear(i, D)
    s = S.density_gather(S.density_zero(), S.density_start(i, D), i, m[i], 0.0, 0.0, 0.0, 0.0, f0, df0, D)
    S.density_add(i, s, D)


def density_pairs(x, y, z, m, h, inv_h, cutoff, start, nc, D, plist, pcount, grow2, poff, pc):
    """Density loop, each pair once (a compact kernel, or one cut at
    ``cutoff`` h; cells at least as wide as the radius of every small
    particle). The pair r = 0 of a particle
    with itself is added first, as the gather loop's sum would hold it. The
    large particles (h > hcut), whose supports reach past the stencil, must
    then redo their own sums by gather (:func:`density_subset`, which the
    driver :class:`toystar.sph.build.Traversal` calls); their terms for the
    small particles are right already, since every pair within a small
    particle's support is in its stencil. ``plist``, ``pcount``, ``grow2``:
    the partners kept (:func:`_density_row`), whose mask words
    :func:`mask_pass` found before; ``poff``, ``pc``: the pair cache the rows
    fill (:func:`_density_row`; ``pc`` of no rows: none)."""
    n = x.shape[0]
    f0 = K.f(0.0, DIM)
    df0 = K.df(0.0, DIM)
    for i in prange(n):
        _density_self(np.int64(i), m, f0, df0, D)
    outer = 0 if DIM == 3 else 1
    taken = np.empty(2, dtype=np.int64)  # (each phase's next row)
    taken[0] = 0  # (by hand: after np.zeros a parallel function read it back as 0)
    taken[1] = 0
    for colour in range(2):
        count = (nc[outer] - colour + 1) // 2
        for _ in prange(count):  # (a thread's first iteration takes rows until none is left)
            while True:
                t = fetch_add(taken, colour)
                if t >= count:
                    break
                u = colour + 2 * t
                if outer == 0:
                    for b in range(nc[1]):
                        _density_row(x, y, z, m, h, inv_h, cutoff, start, nc, u, b, D, plist, pcount, grow2, poff, pc)
                else:
                    for a in range(nc[0]):
                        _density_row(x, y, z, m, h, inv_h, cutoff, start, nc, a, u, D, plist, pcount, grow2, poff, pc)
    for i in prange(n):
        S.density_finish(i, h[i], D)


def _force_shapes(xi, yi, zi, inv_hi, norm_i, rci2, cutoff, xj, yj, zj, hj, inv_hj):
    """The pair (i, j) of :func:`_force_row`: (dx, dy, dz, r, inv_r, fi, fj),
    the separation and each side's dW/dr / r (see :func:`_density_shapes`)."""
    sig = K.sigma(DIM)
    dx = xi - xj
    dy = yi - yj if DIM >= 2 else 0.0
    dz = zi - zj if DIM == 3 else 0.0
    r2 = dx * dx + dy * dy + dz * dz
    r = math.sqrt(r2)
    if SUM_ALL:
        inv_r = 1.0 / max(r, 1e-300)
    else:
        # r / r^2: the division follows the root without a max() between
        # them, one operation off the pair's longest chain of arithmetic
        # (disc2d-full at 1e6: force loop about 5% faster in one process,
        # RESULTS.md, session 18); within 2 ulp of 1 / r (and of the pair
        # cache's, :func:`_density_row`), finite for every r^2 > 0
        # (r >= 2e-162, so r / r^2 < 5e161), 0 for r^2 = 0
        inv_r = r / r2 if r2 > 0.0 else 0.0
    fi = norm_i * K.df(r * inv_hi, DIM) * inv_r
    if not COMPACT:
        fi = fi if r2 < rci2 else 0.0
    if UNIFORM_H:
        return dx, dy, dz, r, inv_r, fi, fi
    fj = sig * inv_hj ** (DIM + 1) * K.df(r * inv_hj, DIM) * inv_r
    if not COMPACT:
        fj = fj if r2 < (cutoff * hj) ** 2 else 0.0
    return dx, dy, dz, r, inv_r, fi, fj


def _force_apply(g, mi, mj, dx, dy, dz, sx, sy, sz, j, ax, ay, az):
    """Pair (i, j)'s central acceleration of coefficient ``g``
    (:func:`_force_row`): m_i g (r_i - r_j) added to j's, and i's sums
    (sx, sy, sz) less m_j g (r_i - r_j) returned."""
    gi = mj * g
    gj = mi * g
    sx -= gi * dx
    ax[j] += gj * dx
    if DIM >= 2:
        sy -= gi * dy
        ay[j] += gj * dy
    if DIM == 3:
        sz -= gi * dz
        az[j] += gj * dz
    return sx, sy, sz


def _force_row(x, y, z, m, h, inv_h, cutoff, start, nc, hcut, a, b, F, ax, ay, az, plist, pcount, ok, poff, pc, fresh):
    """Each pair once for the pairs of row (a, b) (the blocks of
    :func:`_cell_spans`): the scheme's force terms, the pair acceleration added to i and,
    with m_i for m_j, taken from j; each side's kernel gradient cut at
    ``cutoff`` times its own h (see :func:`_density_row`). r = 0 (a coincident particle) has dx = 0
    and f'(0) = 0; the max() only avoids 0 / 0. Per-particle h or the cut
    Gaussian (see :func:`_density_row`): the partners the density loop kept
    as masks (``plist``, ``pcount``: :func:`mask_layout`; a superset with a
    per-particle h, see :func:`_density_row`), found by the set bits in
    order, in every cell with one h and in the cells c with ``ok[c]`` with
    a per-particle h; else those of :func:`_partners`. With the masks, a
    pair's 1 / r, F_i and F_j come from the density loop's pair cache ``pc``
    (:func:`_density_row`; no rows: none) where both particles are
    ``fresh`` (their h unchanged since; every particle with one h), and
    r = r^2 / r: the root, the division and the two kernel gradients are
    not evaluated again."""
    sig = K.sigma(DIM)
    cache = PAIR_CACHE and pc.shape[0] > 0
    row = (a * nc[1] + b) * nc[2]
    buf = np.empty(0 if SUM_ALL else 256, dtype=np.uint32)
    for c in range(nc[2]):
        end, s1, s2, s3, s4 = _cell_spans(a, b, c, nc, start)
        if not SUM_ALL:
            room = _span_room(start[row + c], end, s1, s2, s3, s4)
            if room > buf.shape[0]:
                buf = np.empty(2 * room, dtype=np.uint32)
        for i in range(start[row + c], start[row + c + 1]):
            xi = x[i]
            yi = y[i]
            zi = z[i]
            mi = m[i]
            inv_hi = inv_h[i]
            norm_i = sig * inv_hi ** (DIM + 1)
            rci2 = (cutoff * h[i]) ** 2
            ci = S.force_start(i, F)
            s = S.force_zero()
            sx = 0.0
            sy = 0.0
            sz = 0.0
            if DIM == 3:
                spans = ((i + 1, end), s1, s2, s3, s4)
            else:  # (one cell on axis 0: the rows a + 1 are empty)
                spans = ((i + 1, end), s1)
            if SUM_ALL:
                for j0, j1 in spans:
                    for j in range(np.uint64(j0), np.uint64(j1)):
                        dx, dy, dz, r, inv_r, fi, fj = _force_shapes(
                            xi, yi, zi, inv_hi, norm_i, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                        )
                        g, s = S.force_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, inv_r, fi, fj, F)
                        sx, sy, sz = _force_apply(g, mi, m[j], dx, dy, dz, sx, sy, sz, j, ax, ay, az)
            elif pcount.shape[0] > 0 and (UNIFORM_H or ok[row + c]):  # the density loop's masks (see mask_layout)
                first = start[row + c]
                l0 = end - first - 1
                w = np.int64(pcount[row + c]) + (i - first) * _mask_words(l0, s1, s2, s3, s4)
                head = True
                p = np.uint64(poff[i] if cache else 0)
                fresh_i = cache and (UNIFORM_H or fresh[i])
                for j0, j1 in spans:
                    for q in range(_words(max(j1 - j0, 0))):
                        word = np.uint64(plist[0, w + q])
                        while word != np.uint64(0):
                            j = np.uint64(j0 + 32 * q) + trailing_zeros(word)
                            if fresh_i and (UNIFORM_H or fresh[j]):
                                dx = xi - x[j]
                                dy = yi - y[j] if DIM >= 2 else 0.0
                                dz = zi - z[j] if DIM == 3 else 0.0
                                inv_r = pc[p, 0]
                                r = (dx * dx + dy * dy + dz * dz) * inv_r
                                fi = pc[p, 1]
                                fj = fi if UNIFORM_H else pc[p, 2]
                            else:
                                dx, dy, dz, r, inv_r, fi, fj = _force_shapes(
                                    xi, yi, zi, inv_hi, norm_i, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                                )
                            p += np.uint64(1)
                            g, s = S.force_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, inv_r, fi, fj, F)
                            sx, sy, sz = _force_apply(g, mi, m[j], dx, dy, dz, sx, sy, sz, j, ax, ay, az)
                            word &= word - np.uint64(1)
                    w += _words(l0 if head else max(j1 - j0, 0))
                    head = False
            else:
                count = _partners(i, xi, yi, zi, rci2, cutoff, x, y, z, h, spans, buf, 1.0)
                for k in range(count):
                    j = np.uint64(buf[k])
                    dx, dy, dz, r, inv_r, fi, fj = _force_shapes(
                        xi, yi, zi, inv_hi, norm_i, rci2, cutoff, x[j], y[j], z[j], h[j], inv_h[j]
                    )
                    g, s = S.force_both(s, ci, i, j, mi, m[j], dx, dy, dz, r, inv_r, fi, fj, F)
                    sx, sy, sz = _force_apply(g, mi, m[j], dx, dy, dz, sx, sy, sz, j, ax, ay, az)
            ax[i] += sx
            if DIM >= 2:
                ay[i] += sy
            if DIM == 3:
                az[i] += sz
            S.force_add(i, s, F)


def force_pairs(
    x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, hcut, large, B, F, ax, ay, az, copy, acc, plist, pcount, ok,
    poff, pc, fresh,
):  # fmt: skip
    """Force loop, each pair once for the pairs within each particle's block
    (:func:`_in_block`); then the pairs across it, which have a large
    particle (``large``: h > ``hcut``), each side gathering its own
    (:func:`_force_extra`): first the large particles, which flag their
    small partners, then those. ``ax, ay, az`` (N,) receive
    the pair accelerations' components (three contiguous arrays, so that
    LLVM vectorises the stores); with ``copy`` they are work space copied
    into ``acc`` (N, 3) at the end, else they are the columns of ``acc``,
    whose components beyond ``DIM`` are neither read nor written (zero in a
    run's vectors, :class:`toystar.particles.Particles`: 8 MB of writes a
    component fewer at N = 1e6).
    ``plist``, ``pcount``, ``ok``: the density loop's masks
    (:func:`mask_layout`; empty: none) and, with a per-particle h, the
    cells that take them (:func:`_force_row`); ``poff``, ``pc``, ``fresh``:
    the density loop's pair cache and the particles whose h has not changed
    since (:func:`_force_row`)."""
    n = x.shape[0]
    for i in prange(n):
        ax[i] = 0.0
        if DIM >= 2 or copy:
            ay[i] = 0.0
        if DIM == 3 or copy:
            az[i] = 0.0
        S.force_clear(i, F)
    outer = 0 if DIM == 3 else 1
    taken = np.empty(2, dtype=np.int64)  # (each phase's next row)
    taken[0] = 0  # (by hand: after np.zeros a parallel function read it back as 0)
    taken[1] = 0
    for colour in range(2):
        count = (nc[outer] - colour + 1) // 2
        for _ in prange(count):  # (a thread's first iteration takes rows until none is left)
            while True:
                t = fetch_add(taken, colour)
                if t >= count:
                    break
                u = colour + 2 * t
                if outer == 0:
                    for b in range(nc[1]):
                        _force_row(
                            x, y, z, m, h, inv_h, cutoff, start, nc, hcut, u, b, F, ax, ay, az,
                            plist, pcount, ok, poff, pc, fresh,
                        )  # fmt: skip
                else:
                    for a in range(nc[0]):
                        _force_row(
                            x, y, z, m, h, inv_h, cutoff, start, nc, hcut, a, u, F, ax, ay, az,
                            plist, pcount, ok, poff, pc, fresh,
                        )  # fmt: skip
    if not UNIFORM_H and large.shape[0] > 0:
        mark = B[6]
        # (two large particles may flag the same j from different threads:
        # both write True, so the flags do not depend on the order)
        for k in prange(large.shape[0]):
            _force_extra(large[k], x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, hcut, B, F, ax, ay, az)
        # few (0.2% of the particles in disc2d-full at 1e6): a serial loop,
        # which saves compiling another parallel one
        flagged = np.nonzero(mark)[0]
        for k in range(flagged.shape[0]):
            j = flagged[k]
            _force_extra(j, x, y, z, m, h, inv_h, cutoff, start, lo, nc, cs, hcut, B, F, ax, ay, az)
            mark[j] = False  # (consumed: clear for the next evaluation)
    for i in prange(n):
        if copy:
            acc[i, 0] = ax[i]
            acc[i, 1] = ay[i]
            acc[i, 2] = az[i]
        S.force_finish(i, F)


#: the templates that find the kept partners' masks: they read the positions,
#: h and the cells, no scheme (S) and no kernel (K), so toystar.sph.build
#: compiles them once for each dimension and kind of h (with the helpers
#: they call, whose copies the other templates have too), not for every
#: scheme, kernel and option: about 8 s of compiling a variant on a cold
#: cache (benchmarks/RESULTS.md, session 29). ``MASK_LOOPS``: those only
#: they use, which the variants' own builds leave out.
MASK_LOOPS = ("mask_layout", "_mask_row", "mask_pass")
MASK_TEMPLATES = ("_row_span", "_cell_spans", "_words", "_mask_words", "_dist2", "_mask_word", *MASK_LOOPS)

#: template name -> how build compiles its copies
TEMPLATES = {
    "_reach": "inline",
    "_density_gather_one": "serial_sum",
    "density_gather": "parallel_sum",
    "density_subset": "parallel_sum",
    "_force_sum": "inline",
    "_in_block": "inline",
    "_force_gather_one": "serial_sum",
    "force_gather": "parallel_sum",
    "_density_self": "serial_sum",
    "_row_span": "inline",
    "_cell_spans": "inline",
    "_span_room": "inline",
    "_words": "inline",
    "_mask_words": "inline",
    "mask_layout": "parallel",
    "_dist2": "inline",
    "_mask_word": "inline",
    "_partners": "inline",
    "_density_shapes": "inline",
    "_mask_row": "row_sum",
    "mask_pass": "parallel",
    "_density_row": "row_sum",
    "density_pairs": "parallel_sum",
    "_force_shapes": "inline",
    "_force_apply": "inline",
    "_force_row": "row_sum",
    "_force_extra": "serial_sum",
    "force_pairs": "parallel_sum",
}
