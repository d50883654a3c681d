"""Compile the traversals for one scheme, kernel, dimension and kind of h.

:func:`build` copies the templates of :mod:`toystar.sph.traversal` and the
marked functions of a scheme module with the names ``S`` (the compiled
scheme), ``K`` (the kernel module), ``DIM``, ``COMPACT`` and ``UNIFORM_H``
bound to constants, and compiles each copy with numba. numba treats those
names as compile-time constants: the scheme's pair functions and the kernel
inline into the loops, branches on ``DIM`` and ``UNIFORM_H`` vanish, and a
run compiles only the code it uses.

numba caches each copy on disk under its own name (``<template>__<tag>``);
the tag holds a hash of the sources the copy is built from, so editing a
scheme or a kernel never loads stale machine code. (Closures capturing the
compiled functions would inline as well, but numba keys their cache on the
pickled closure, which differs in every process, so they would recompile in
every run.)

A scheme module marks its functions with :func:`interaction` (inlined into
the traversals: pair terms and the per-particle steps around each loop) or
:func:`particle_loop` (a parallel loop over particles, called from Python
between the traversals, e.g. the equation of state).
"""

import contextlib
import functools
import hashlib
import math
import os
import types
from dataclasses import dataclass, field
from pathlib import Path

import llvmlite.binding as llvm
import numba
import numpy as np

from .. import warm
from .._numba import NOALIAS, SUM_FLAGS
from ..kernels import get_kernel
from ..neighbours.cells import clear_around_grown, large_cut, large_grid
from . import traversal

_FLAVOURS = {
    "inline": {"inline": "always"},
    "serial": {},
    "parallel": {"parallel": True},
    "serial_sum": {"fastmath": SUM_FLAGS},
    "parallel_sum": {"fastmath": SUM_FLAGS, "parallel": True},
    # serial_sum whose array arguments do not overlap where one is written
    # (toystar._numba.NOALIAS)
    "row_sum": {"fastmath": SUM_FLAGS, **({"noalias": True} if NOALIAS else {})},
}


def _mark(flavour):
    def mark(fn):
        fn._toystar_flavour = flavour
        return fn

    return mark


#: decorator: a pair interaction or per-particle step, inlined into the traversals
interaction = _mark("inline")
#: decorator: a parallel per-particle loop of a scheme, called between the traversals
particle_loop = _mark("parallel")


def _compile(fn, flavour, globs, tag, cache=True):
    """A copy of ``fn`` on the globals ``globs`` (one build's scheme,
    kernel and switches), named ``fn``'s name and ``tag``, compiled lazily
    as the ``flavour`` of :data:`_FLAVOURS`; ``cache``: kept in numba's
    on-disk cache (False: a probe compiled afresh, as the tests' check of
    the machine code does)."""
    copy = types.FunctionType(fn.__code__, globs, fn.__name__, fn.__defaults__, fn.__closure__)
    copy.__qualname__ = f"{fn.__name__}__{tag}"
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    # error_model "numpy": a division by zero gives inf or nan, as numpy's
    # would, without a check and an exception path per division; a blow-up
    # is then reported by the driver's scan of the state after the step
    return numba.njit(cache=cache, no_cfunc_wrapper=True, nogil=True, error_model="numpy", **_FLAVOURS[flavour])(copy)


def with_codegen(dispatcher, dim, sum_all):
    """Make ``dispatcher`` (a traversal called from Python) compile, or load
    from numba's cache, under :func:`_codegen`'s LLVM options for ``dim``
    and ``sum_all``, and only then: numba's hook for calls that match no
    compiled version (``_compile_for_args``) sets them, so that a call that
    runs compiled code sets none. (Set around every call, by
    :class:`Traversal`, they took 0.12 ms a step, a third of a 400-particle
    run's step: RESULTS.md, session 27.) Returns the dispatcher."""
    if not hasattr(dispatcher, "_compile_for_args"):  # (NUMBA_DISABLE_JIT)
        return dispatcher
    compile_here = dispatcher._compile_for_args

    def compile_for_args(*args, **kws):
        with _codegen(dim, sum_all):
            return compile_here(*args, **kws)

    dispatcher._compile_for_args = compile_for_args
    return dispatcher


def cache_loaded(dispatcher, key, name, tag, sum_all):
    """Make ``dispatcher`` (a traversal called from Python) run the machine
    code of numba's on-disk cache, also on a cold cache: argument types not
    in the cache are compiled in another process. Returns the dispatcher.

    numba's parallel code as just compiled in a process and the same code
    loaded from its cache in another are not the same machine code (numba
    links and optimises the parallel regions again), and with the sums'
    fast-math flags the two may round differently: a 2D force loop at
    1e-14. A run on a cold cache and its restart, or one run at 1 and 2
    threads in two processes, would then differ in the last bits, and
    loading the fresh cache entry in the compiling process itself does not
    help (numba resolves its symbols to the code already there). So the
    dispatcher's hook for calls that match no compiled version
    (``_compile_for_args``, which numba's C dispatcher looks up on the
    instance) first has :func:`toystar.warm.compile_elsewhere` compile them
    in a child process, then lets numba load them; calls that match cost
    nothing extra. Where that cannot work (no writable cache, no child
    process) numba compiles them here, as it would.

    ``key``: :func:`build`'s arguments; ``name``: the traversal's template;
    ``tag``: the :class:`Loops` name; ``sum_all``: :attr:`Loops.sum_all`
    (the LLVM options it compiles with here, :func:`with_codegen`)."""
    if not hasattr(dispatcher, "_compile_for_args"):  # (NUMBA_DISABLE_JIT)
        return dispatcher
    compile_here = with_codegen(dispatcher, key[2], sum_all)._compile_for_args

    def compile_for_args(*args, **kws):
        if not warm.IN_CHILD and not kws:
            if name in warm.HELPER_LOOPS:
                warm.wait(tag)  # (the cold-start helper compiles it: let it finish)
            sig = tuple(dispatcher.typeof_pyval(a) for a in args)
            if not warm.in_cache(dispatcher, sig):
                warm.compile_elsewhere(key, name, sig)
        return compile_here(*args, **kws)  # (loads from the cache, if the child compiled it)

    dispatcher._compile_for_args = compile_for_args
    return dispatcher


@functools.cache
def _source_hash() -> str:
    """Hash of every source a compiled copy is built from: the traversals,
    all schemes (a scheme may use another's functions), the kernels, the
    cell helpers and the equations of state. (numba's cache checks only the
    compiled function's own file.)"""
    root = Path(__file__).resolve().parent.parent
    digest = hashlib.sha1()
    for folder in ("sph", "sph/schemes", "kernels", "neighbours"):
        for path in sorted((root / folder).glob("*.py")):
            digest.update(path.read_bytes())
    for name in ("_numba.py", "eos.py"):  # (eos: the schemes call it)
        digest.update((root / name).read_bytes())
    return digest.hexdigest()[:10]


@dataclass(frozen=True)
class Loops:
    """The compiled traversals of one (scheme, kernel, dim, uniform_h) and the
    compiled scheme (``scheme``: its interactions and particle loops)."""

    name: str
    scheme: types.ModuleType
    dim: int
    uniform: bool
    density_gather: object
    density_subset: object
    force_gather: object
    density_pairs: object
    force_pairs: object
    #: the kernel vanishes at its support (else cut at the traversal's cutoff)
    compact: bool = True
    #: the pair-once rows sum every candidate (toystar.sph.traversal.SUM_ALL)
    sum_all: bool = False
    #: the density loop may keep a pair cache for the force loop
    #: (toystar.sph.traversal.PAIR_CACHE)
    pair_cache: bool = False
    #: :func:`toystar.sph.traversal.mask_layout`
    mask_layout: object = None
    #: :func:`toystar.sph.traversal.mask_pass`
    mask_pass: object = None


@functools.cache
def build(scheme_name: str, kernel_name: str, dim: int, uniform_h: bool, options: tuple = ()) -> Loops:
    """Compile (or load from numba's cache, on first use) the traversals of
    scheme ``scheme_name`` with kernel ``kernel_name`` in ``dim`` dimensions;
    ``uniform_h``: every particle has the same h. ``options``: pairs
    (NAME, bool) of the scheme's compile-time switches (its module constants
    in capitals listed in ``OPTIONS``, e.g. the standard scheme's
    ``CONDUCTIVITY``), bound like ``DIM`` so a term switched off costs nothing
    in the inner loop."""
    from .schemes import SCHEMES

    scheme_module = SCHEMES[scheme_name]
    kernel = get_kernel(kernel_name)
    digest = _source_hash()
    allowed = getattr(scheme_module, "OPTIONS", ())
    for name, _ in options:
        if name not in allowed:
            raise ValueError(f"scheme {scheme_name!r} has no compile-time option {name!r}; allowed: {list(allowed)}")
    switched = "".join(f"_{name.lower()}" for name, value in sorted(options) if value)
    consts = {
        "K": kernel.module,
        "DIM": int(dim),
        "COMPACT": kernel.support is not None,
        "UNIFORM_H": bool(uniform_h),
        "SUM_ALL": bool(uniform_h) and kernel.support is not None and getattr(scheme_module, "CHEAP_PAIRS", True),
        **{name: bool(value) for name, value in options},
    }
    consts["PAIR_CACHE"] = not consts["SUM_ALL"] and consts["DIM"] <= 2
    folded = "_tf" if _folds(dim, consts["SUM_ALL"]) else ""  # (its own cache entries: see TAIL_FOLDING)
    tag = f"{scheme_name}_{kernel_name}_{dim}d_{'uh' if uniform_h else 'vh'}{switched}{folded}_{digest}"
    # the scheme: its marked functions, compiled against each other
    scheme_globals = dict(vars(scheme_module), **consts)
    ns = types.ModuleType(f"{scheme_module.__name__}[{tag}]")
    for name, fn in list(vars(scheme_module).items()):
        flavour = getattr(fn, "_toystar_flavour", None)
        if flavour is not None and isinstance(fn, types.FunctionType):
            if flavour == "parallel":  # a particle loop: one copy for what it reads of consts
                fixed = tuple((c, consts[c]) for c in sorted(_reads(scheme_module, fn)[0] & set(consts)))
                compiled = _particle_loop(scheme_name, name, fixed, digest)
            else:
                compiled = _compile(fn, flavour, scheme_globals, tag)
            scheme_globals[name] = compiled
            setattr(ns, name, compiled)
    # the traversals, with S the compiled scheme
    trav_globals = dict(vars(traversal), S=ns, **consts)
    compiled = {}
    for name, flavour in traversal.TEMPLATES.items():
        if name in traversal.MASK_LOOPS:
            continue  # (shared by every scheme and kernel: _mask_loops)
        compiled[name] = _compile(getattr(traversal, name), flavour, trav_globals, tag)
        trav_globals[name] = compiled[name]
    mask_layout, mask_pass = _mask_loops(int(dim), bool(uniform_h), digest)
    key = (scheme_name, kernel_name, int(dim), bool(uniform_h), tuple(options))
    top = ("density_gather", "density_subset", "force_gather", "density_pairs", "force_pairs")
    sum_all = consts["SUM_ALL"]
    return Loops(
        tag, ns, int(dim), bool(uniform_h), *(cache_loaded(compiled[k], key, k, tag, sum_all) for k in top),
        compact=consts["COMPACT"], sum_all=sum_all, pair_cache=consts["PAIR_CACHE"],
        mask_layout=mask_layout, mask_pass=mask_pass,
    )  # fmt: skip


def _reads(module, fn):
    """The global names ``fn`` (a function of ``module``) reads, directly or
    through the marked functions of ``module`` it calls (:func:`interaction`,
    :func:`particle_loop`), and those functions' names: (names, callees)."""
    names, callees, todo = set(), [], [fn.__code__]
    while todo:
        code = todo.pop()
        todo.extend(c for c in code.co_consts if isinstance(c, types.CodeType))
        for name in code.co_names:
            names.add(name)
            other = getattr(module, name, None)
            if getattr(other, "_toystar_flavour", None) is not None and name not in callees:
                callees.append(name)
                todo.append(other.__code__)
    return names, callees


def _tag_value(value):
    """A compile-time constant in a cache name: a module (K) by its last name, else as an integer."""
    return value.__name__.rsplit(".", 1)[-1] if isinstance(value, types.ModuleType) else int(value)


@functools.cache
def _particle_loop(scheme_name, name, fixed, digest):
    """The particle loop ``name`` of a scheme compiled with the compile-time
    constants it reads, ``fixed`` ((NAME, value) pairs, e.g. ``DIM``; found
    by :func:`_reads`), and no others: one copy for every kernel, kind of h
    and option that leaves those the same (the standard scheme's h
    iteration, switches and Omega read ``DIM`` only; compiled for each
    variant, they were about 7 s of compiling a variant on a cold cache:
    benchmarks/RESULTS.md, session 29). ``digest``: :func:`_source_hash`."""
    from .schemes import SCHEMES

    module = SCHEMES[scheme_name]
    fn = getattr(module, name)
    globs = dict(vars(module), **dict(fixed))
    # (K, the kernel module, by its name; the switches and DIM as numbers)
    tag = "_".join([scheme_name, *(f"{c.lower()}{_tag_value(v)}" for c, v in fixed), digest])
    for callee in reversed(_reads(module, fn)[1]):  # (its marked callees first, as copies of their own)
        globs[callee] = _compile(getattr(module, callee), getattr(module, callee)._toystar_flavour, globs, tag)
    return _compile(fn, fn._toystar_flavour, globs, tag)


@functools.cache
def _mask_loops(dim, uniform_h, digest):
    """:func:`toystar.sph.traversal.mask_layout` and
    :func:`toystar.sph.traversal.mask_pass` for ``dim`` and the kind of h
    (``uniform_h``), compiled once for every scheme, kernel and option
    (:data:`toystar.sph.traversal.MASK_TEMPLATES`): they run only where the
    rows find partners (not ``SUM_ALL``), so ``PAIR_CACHE`` is that of such
    loops, DIM <= 2. ``digest``: :func:`_source_hash`, in the cache names."""
    consts = {"DIM": dim, "UNIFORM_H": uniform_h, "PAIR_CACHE": dim <= 2}
    globs = dict(vars(traversal), **consts)
    tag = f"masks_{dim}d_{'uh' if uniform_h else 'vh'}_{digest}"
    for name in traversal.MASK_TEMPLATES:
        globs[name] = _compile(getattr(traversal, name), traversal.TEMPLATES[name], globs, tag)
    return globs["mask_layout"], with_codegen(globs["mask_pass"], dim, False)


#: LLVM's loop-vectoriser interleave count for the traversals of each
#: dimension while numba compiles them (0: LLVM's own choice). In 2D the
#: pair-once rows are short (about 7 and 21 candidates for the two spans of
#: a particle), and LLVM's choice of 4 interleaved 4-wide vectors leaves
#: most candidates to the scalar remainder loop; one vector at a time is
#: faster (disc2d at N = 1e6, 2 threads: force loop 0.043 -> 0.037 s,
#: density 0.024 -> 0.022 s; cut Gaussian step -7%). In 1D it changes
#: nothing, and in 3D (longer rows) it is slower (ball3d, 1e5: 0.036 ->
#: 0.058 s), so those keep LLVM's choice.
INTERLEAVE = {1: 0, 2: 1, 3: 0}


def _has_masked_vectors():
    """Whether numba compiles for a CPU with AVX-512's masked vector loads
    and stores: the features numba is told to use (``NUMBA_CPU_FEATURES``),
    else the host's, as LLVM reports them."""
    features = numba.config.CPU_FEATURES
    if not features:
        try:
            features = llvm.get_host_cpu_features().flatten()
        except RuntimeError:
            return False
    return "+avx512f" in features.split(",")


#: the loops that sum every candidate (:attr:`Loops.sum_all`: the report
#: scheme, a compact kernel, one h) end their vector loops in masked vector
#: iterations, not a scalar remainder (LLVM's tail folding), where the CPU
#: has AVX-512: the pair-once rows are short (about 7 and 21 candidates in
#: 2D), and the scalar remainder was a large part of them (Intel Xeon VM with
#: AVX-512, N = 1e6, 2 threads: RESULTS.md, session 16). Not on a CPU with
#: AVX2 only, whose masked stores are slow and where it is not measured; not
#: for the loops that find partners first (the cut Gaussian, the standard
#: scheme, a per-particle h), whose pair terms do not vectorise and which
#: were no faster or slower with it.
#: ``TOYSTAR_TAIL_FOLDING`` = 0 or 1 overrides this (compared in RESULTS.md).
TAIL_FOLDING = {"0": False, "1": True}.get(os.environ.get("TOYSTAR_TAIL_FOLDING", ""), _has_masked_vectors())
#: the dimensions whose loops fold their tails (with :data:`TAIL_FOLDING`):
#: in 1D the density and force loops took 0.14 and 0.16 s without and
#: 0.06 s each with it, in 2D about 10% less; in 3D (longer rows) the
#: alternations disagreed, faster and slower by 10-20%, so it keeps LLVM's
#: scalar remainder
FOLD_DIMS = (1, 2)


def _folds(dim, sum_all):
    """Whether the loops of ``dim`` (summing every candidate: ``sum_all``)
    compile with tail folding (:data:`TAIL_FOLDING`, :data:`FOLD_DIMS`)."""
    return bool(sum_all) and TAIL_FOLDING and dim in FOLD_DIMS


@contextlib.contextmanager
def _codegen(dim, sum_all=False):
    """LLVM options for whatever numba compiles inside (the traversals compile
    at their first call): :data:`INTERLEAVE` for ``dim`` and, for the loops
    that sum every candidate (``sum_all``, :attr:`Loops.sum_all`), tail
    folding (:func:`_folds`), put back to LLVM's own choice afterwards so that
    no other compiled code is affected. A traversal loaded from numba's
    cache is unaffected, and so are results beyond round-off (the oracle
    tests hold at 1e-12)."""
    options = []  # (while compiling, afterwards)
    count = INTERLEAVE.get(dim, 0)
    if count:
        options.append((f"-force-vector-interleave={count}", "-force-vector-interleave=0"))
    if _folds(dim, sum_all):
        fold = "-prefer-predicate-over-epilogue="
        options.append((fold + "predicate-else-scalar-epilogue", fold + "scalar-epilogue"))
    for during, _ in options:
        llvm.set_option("", during)
    try:
        yield
    finally:
        for _, after in options:
            llvm.set_option("", after)


#: no kept partners (Traversal.keep_partners)
_NO_LIST = (np.empty((0, 1), dtype=np.uint32), np.empty(0, dtype=np.uint32))
_NO_CELLS = np.empty(0, dtype=np.bool_)
#: no per-particle radii (Traversal.keep_partners with one h)
_NO_H = np.empty(0)
#: no pair cache (Traversal.keep_partners): the offsets and a cache of no rows
_NO_CACHE = (np.zeros(1, dtype=np.int64), np.empty((0, 1)))


@dataclass
class _Kept:
    """The partners a :class:`Traversal` keeps (:meth:`Traversal.keep_partners`)
    for the force loop: the mask words and the cells' first words (see
    :func:`toystar.sph.traversal.mask_layout`), the h they were found with
    (None with one h), the pair cache's offsets (N + 1,), the mask pass's
    squared radii (N,) (a per-particle h; none with one h), the arrays' store,
    the cache's budget in bytes a particle, and, once the density loop has
    run, the pair cache (none: no rows) and ``filled``. ``changed``: the
    index arrays of the particles whose h has changed since, one a
    :meth:`Traversal.with_h` (None: any may have)."""

    masks: np.ndarray
    moff: np.ndarray
    h: np.ndarray | None
    poff: np.ndarray
    rc2: np.ndarray
    store: dict
    cache_bytes: int
    pc: np.ndarray = field(default_factory=lambda: _NO_CACHE[1])
    filled: bool = False
    changed: list | None = field(default_factory=list)


class Traversal:
    """One force evaluation's neighbour structure: the cell-sorted arrays and
    the grid, which loop family runs (gather or pair-once), and the large
    particles (h above :func:`toystar.neighbours.cells.large_cut`; none with
    one h for all).

    Parameters
    ----------
    loops : a :class:`Loops` from :func:`build`.
    x, y, z : (N,) position components in the cell order.
    m, h : (N,) masses and smoothing lengths in the cell order.
    grid : ``(start, lo, nc, cs)`` of :func:`toystar.neighbours.cells.sort_by_cell`.
    reach : stencil half-width of the gather loops.
    cutoff : interaction radius in units of h (the kernel's support, the
        Gaussian's truncation radius, or inf for all pairs).
    pair_once : run the pair-once loops (compact kernel, reach 1).
    inv_h : 1 / h, if already at hand (else computed).
    large : the large particles (ascending indices), if already at hand
        (else found).
    """

    def __init__(self, loops, x, y, z, m, h, grid, reach, cutoff, pair_once, inv_h=None, large=None):
        self.loops = loops
        self.scheme = loops.scheme
        self.x, self.y, self.z, self.m, self.h = x, y, z, m, h
        if inv_h is not None:  # (1 / h as given: with_h)
            self.inv_h = inv_h
        elif loops.uniform and len(h):  # one value, not an array a step (a read-only view of stride 0)
            self.inv_h = np.broadcast_to(np.divide(1.0, h[:1]), h.shape)
        else:
            self.inv_h = np.divide(1.0, h)
        self.start, self.lo, self.nc, self.cs = grid
        self.reach = reach
        self.cutoff = float(cutoff) if math.isfinite(cutoff) else math.inf
        self.pair_once = pair_once
        self.hcut = math.inf if loops.uniform else large_cut(self.cs, reach, self.cutoff)
        if large is not None:
            self.large = large
        elif math.isfinite(self.hcut):
            self.large = np.flatnonzero(h > self.hcut)
        else:
            self.large = np.empty(0, np.int64)
        self._large_grid = None
        self._kept = None  # (the partners kept: keep_partners, _Kept)

    def with_h(self, h, changed=None):
        """The same grid and arrays with new smoothing lengths ``h`` (the
        particles whose h grew past the cut become large), and the partners
        kept (:meth:`keep_partners`). With ``changed`` (indices) only those
        particles' h differ from this traversal's, whose 1 / h and large
        particles are then updated from theirs alone (this traversal's 1 / h
        is no longer valid), and the kept partners note them
        (:meth:`_partners_kept`)."""
        inv_h = large = None
        few = changed is not None and len(changed) <= self.FEW * len(h)
        if changed is not None and not self.loops.uniform:
            inv_h = self.inv_h
            inv_h[changed] = 1.0 / h[changed]
            large = self._large_after(h, changed) if few else None
        grid = (self.start, self.lo, self.nc, self.cs)
        t = Traversal(
            self.loops, self.x, self.y, self.z, self.m, h, grid, self.reach, self.cutoff, self.pair_once, inv_h, large
        )
        kept = t._kept = self._kept
        if kept is not None and kept.changed is not None:
            if few and sum(len(c) for c in kept.changed) + len(changed) <= self.FEW * len(h):
                kept.changed.append(changed)
            else:  # (many: the passes over every h are cheaper, and take no memory)
                kept.changed = None
        return t

    #: with_h follows the particles whose h changed (not every h) while they
    #: are at most this fraction of them (2-3% in disc2d-full's sweeps; at a
    #: run's first evaluation, from a guessed h, nearly all change in several
    #: sweeps: their indices would take more memory than the state)
    FEW = 0.125

    def _large_after(self, h, changed):
        """The large particles once the particles ``changed`` (indices) have
        the h of ``h``: this traversal's that still are and the changed that
        now are, ascending, as ``np.flatnonzero(h > hcut)`` would give them
        (the others' h are this traversal's) without a pass over every h."""
        if not math.isfinite(self.hcut):
            return self.large
        still = self.large[h[self.large] > self.hcut]
        return np.union1d(still, changed[h[changed] > self.hcut])

    #: with a per-particle h the partners kept are those within KEEP_GROW
    #: times the radius, and the force loop takes those of a cell if no h
    #: nearby has grown by more than KEEP_USE since (below KEEP_GROW by a
    #: margin far above rounding)
    KEEP_GROW = 1.02
    KEEP_USE = 1.01
    #: the density loop keeps each pair's 1 / r and kernel gradients for the
    #: force loop (:func:`toystar.sph.traversal._density_row`) where they
    #: take at most this many bytes a particle (3 doubles a pair with a
    #: per-particle h, 2 with one h: 16 and 24 pairs a particle; disc2d-full
    #: has 9): 0 keeps none. The default of :meth:`keep_partners`, and of the
    #: run file's ``pair_cache``
    CACHE_BYTES = 384

    def keep_partners(self, store, cache_bytes=None):
        """Have the next full density sweep of the pair-once loops that find
        partners (not ``Loops.sum_all``: the cut Gaussian, the standard
        scheme, a per-particle h) keep each particle's partners as masks over
        its candidates (see :func:`toystar.sph.traversal.mask_layout`), which
        the force loop reads instead of searching (the search was 40% of
        the force loop in disc2d-full and half of the cut Gaussian's).

        A per-particle h (in 2D and 3D) keeps those within KEEP_GROW times
        cutoff max(h_i, h_j), so that they hold the partners of the h the
        density iteration converges to unless an h grows by more; the extra
        partners add zeros. A particle whose h grew by more than KEEP_USE
        (in disc2d-full at 1e6 about 400, by up to 7%) may be missing from
        the partners of the particles whose pair-once block holds it: the
        force loop finds the partners itself in every cell within the
        stencil of its cell (:func:`toystar.neighbours.cells.clear_around_grown`).

        ``store``: a dict whose arrays are reused from one evaluation to the
        next; the masks grow with the candidates, never shrink. (They replace
        a list of up to 24 partners a particle, uint32: 2 words a particle
        in 2D instead of 96 bytes, which made keeping them cost a fifth of
        the density loop.) ``cache_bytes``: the most bytes a particle the
        pair cache may take (:attr:`CACHE_BYTES` if None; 0: no cache)."""
        lp = self.loops
        if not self.pair_once or lp.sum_all or (not lp.uniform and lp.dim not in (2, 3)):
            return
        cells = len(self.start) - 1
        moff = store.get("moff")
        if moff is None or moff.shape != (cells + 1,):
            moff = store["moff"] = np.empty(cells + 1, dtype=np.uint32)
        total = int(lp.mask_layout(self.start, self.nc, moff))
        if total >= 2**32:  # (offsets are uint32: find the partners afresh)
            return
        masks = store.get("pmask")
        if masks is None or masks.shape[1] < total:
            masks = store["pmask"] = np.empty((1, total + total // 8 + 64), dtype=np.uint32)
        poff = store.get("poff")
        if poff is None or poff.shape != (len(self.x) + 1,):
            poff = store["poff"] = np.empty(len(self.x) + 1, dtype=np.int64)
        rc2 = _NO_H  # (the mask pass's squared radii: with a per-particle h)
        if not lp.uniform:
            rc2 = store.get("rc2")
            if rc2 is None or rc2.shape != self.h.shape:
                rc2 = store["rc2"] = np.empty(len(self.h))
        budget = self.CACHE_BYTES if cache_bytes is None else cache_bytes
        self._kept = _Kept(masks, moff, None if lp.uniform else self.h.copy(), poff, rc2, store, budget)

    def _pair_cache(self, pairs):
        """The pair cache for ``pairs`` pairs (2 columns with one h, 3 with
        a per-particle h; from the store, grown as needed), or none where it
        would take more than the budget of :meth:`keep_partners` a particle."""
        cols = 2 if self.loops.uniform else 3
        kept = self._kept
        if not self.loops.pair_cache or pairs == 0 or 8 * cols * pairs > kept.cache_bytes * len(self.x):
            return _NO_CACHE[1]
        pc = kept.store.get("pcache")
        if pc is None or pc.shape[1] != cols or pc.shape[0] < pairs:
            pc = kept.store["pcache"] = np.empty((pairs + pairs // 8 + 64, cols))
        return pc

    def _partners_kept(self):
        """The kept partners for the force loop and, with a per-particle h,
        the cells that may use them (:meth:`keep_partners`), or empty arrays
        where none were kept."""
        kept = self._kept
        if kept is None or not kept.filled:
            return (*_NO_LIST, _NO_CELLS, *_NO_CACHE, _NO_CELLS)
        if kept.h is None:
            return kept.masks, kept.moff, _NO_CELLS, kept.poff, kept.pc, _NO_CELLS
        ok = np.ones(len(self.start) - 1, dtype=np.bool_)
        # only the particles whose h changed since can have grown or be stale
        # (two passes over every h fewer: in disc2d-full at 1e6 the Newton
        # sweeps change 2-3% of them, benchmarks/RESULTS.md, session 23)
        if kept.changed is None:
            idx = np.arange(len(self.h))
            fresh = np.equal(self.h, kept.h)
        else:
            idx = np.concatenate(kept.changed) if kept.changed else np.empty(0, np.int64)
            fresh = np.ones(len(self.h), dtype=np.bool_)
            fresh[idx] = np.equal(self.h[idx], kept.h[idx])
        clear_around_grown(
            idx, self.x, self.y, self.z, self.h, kept.h, self.KEEP_USE, self.lo, self.nc, self.cs, self.loops.dim, ok
        )
        return kept.masks, kept.moff, ok, kept.poff, kept.pc, fresh

    def large_grid(self):
        """The large particles' grid (:func:`toystar.neighbours.cells.large_grid`)
        and the flags (N,) of :func:`toystar.sph.traversal.force_pairs`, built once."""
        if self._large_grid is None:
            grid = large_grid(self.x, self.y, self.z, self.h, self.large, self.loops.dim, self.cutoff)
            # and the flags of the force loop's second pass (toystar.sph.traversal.force_pairs)
            mark = np.zeros(len(self.x) if len(self.large) else 0, dtype=np.bool_)
            self._large_grid = (*grid, mark)
        return self._large_grid

    def density(self, D, subset=None):
        """Run the scheme's density loop on its fields ``D`` (a tuple of
        arrays); with ``subset`` (indices) for those particles only. (The
        loops compile under their LLVM options: :func:`with_codegen`.)"""
        lp = self.loops
        args = (self.x, self.y, self.z, self.m, self.h, self.inv_h, self.cutoff, self.start, self.lo, self.nc, self.cs)
        if subset is not None:
            lp.density_subset(subset, *args, self.reach, self.hcut, D)
        elif self.pair_once:
            kept = self._kept
            plist, pcount = _NO_LIST if kept is None else (kept.masks, kept.moff)
            poff, pc = _NO_CACHE
            grow2 = 1.0 if self.loops.uniform or kept is None else self.KEEP_GROW**2
            if kept is not None:  # the masks first, then the pair terms walk them
                poff = kept.poff
                pairs = lp.mask_pass(
                    self.x, self.y, self.z, self.h, self.cutoff, self.start, self.nc, plist, pcount, grow2, poff,
                    kept.rc2,
                )  # fmt: skip
                pc = kept.pc = self._pair_cache(int(pairs))
            lp.density_pairs(
                self.x, self.y, self.z, self.m, self.h, self.inv_h, self.cutoff, self.start, self.nc, D,
                plist, pcount, grow2, poff, pc,
            )  # fmt: skip
            if kept is not None:
                kept.filled = True  # (the force loop may read them)
            if len(self.large):
                lp.density_subset(self.large, *args, self.reach, self.hcut, D)
        else:
            lp.density_gather(*args, self.reach, self.hcut, D)

    def force(self, F, acc):
        """Run the scheme's force loop on its fields ``F``; ``acc`` (N, 3) gets
        the pair accelerations. The pair-once loop accumulates into the
        components of an ``acc`` stored component by component
        (:func:`toystar.particles.component_array`) directly (leaving its
        components beyond the run's dimension as they are: zero, as in every
        vector of a run), and into work arrays copied to ``acc`` otherwise."""
        lp = self.loops
        args = (self.x, self.y, self.z, self.m, self.h, self.inv_h, self.cutoff, self.start, self.lo, self.nc, self.cs)
        B = self.large_grid()
        if self.pair_once:
            direct = acc.flags.f_contiguous
            ax, ay, az = acc.T if direct else np.empty((3, len(self.x)))
            lp.force_pairs(*args, self.hcut, self.large, B, F, ax, ay, az, not direct, acc, *self._partners_kept())
        else:
            lp.force_gather(*args, self.reach, self.hcut, B, F, acc)
