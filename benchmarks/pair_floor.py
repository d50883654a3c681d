"""How fast plain C does disc2d-full's pair terms (issue 7's 2x bound).

    python benchmarks/pair_floor.py [--n 1e6] [--repeats 5] [--yardstick DIR]

Builds ``toystar bench --case disc2d-full`` at N particles and one thread,
takes two steps, and captures the third step's force evaluation: the
traversal (cell order, converged h) and the force loop's inputs and
outputs. Then, on that state:

* toystar's own loops, timed at one thread: the full density sweep
  (``Traversal.density``: the mask pass, the pair terms, the large
  particles) and the force loop (``Traversal.force``), best of
  ``--repeats``;
* the same pair terms in plain C (``benchmarks/pair_floor.c``, built
  here with gcc ``-O3 -march=native -ffast-math``, serial), over the exact
  pair list r < 2 max(h_i, h_j) (scipy's cKDTree: no search is timed in
  C): the density sums with the pair cache's stores, and the force loop
  reading the cache and (``force_fresh``) computing the kernel again;
* the same terms in the gather form (``density_gather``, ``force_gather``:
  every pair twice, once from each side, the kernels evaluated afresh),
  whose inner loops have no stores and vectorise (``#pragma omp simd``):
  what SIMD at full occupancy buys against the scalar pair-once loops.

The C results are checked against toystar's (rho, a_x, du/dt of the
pair-once terms, rho and a_x of the gather form, to 1e-10 of their largest
value; exits 1 otherwise), so both did the same arithmetic.
With ``--yardstick DIR`` (the team's C step: ``sph.c``, ``make_ic.py``)
the C report-physics step is timed at the same N and one thread too, and
``floor_ratio`` = (C density + C force) / C step says how many C report
steps the pair terms of disc2d-full alone take: a bound below that is
out of reach for any code doing these terms pair by pair. Prints a table
and writes ``benchmarks/results/pair_floor.json``.
"""

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


class Capture:
    """The standard scheme with its ``forces`` wrapped: the traversal and
    copies of the force loop's fields (after the loop) are kept."""

    def __init__(self, scheme):
        self._scheme = scheme
        self.seen = None

    def __getattr__(self, name):
        return getattr(self._scheme, name)

    def forces(self, t, p, work, cfg, **kw):
        loop = t.force

        def force(F, acc):
            loop(F, acc)
            self.seen = (t, tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in F), np.array(acc))
            del t.force  # (the loop itself from now on: the copies took some 15 ms a call)

        t.force = force
        return self._scheme.forces(t, p, work, cfg, **kw)


def capture(n):
    """disc2d-full at ``n`` and one thread after two steps; returns the
    third step's traversal, force fields and pair accelerations."""
    from toystar.bench import case_config
    from toystar.simulation import Simulation

    cfg = case_config("disc2d-full", n, 1, "cubic")
    if cfg.balsara or cfg.conductivity:
        sys.exit("pair_floor: the C terms have no Balsara factor and no conductivity; disc2d-full now has one")
    sim = Simulation(cfg)
    sim.advance()
    sim.advance()
    shim = sim.scheme = Capture(sim.scheme)
    sim.advance()
    return shim.seen


def pairs_of(x, y, h):
    """The pairs r < 2 max(h_i, h_j), each once, as CSR over i of the
    partners j > i (off (N + 1,) int64, pj int32)."""
    from scipy.spatial import cKDTree

    n = len(x)
    pts = np.column_stack([x, y])
    tree = cKDTree(pts)
    keys = []
    for a in range(0, n, 100_000):
        b = min(n, a + 100_000)
        found = tree.query_ball_point(pts[a:b], 2.0 * h[a:b], return_sorted=False)
        lens = np.fromiter((len(f) for f in found), np.int64, b - a)
        j = np.fromiter((k for f in found for k in f), np.int64, int(lens.sum()))
        i = np.repeat(np.arange(a, b), lens)
        keep = i != j
        lo, hi = np.minimum(i[keep], j[keep]), np.maximum(i[keep], j[keep])
        keys.append(lo * n + hi)
    key = np.unique(np.concatenate(keys))
    i, j = key // n, key % n
    return csr(i, j, n)


def csr(i, j, n):
    """Offsets (N + 1,) int64 and partners int32 of the pairs (i, j), sorted by i then j."""
    order = np.lexsort((j, i))
    off = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(i, minlength=n), out=off[1:])
    return off, j[order].astype(np.int32)


def both_sides(off, pj):
    """Every partner of each particle (the gather form's list) from the pairs j > i of :func:`pairs_of`."""
    n = len(off) - 1
    i = np.repeat(np.arange(n), np.diff(off))
    j = pj.astype(np.int64)
    return csr(np.concatenate([i, j]), np.concatenate([j, i]), n)


def time_toystar(t, F, repeats):
    """Best of ``repeats`` of toystar's density sweep and force loop on ``t``;
    returns the two times, rho and du/dt (the force loop writes ``F[5]``)."""
    from types import SimpleNamespace

    from toystar.particles import component_array
    from toystar.sph.schemes import standard

    n = len(t.x)
    p = SimpleNamespace(rho=np.empty(n), vpred=F[0])
    work = standard.work_arrays(n, 2)
    best_d = best_f = math.inf
    acc = component_array(n)
    for _ in range(repeats):
        s = time.perf_counter()
        standard.density(t, p, work, None)
        best_d = min(best_d, time.perf_counter() - s)
        s = time.perf_counter()
        t.force(F, acc)
        best_f = min(best_f, time.perf_counter() - s)
    return best_d, best_f, p.rho, F[5]


def build(work):
    gcc = shutil.which("gcc")
    if gcc is None:
        sys.exit("pair_floor: gcc is not on the PATH; it is needed to build benchmarks/pair_floor.c")
    exe = work / "pair_floor"
    flags = ["-O3", "-march=native", "-ffast-math", "-fopenmp-simd"]
    cmd = [gcc, *flags, "-o", str(exe), str(HERE / "pair_floor.c"), "-lm"]
    subprocess.run(cmd, check=True)
    return exe


def run_c(exe, work, t, F, repeats):
    """Write the state to ``work``, run the C terms; returns their timings
    and rho sum, a_x, du/dt."""
    n = len(t.x)
    off, pj = pairs_of(t.x, t.y, t.h)
    fields = {
        "x": t.x, "y": t.y, "m": t.m, "inv_h": t.inv_h, "vx": F[0][:, 0], "vy": F[0][:, 1],
        "pr": F[1], "rho": F[2], "cs": F[3], "alpha": F[4],
    }  # fmt: skip
    for name, a in fields.items():
        np.ascontiguousarray(a, dtype=np.float64).tofile(work / f"{name}.bin")
    off.tofile(work / "off.bin")
    pj.tofile(work / "pj.bin")
    goff, gpj = both_sides(off, pj)
    goff.tofile(work / "goff.bin")
    gpj.tofile(work / "gpj.bin")
    cmd = [str(exe), str(work), str(n), str(len(pj)), str(repeats), repr(float(F[7]))]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"pair_floor: the C terms failed ({out.returncode}): {out.stderr.strip()}")
    timing = json.loads(out.stdout.strip().splitlines()[-1])
    result = {name: np.fromfile(work / f"{name}.bin") for name in ("rho_sum", "ax", "du", "rho_gather", "ax_gather")}
    return timing, result, len(pj)


def yardstick_step(source, n):
    """The yardstick's C step at ``n`` and one thread (benchmarks/yardstick.py)."""
    sys.path.insert(0, str(HERE))
    import yardstick

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = yardstick.build(Path(source), work)
        ic = work / "ic.bin"
        subprocess.run([sys.executable, str(Path(source) / "make_ic.py"), str(n), str(ic)], check=True)
        return yardstick.run_c(exe, ic, n, 1)


def relative(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=float, default=1e6, help="particles (default 1e6)")
    ap.add_argument("--repeats", type=int, default=5, help="timings of each loop, the best kept (default 5)")
    ap.add_argument("--yardstick", type=Path, help="the yardstick's folder: time its C step too")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "pair_floor.json", help="where the JSON goes")
    args = ap.parse_args(argv)
    if args.n < 1000 or not 1 <= args.repeats <= 1000:
        ap.error(f"--n {args.n:g}, --repeats {args.repeats}: need n >= 1000 and 1 <= repeats <= 1000")
    if args.yardstick is not None and not (args.yardstick / "sph.c").is_file():
        ap.error(f"--yardstick {args.yardstick}: no sph.c there; the folder must hold the yardstick")
    n = int(args.n)
    t, F, acc = capture(n)
    td, tf, rho, du = time_toystar(t, F, args.repeats)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build(work)
        timing, c, pairs = run_c(exe, work, t, F, args.repeats)
    sigma = 10.0 / (7.0 * math.pi)
    errors = {
        "rho": relative(sigma * t.inv_h**2 * (c["rho_sum"] + t.m), rho),
        "ax": relative(c["ax"], acc[:, 0]),
        "du": relative(c["du"], du),
        "rho_gather": relative(sigma * t.inv_h**2 * (c["rho_gather"] + t.m), rho),
        "ax_gather": relative(c["ax_gather"], acc[:, 0]),
    }
    out = {
        "n": n,
        "pairs": pairs,
        "pairs_per_particle": pairs / n,
        "large": len(t.large),
        "toystar": {"density": td, "force": tf},
        "c": timing,
        "max_relative_difference": errors,
    }
    if args.yardstick is not None:
        out["yardstick_step"] = yardstick_step(args.yardstick, n)["t_total"]
        out["floor_ratio"] = (timing["density_min"] + timing["force_min"]) / out["yardstick_step"]
    ns = 1e9 / pairs
    print(f"disc2d-full, N = {n}, one thread: {pairs} pairs ({pairs / n:.2f} a particle), {len(t.large)} large")
    print(f"{'loop':<10} {'toystar ms':>11} {'C ms':>8} {'toystar ns/pair':>16} {'C ns/pair':>10}")
    for name, ts, cs in (("density", td, timing["density_min"]), ("force", tf, timing["force_min"])):
        print(f"{name:<10} {1e3 * ts:11.1f} {1e3 * cs:8.1f} {ts * ns:16.1f} {cs * ns:10.1f}")
    for name, key in (("force, no cache", "force_fresh"), ("density, gather", "density_gather")):
        print(f"{name:<16} {'':5} {1e3 * timing[key + '_min']:8.1f} {'':16} {timing[key + '_min'] * ns:10.1f}")
    print(f"{'force, gather':<16} {'':5} {1e3 * timing['force_gather_min']:8.1f} {'':16} ", end="")
    print(f"{timing['force_gather_min'] * ns:10.1f}")
    if "floor_ratio" in out:
        step = out["yardstick_step"]
        print(f"C report step {1e3 * step:.1f} ms; C pair terms / C step = {out['floor_ratio']:.2f}")
    print("largest difference C - toystar, relative:", ", ".join(f"{k} {v:.1e}" for k, v in errors.items()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1) + "\n")
    if max(errors.values()) > 1e-10:
        sys.exit("pair_floor: the C terms differ from toystar's by more than 1e-10: not the same arithmetic")


if __name__ == "__main__":
    main()
