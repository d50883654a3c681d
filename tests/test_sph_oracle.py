"""Compiled density and acceleration equal the all-pairs numpy oracle to round-off."""

import math
import re

import numba
import numpy as np
import pytest

from toystar import _numba, eos, sph
from toystar.kernels import KERNELS
from toystar.sph import oracle


def _random_particles(rng, n, dim, varying_h, spread=1.0, h0=0.15):
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.uniform(-spread, spread, (n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = h0 * (rng.uniform(0.7, 1.3, n) if varying_h else np.ones(n))
    return pos, m, h


# The report's two kernels over every traversal option; each newer kernel in
# 2D, the quintic and Wendland C2 with a per-particle h, C4 and C6 with one h
# (the traversal is kernel-independent code, and the kernel functions
# themselves are checked against their numpy twins in every dimension in
# test_kernels.py; each extra combination costs a compilation of several
# seconds, a per-particle-h one about 10 s).
ORACLE_CASES = [
    (name, dim, mode, varying_h, reach)
    for name in ("cubic", "gaussian")
    for dim in (1, 2, 3)
    for mode in ("cells", "all_pairs")
    for varying_h in (False, True)
    for reach in (1, 2, 3)
] + [
    (name, 2, "cells", name in ("quintic", "wendland_c2"), 1)
    for name in sorted(KERNELS)
    if name not in ("cubic", "gaussian")
]


@pytest.mark.parametrize("name,dim,mode,varying_h,reach", ORACLE_CASES)
def test_compiled_equals_oracle(name, dim, mode, varying_h, reach, rng):
    kernel = KERNELS[name]
    pos, m, h = _random_particles(rng, 300, dim, varying_h)
    all_pairs = mode == "all_pairs"
    if kernel.support is not None:
        cutoff = kernel.support
    else:
        cutoff = math.inf if all_pairs else 3.0
    perm, rho, P, acc = sph.evaluate(pos, m, h, name, dim, cutoff, all_pairs, reach)
    rho_o = oracle.density(pos, m, h, kernel, dim, cutoff)[perm]
    # sums of ~100 positive terms in another order: relative round-off ~1e-15
    np.testing.assert_allclose(rho, rho_o, rtol=1e-12)
    acc_o = oracle.pressure_acceleration(pos, m, h, eos.pressure(rho_o, 0.1, 1.0), rho_o, kernel, dim, cutoff)[perm]
    scale = np.abs(acc_o).max()
    np.testing.assert_allclose(acc[:, :dim], acc_o, rtol=0, atol=1e-12 * scale)
    assert np.all(acc[:, dim:] == 0.0)


def test_pair_forces_sum_to_zero(rng):
    # antisymmetry: sum_i m_i a_i = 0 to round-off for any particle set
    pos, m, h = _random_particles(rng, 500, 2, True, h0=0.1)
    perm, rho, P, acc = sph.evaluate(pos, m, h, "cubic", 2)
    total = (m[perm][:, None] * acc).sum(0)
    assert np.abs(total).max() < 1e-13 * (m[perm][:, None] * np.abs(acc)).sum()


# cubic: every dimension, both kinds of h, two sizes; in 2D with
# per-particle h, the quintic (support 3h, where the cells follow the
# support) and one Wendland function (the others differ from it only in
# the kernel functions, checked in test_kernels.py)
PAIR_ONCE_CASES = [
    ("cubic", dim, n, varying_h) for dim in (1, 2, 3) for n in (300, 2000) for varying_h in (False, True)
]
PAIR_ONCE_CASES += [("quintic", 2, 2000, True), ("wendland_c2", 2, 2000, True)]
# the Gaussian cut at 3 h: each side's shapes set to zero past its own radius
PAIR_ONCE_CASES += [("gaussian", 2, 2000, False), ("gaussian", 2, 2000, True), ("gaussian", 3, 2000, True)]


@pytest.mark.parametrize("name,dim,n,varying_h", PAIR_ONCE_CASES)
def test_pair_once_loops_equal_oracle(name, dim, n, varying_h, rng):
    # the pair-once loops (compact or cut kernel; one h, or each side of a
    # pair with its own h) against the N x N oracle, which sums the same
    # pairs in another order
    kernel = KERNELS[name]
    cutoff = kernel.support or 3.0
    pos, m, h = _random_particles(rng, n, dim, varying_h, h0=0.15 * (300 / n) ** (1 / dim))
    perm, rho, P, acc = sph.evaluate(pos, m, h, name, dim, pair_once=True)
    rho_o = oracle.density(pos, m, h, kernel, dim, cutoff)[perm]
    np.testing.assert_allclose(rho, rho_o, rtol=1e-12)
    acc_o = oracle.pressure_acceleration(pos, m, h, eos.pressure(rho_o, 0.1, 1.0), rho_o, kernel, dim, cutoff)[perm]
    np.testing.assert_allclose(acc[:, :dim], acc_o, rtol=0, atol=1e-12 * np.abs(acc_o).max())
    assert np.all(acc[:, dim:] == 0.0)
    # each pair once with opposite signs: total momentum vanishes to round-off
    mp = m[perm][:, None]
    assert np.abs((mp * acc).sum(0)).max() < 1e-14 * (mp * np.abs(acc)).sum()


MASK_CASES = [("gaussian", 2, "report"), ("gaussian", 3, "report"), ("cubic", 3, "standard")]


@pytest.mark.parametrize("name,dim,scheme", MASK_CASES)
def test_one_h_force_loop_reads_the_density_loops_partner_masks(name, dim, scheme, rng, monkeypatch):
    # one h where the rows find partners (the cut Gaussian; the standard
    # scheme, whose pair terms are too costly to sum over every candidate):
    # the density loop marks each particle's partners among its candidates
    # (toystar.sph.build.Traversal._keep_masks) and the force loop decodes
    # them instead of searching: the same pairs in the same order, so the
    # same accelerations to the bit; and the marks are the pairs within the
    # radius, counted independently here. With the pair cache (each pair's
    # 1 / r and kernel gradients from the density loop, whose machine code
    # may round them differently: Traversal.CACHE_BYTES) the same to round-off
    from toystar.sph.build import Traversal

    n = 2000
    radius = KERNELS[name].support or 3.0
    pos, m, h = _random_particles(rng, n, dim, False, h0=0.15 * (300 / n) ** (1 / dim))
    vel = rng.normal(0.0, 0.5, (n, 3)) - 0.8 * pos
    vel[:, dim:] = 0.0
    params = {"vel": vel, "u": np.ones(n), "alpha_i": np.ones(n), "eos": "adiabatic", "gamma": 5 / 3, "alpha": 1.0}
    params["beta"] = 2.0

    def evaluate():
        if scheme == "report":
            perm, rho, _, acc = sph.evaluate(pos, m, h, name, dim, pair_once=True)
            return perm, rho, acc, acc
        perm, p = sph.evaluate(pos, m, h, name, dim, pair_once=True, scheme="standard", standard=params)
        return perm, p.rho, p.acc, np.c_[p.du, p.vsig]

    seen = []
    kept = Traversal._partners_kept

    def spy(self):
        masks, moff, ok, poff, pc, fresh = kept(self)
        seen.append((masks, moff, poff, pc))
        return masks, moff, ok, poff, pc, fresh

    monkeypatch.setattr(Traversal, "_partners_kept", spy)
    cached_run = evaluate()
    masks, moff, poff, pc = seen[-1]
    assert masks.shape[0] == 1 and moff[-1] > 0
    marked = int(np.unpackbits(masks[0, : moff[-1]].view(np.uint8)).sum())
    d = pos[:, None, :dim] - pos[None, :, :dim]
    within = (d**2).sum(-1) < (radius * h[0]) ** 2
    assert marked == (within.sum() - n) // 2
    if dim <= 2:  # (each pair cached; in 3D none: toystar.sph.traversal.PAIR_CACHE)
        assert poff[-1] == marked and pc.shape[0] >= marked
    else:
        assert pc.shape[0] == 0
    monkeypatch.setattr(Traversal, "CACHE_BYTES", 0)
    marked_run = evaluate()
    assert seen[-1][3].shape[0] == 0  # (masks, no cache)
    monkeypatch.setattr(Traversal, "keep_partners", lambda self, store, cache_bytes=None: None)
    searched_run = evaluate()
    assert seen[-1][0].shape[0] == 0  # (searched afresh)
    for a, b, c in zip(marked_run, searched_run, cached_run, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(c, b, rtol=0, atol=1e-13 * np.abs(b).max())


def test_pair_once_refuses_what_it_cannot_do(rng):
    pos, m, h = _random_particles(rng, 50, 2, True)
    with pytest.raises(ValueError, match="finite cutoff"):
        sph.evaluate(pos, m, h, "gaussian", 2, all_pairs=True, pair_once=True)
    with pytest.raises(ValueError, match="reach 1"):
        sph.evaluate(pos, m, h, "cubic", 2, reach=2, pair_once=True)


LARGE_CASES = (
    [("cubic", dim, True) for dim in (1, 2, 3)]
    + [("gaussian", 2, True)]
    + [(name, dim, False) for name in ("cubic", "gaussian") for dim in (1, 2, 3)]
)


@pytest.mark.parametrize("name,dim,pair_once", LARGE_CASES)
def test_large_particles_equal_oracle(name, dim, pair_once, rng):
    # h spread over a factor of 10 (a star's centre to its edge) and cells
    # following the median h: half the particles are large (their radius
    # reaches past the stencil) and take the wide stencil and the large
    # particles' grid (toystar.neighbours.cells.large_grid)
    kernel = KERNELS[name]
    n = 600
    pos, m, _ = _random_particles(rng, n, dim, False)
    h = 0.04 * (300 / n) ** (1 / dim) * np.exp(rng.uniform(0.0, math.log(10.0), n))
    cutoff = kernel.support if kernel.support is not None else 3.0
    perm, rho, P, acc = sph.evaluate(pos, m, h, name, dim, cutoff, pair_once=pair_once, cell_quantile=0.5)
    rho_o = oracle.density(pos, m, h, kernel, dim, cutoff)[perm]
    np.testing.assert_allclose(rho, rho_o, rtol=1e-12)
    acc_o = oracle.pressure_acceleration(pos, m, h, eos.pressure(rho_o, 0.1, 1.0), rho_o, kernel, dim, cutoff)[perm]
    np.testing.assert_allclose(acc[:, :dim], acc_o, rtol=0, atol=1e-12 * np.abs(acc_o).max())
    mp = m[perm][:, None]
    assert np.abs((mp * acc).sum(0)).max() < 1e-14 * (mp * np.abs(acc)).sum()


@pytest.mark.skipif(
    numba.config.DISABLE_JIT or numba.config.BOUNDSCHECK, reason="needs compiled code without bounds checks"
)
def test_report_rows_that_sum_every_candidate_are_vectorised():
    """The 2D report rows (cubic, one h: the study's and the yardstick's
    loops) compile to vector square roots. They compiled to scalar loops
    while the scheme's pair terms were called from inside another inlined
    helper (RESULTS.md, session 15); this copy of each row is compiled here,
    outside numba's cache, for the argument types of a run's loops and with
    its LLVM options. Where tail folding is on (a CPU with AVX-512:
    ``toystar.sph.build.TAIL_FOLDING``) the vector loops also end in masked
    loads, not a scalar remainder alone."""
    from numba.core import types as nt

    from toystar.bench import case_config
    from toystar.simulation import Simulation
    from toystar.sph.build import _codegen, _compile, _folds

    sim = Simulation(case_config("disc2d", 2000, 1, "cubic"))
    sim.advance()
    loops = sim.loops
    assert loops.sum_all and loops.dim == 2
    dp = loops.density_pairs.signatures[0]
    fp = loops.force_pairs.signatures[0]
    i64 = nt.int64
    rows = {  # (each row's arguments, from its loop's: see traversal.density_pairs and force_pairs)
        "_density_row": (*dp[:9], i64, i64, *dp[9:]),
        "_force_row": (*fp[:8], fp[9], fp[11], i64, i64, *fp[14:18], *fp[20:26]),
    }
    found, masked = {}, {}
    for name, sig in rows.items():
        fn = loops.density_pairs.py_func.__globals__[name].py_func
        probe = _compile(fn, "row_sum", fn.__globals__, "probe", cache=False)
        with _codegen(2, loops.sum_all):
            probe.compile(sig)
        ir = probe.inspect_llvm(sig)
        found[name] = sorted(set(re.findall(r"llvm\.sqrt\.v\d+f64", ir)))
        masked[name] = sorted(set(re.findall(r"llvm\.masked\.load\.v\d+f64", ir)))
    assert all(found.values()), f"vector square roots in each row's LLVM IR: {found}"
    if _folds(2, loops.sum_all):
        assert all(masked.values()), f"masked vector loads in each row's LLVM IR: {masked}"


@numba.njit(parallel=True, cache=True)
def _take_rows(count, taken_by):
    """The pair-once loops' dynamic rows (toystar.sph.traversal.density_pairs):
    each row goes to the thread that takes it from the shared counter."""
    taken = np.empty(1, dtype=np.int64)
    taken[0] = 0
    for _ in numba.prange(count):
        while True:
            t = _numba.fetch_add(taken, 0)
            if t >= count:
                break
            taken_by[t] += 1
    return taken[0]


@pytest.mark.parametrize("threads", [1, 2])
def test_fetch_add_hands_every_row_to_exactly_one_taker(threads):
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        for count in (0, 1, 7, 10_000):
            taken_by = np.zeros(count, dtype=np.int64)
            end = _take_rows(count, taken_by)
            assert np.all(taken_by == 1)
            # every iteration of the prange ends on one take past the last row
            assert end == 2 * count
    finally:
        numba.set_num_threads(before)


def test_variants_share_the_loops_that_read_no_scheme_and_no_kernel():
    # the partner masks (toystar.sph.build._mask_loops) are compiled once for
    # each dimension and kind of h, and a scheme's particle loops once for
    # the constants they read (toystar.sph.build._particle_loop): a second
    # kernel or option compiles neither again. (That sharing is sound is the
    # oracle and restart tests' part: every variant computes with these.)
    from toystar.sph.build import build

    cubic = build("standard", "cubic", 2, False)
    others = [build("standard", "quintic", 2, False), build("standard", "cubic", 2, False, (("BALSARA", True),))]
    for other in others:
        assert other.name != cubic.name
        assert other.mask_pass is cubic.mask_pass and other.mask_layout is cubic.mask_layout
        for loop in ("newton_h", "newton_h_subset", "grad_h_omega", "cullen_dehnen", "morris_monaghan"):
            assert getattr(other.scheme, loop) is getattr(cubic.scheme, loop), loop
        assert other.force_pairs is not cubic.force_pairs  # (the pair terms are the variant's own)
    # the masks differ with the kind of h and the dimension; the h iteration with the dimension
    one_h, in_3d = build("standard", "cubic", 2, True), build("standard", "cubic", 3, False)
    assert one_h.mask_pass is not cubic.mask_pass and in_3d.mask_pass is not cubic.mask_pass
    assert one_h.scheme.newton_h is cubic.scheme.newton_h and in_3d.scheme.newton_h is not cubic.scheme.newton_h
    assert build("standard", "cubic", 1, False).scheme.morris_monaghan is cubic.scheme.morris_monaghan
    # a constant in the shared copies' cache names (a loop reading the kernel would be named by it)
    from toystar.kernels import get_kernel
    from toystar.sph.build import _tag_value

    assert [_tag_value(v) for v in (get_kernel("quintic").module, True, 3)] == ["quintic", 1, 3]
