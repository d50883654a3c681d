"""Numba settings in one place.

Every compiled loop in toystar is decorated with :data:`jit` (serial) or
:data:`pjit` (parallel over particles). ``cache=True`` stores the machine code
next to the package (or in ``NUMBA_CACHE_DIR``) so a second run starts at once.
Parallel loops either gather (each particle writes only its own outputs) or
split the work into phases whose writes never overlap (the pair-once loops
of :mod:`toystar.sph.traversal`); either way every sum has a fixed order, so
results are bit-identical at any thread count.
"""

import numba
import numba.extending

# no_cfunc_wrapper: the loops are never called as C callbacks, and the
# wrapper costs compile time for every function
jit = numba.njit(cache=True, no_cfunc_wrapper=True, fastmath=False, nogil=True)
pjit = numba.njit(cache=True, no_cfunc_wrapper=True, fastmath=False, nogil=True, parallel=True)
# The SPH sums may be reassociated (vectorised) and fused (FMA). Each
# particle's sum is still computed by one thread with one instruction
# sequence, so results stay bit-identical at any thread count; NaN and inf
# keep their IEEE meaning (no 'nnan' / 'ninf'), so blow-ups are still seen.
SUM_FLAGS = {"reassoc", "contract", "nsz"}
pjit_sum = numba.njit(cache=True, no_cfunc_wrapper=True, fastmath=SUM_FLAGS, nogil=True, parallel=True)
jit_sum = numba.njit(cache=True, no_cfunc_wrapper=True, fastmath=SUM_FLAGS, nogil=True)
inline = numba.njit(cache=True, no_cfunc_wrapper=True, fastmath=False, inline="always")
prange = numba.prange


@numba.extending.intrinsic
def popcount(typingctx, word):
    """Set bits of an integer ``word`` (LLVM's ctpop: one instruction on a
    CPU with popcnt), for compiled code."""
    if not isinstance(word, numba.types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.ctpop(args[0])

    return word(word), codegen


@numba.extending.intrinsic
def fetch_add(typingctx, counter, k):
    """Atomically add 1 to ``counter[k]`` (an int64 array) and return the
    value it held (LLVM's ``atomicrmw add``), for compiled code: the rows
    of a parallel loop handed out one at a time to whichever thread is free
    (:func:`toystar.sph.traversal.density_pairs`)."""
    if not (
        isinstance(counter, numba.types.Array)
        and counter.dtype == numba.types.int64
        and isinstance(k, numba.types.Integer)
    ):
        return None

    def codegen(context, builder, signature, args):
        from numba.core import cgutils

        arrty, kty = signature.args
        ary = context.make_array(arrty)(context, builder, args[0])
        idx = context.cast(builder, args[1], kty, numba.types.intp)
        ptr = cgutils.get_item_pointer(context, builder, arrty, ary, [idx], wraparound=False)
        one = context.get_constant(numba.types.int64, 1)
        return builder.atomic_rmw("add", ptr, one, "monotonic")

    return numba.types.int64(counter, k), codegen


def _noalias_option() -> bool:
    """Teach numba's CPU target the option ``noalias``: its compiler has the
    flag (``Flags.noalias``: every pointer argument of the compiled function
    marked LLVM ``noalias``, C's ``restrict``), but ``njit`` does not take
    it. Returns whether the option is available (False on a numba without
    the flag: the loops then compile without it, as before)."""
    from numba.core import compiler, cpu, options

    if not hasattr(compiler.Flags, "noalias"):
        return False
    if not hasattr(cpu.CPUTargetOptions, "noalias"):
        cpu.CPUTargetOptions.noalias = options.TargetOptions.Mapping("noalias")
    return True


#: ``noalias`` may be passed to ``numba.njit`` (see :func:`_noalias_option`).
#: The pair-once rows take it (:mod:`toystar.sph.traversal`): no array they
#: write is reachable through another of their arguments, and LLVM may then
#: keep loads ahead of the pair's stores (disc2d force loop: 10% faster).
NOALIAS = _noalias_option()


#: the most threads a run may take in this process (None: all of numba's); a
#: worker of a sweep's cluster sets it to its share of the cores
MAX_THREADS = None


#: particles a thread takes at least when the run picks its own thread count
#: (``threads = 0``). Below 2 x this the loops run on one thread: a step of
#: a small run is a few short parallel regions, each closed by a barrier
#: that waits on every thread. On an idle 2-core machine two threads gain
#: nothing at 100-300 particles and 1.0-1.2x at 1000 (``toystar bench``,
#: RESULTS.md); on a busy one (another process computing on both cores) a
#: 200-particle run was 10x slower on two threads than on one.
PARTICLES_PER_THREAD = 1000


def set_threads(n: int, particles: int | None = None) -> int:
    """Set the number of threads of the parallel loops; 0 means automatic:
    all cores (or :data:`MAX_THREADS`, when set), but no more than one
    thread per :data:`PARTICLES_PER_THREAD` of ``particles`` (when given).

    Returns the number of threads in use.
    """
    top = numba.config.NUMBA_NUM_THREADS if MAX_THREADS is None else min(MAX_THREADS, numba.config.NUMBA_NUM_THREADS)
    if n and n > 0:
        want = min(int(n), top)
    elif particles is not None:
        want = max(1, min(top, int(particles) // PARTICLES_PER_THREAD))
    else:
        want = top
    numba.set_num_threads(want)
    return numba.get_num_threads()
