"""Compile a cold run's loops on two cores: a helper process compiles the
force side while the run compiles its sort and density loops.

A run on a new install (an empty numba cache) compiles its loops at their
first call, one after the other, on one core: the sort, the density loop,
the force loop, the integrator's passes. They are independent compilations,
and numba keeps each in its on-disk cache and looks there before it
compiles. So :func:`start` launches a helper process (``python -m
toystar.warm``) that builds the same run on a handful of the run's
particles and compiles the force side: the pair-once density loop's row
function first (the largest part of that loop, which the run compiles
meanwhile), then the force loop, the external forces and one step of the
integrator. The helper's sort and density are stand-ins that compile
nothing else (one cell for all particles, every density field 1). When the
run reaches its force loop, :func:`wait` lets the helper finish, and numba
loads the helper's machine code.

(A second helper for the density side, leaving the run only its sort,
was slower on two cores: three processes compiling on two cores; it is
left out.)

The helper's results are thrown away; only its compiled code is kept, the
code the run would have compiled (the same functions, argument types and
LLVM options; tests/test_warm.py checks that the run loads its force loop
from the cache and computes, bit for bit, what a run on a warm cache
computes). A helper that fails costs nothing but its time: the run
compiles whatever is not in the cache, as without one.

A helper starts only where it can help: the run's force loop not yet in
numba's cache, at least two cores for this process, caching possible
(``NUMBA_DISABLE_JIT`` unset), not inside a sweep's worker (which shares
its cores out), and not with ``TOYSTAR_WARM=0`` in the environment.
"""

import contextlib
import os
import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

import numba
import numpy as np

from . import _numba

#: particles of the helper's copy of the run, at most
HELPER_PARTICLES = 64
#: seconds the run waits for the helper at its first force loop; past that
#: it compiles the rest itself
WAIT_SECONDS = 120.0

#: whether this process is one of those below (it compiles what it needs itself)
IN_CHILD = os.environ.get("TOYSTAR_CHILD") == "1"
#: the traversals the helper compiles (a run waits for it before it compiles them)
HELPER_LOOPS = ("force_pairs", "force_gather")

_pending = {}  # Loops.name -> (Popen, payload path)


def _cores():
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # (not on every platform)
        return os.cpu_count() or 1


def in_cache(dispatcher, sig=None):
    """Whether numba's on-disk cache holds ``dispatcher`` compiled for the
    argument types ``sig``, or for any (``sig`` None: its index file
    exists). Unknown numba internals count as cached for any (so that no
    helper starts) and as not cached for ``sig`` (so that it is compiled)."""
    try:
        cache = dispatcher._cache
        if sig is None:
            return os.path.exists(cache._cache_file._index_path)
        return cache._index_key(sig, dispatcher.targetctx.codegen()) in cache._cache_file._load_index()
    except (AttributeError, TypeError, OSError):
        return sig is None


def wanted(sim):
    """Whether a helper would speed up ``sim``'s first evaluation (see the
    module's docstring)."""
    if os.environ.get("TOYSTAR_WARM", "1") == "0" or numba.config.DISABLE_JIT or IN_CHILD:
        return False
    if _numba.MAX_THREADS is not None or _cores() < 2:
        return False
    loops = sim.loops
    force = loops.force_pairs if sim.pair_once else loops.force_gather
    return loops.name not in _pending and not in_cache(force)


def start(sim):
    """Launch the helper for ``sim`` (a :class:`~toystar.simulation.Simulation`
    being set up) if it is :func:`wanted`; returns whether one started."""
    if not wanted(sim):
        return False
    p, cfg = sim.p, sim.cfg
    pick = np.unique(np.linspace(0, p.n - 1, min(p.n, HELPER_PARTICLES)).astype(np.int64))
    payload = {
        "source": cfg._source if cfg._source is not None else cfg.to_dict(),
        "base": cfg._base,
        "arrays": {name: getattr(p, name)[pick].copy() for name in ("pos", "vel", "mass", "h", "body")},
        "name": sim.loops.name,
    }
    fd, path = tempfile.mkstemp(prefix="toystar-warm-", suffix=".pickle")
    with os.fdopen(fd, "wb") as f:
        pickle.dump(payload, f)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-m", "toystar.warm", path],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            env=_child_env(),
        )
    except OSError:
        os.unlink(path)
        return False
    _pending[sim.loops.name] = (proc, path)
    return True


def wait(name):
    """Let the helper of the loops ``name``, if one runs, finish (at most
    :data:`WAIT_SECONDS`; then it is stopped)."""
    entry = _pending.pop(name, None)
    if entry is None:
        return
    proc, path = entry
    try:
        proc.wait(timeout=WAIT_SECONDS)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)


#: seconds a compile server (:func:`compile_elsewhere`) waits for the next job before it exits
SERVER_IDLE_SECONDS = 60.0

_server = None  # the compile server of this process (subprocess.Popen), once started


def _child_env():
    """The environment of a child: no helpers of its own, and this toystar
    first on the path (the one this process imported)."""
    env = dict(os.environ, TOYSTAR_WARM="0", TOYSTAR_CHILD="1")
    root = str(Path(__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def compile_elsewhere(key, name, sig):
    """Compile the traversal ``name`` of ``build(*key)``
    (:func:`toystar.sph.build.build`) for the argument types ``sig`` in
    another process, into numba's cache (:func:`toystar.sph.build.cache_loaded`
    says why). Returns whether that succeeded.

    The process is a compile server (``python -m toystar.warm --serve``),
    started at the first job and kept for the next ones (a run on a cold
    cache has several loops to compile, the test suite dozens), so that
    numba's imports are paid once; it exits when this process does, or
    after :data:`SERVER_IDLE_SECONDS` without a job (a later job starts
    another)."""
    global _server
    try:
        job = pickle.dumps({"key": key, "name": name, "sig": sig})
    except (pickle.PicklingError, TypeError, AttributeError):
        return False
    for _ in range(2):  # (a server that exited idle: start another, once)
        if _server is None or _server.poll() is not None:
            try:
                _server = subprocess.Popen(
                    [sys.executable, "-m", "toystar.warm", "--serve"],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.DEVNULL,
                    env=_child_env(),
                )
            except OSError:
                _server = None
                return False
        try:
            _server.stdin.write(len(job).to_bytes(8, "little") + job)
            _server.stdin.flush()
            reply = _server.stdout.read(1)
        except (OSError, ValueError):
            reply = b""
        if reply:
            return reply == b"1"
        with contextlib.suppress(OSError):
            _server.kill()
            _server.wait()
        _server = None
    return False


def _serve():
    """The compile server: jobs (8-byte length, pickle) on stdin, one byte
    back on stdout per job (1: compiled into the cache, 0: failed)."""
    import select

    from .sph.build import _codegen, build

    reply = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # (anything printed goes to stderr, not into the replies)
    inp = sys.stdin.buffer.raw  # (unbuffered: select sees every byte not read yet)

    def read(n):
        data = b""
        while len(data) < n:
            more = inp.read(n - len(data))
            if not more:
                break
            data += more
        return data

    while True:
        with contextlib.suppress(OSError, ValueError):
            if not select.select([inp], [], [], SERVER_IDLE_SECONDS)[0]:
                return  # idle
        head = read(8)
        if len(head) < 8:
            return  # the run has ended
        try:
            job = pickle.loads(read(int.from_bytes(head, "little")))
            key = job["key"]
            loops = build(*key)
            dispatcher = getattr(loops, job["name"])
            with _codegen(key[2], loops.sum_all):
                dispatcher.compile(job["sig"])
            ok = b"1"
        except Exception:
            ok = b"0"
        reply.write(ok)
        reply.flush()


# ---- the helper process ------------------------------------------------------


def _one_cell(pos, dim, cell_size, max_cells, bounds=None):
    """Stand-in for :func:`toystar.neighbours.cells.sort_by_cell`, with the
    same types: every particle in one cell, in the order given."""
    n = len(pos)
    return (
        np.arange(n, dtype=np.int32),
        np.array([0, n], dtype=np.int64),
        np.zeros(3),
        np.ones(3, dtype=np.int64),
        float(cell_size),
    )


def _fill_density(self, D, subset=None):
    """Stand-in for :meth:`toystar.sph.build.Traversal.density`: every field
    1. Its first call compiles the pair-once density loop's row function
    first of all (called for one row, with the argument types the loop
    passes), so that the run, compiling that loop meanwhile, loads its
    largest part from the cache."""
    from .sph.build import _NO_CACHE, _NO_LIST, _codegen

    if self.pair_once and not _density_row_done:
        _density_row_done.append(True)
        row = self.loops.density_pairs.py_func.__globals__["_density_row"]
        with _codegen(self.loops.dim, self.loops.sum_all):  # (the LLVM options the loop compiles with)
            row(self.x, self.y, self.z, self.m, self.h, self.inv_h, self.cutoff, self.start, self.nc, 0, 0, D,
                *_NO_LIST, 1.0, *_NO_CACHE)  # fmt: skip
    for field in D:
        field[...] = 1


_density_row_done = []


def _helper(path):
    from . import simulation
    from .config import parse_config
    from .particles import Particles
    from .sph.build import Traversal

    with open(path, "rb") as f:
        payload = pickle.load(f)
    with contextlib.suppress(OSError):
        os.unlink(path)
    # the sort compiles in the run itself (it needs it first)
    simulation.sort_by_cell = _one_cell
    Particles.reorder = lambda self, perm: None
    Traversal.density = _fill_density
    cfg = parse_config(payload["source"], "warm-up copy", base=payload["base"])
    a = payload["arrays"]
    p = Particles.create(a["pos"], a["vel"], a["mass"], a["h"], a["body"])
    with np.errstate(all="ignore"):
        sim = simulation.Simulation(cfg, particles=p)  # compiles the force side
        if sim.loops.name == payload["name"]:
            sim.advance()  # and the integrator's passes


if __name__ == "__main__":
    if sys.argv[1] == "--serve":
        _serve()
    else:
        with contextlib.suppress(Exception):  # (the stand-ins' state may blow up: only the code counts)
            _helper(sys.argv[1])
