"""``toystar bench``: seconds per full SPH step on standard cases.

A step is the whole leapfrog step: cell sort, density, pressure, pressure
force, damping and gravity, kicks and drift. Each case is a uniform random
disc (``disc2d``) or ball (``ball3d``) of radius 0.75 and mass 2 with
h = 1.2 mean spacings, P = 0.1 rho^2, damping 1 and equilibrium gravity;
``disc2d-full`` adds adaptive h (eta = 1.2), Monaghan viscosity with the
Cullen-Dehnen switch, the energy equation and Courant steps (the standard
scheme; issue 7's definition). ``binary2d`` is ``disc2d``'s particles in
two stars side by side along x, the second half the first's radius with a
quarter of its particles (the same spacing and h): the rows of the
pair-once loops then hold unequal work, which the threads must share out.
Timings are the median of ``repeats`` steps after one warm-up step; the
first force evaluation (JIT compilation or cache load) is reported
separately. The standard table runs each case in a fresh process so that
the peak memory (the process's high-water mark after the timed steps,
Python and numba included) is that case's; bytes per particle are that
peak less the high-water mark before the case starts (the interpreter with
toystar and numba loaded), over N.
"""

import json
import math
import resource
import statistics
import subprocess
import sys
import time

CASES = {"disc2d": 2, "ball3d": 3, "rod1d": 1, "disc2d-full": 2, "binary2d": 2}
#: what a "-full" case adds to its base case: the physics of the standard
#: scheme (adaptive h, Monaghan viscosity with the Cullen-Dehnen switch, the
#: energy equation, Courant steps)
FULL = {
    "smoothing_length": "adaptive",
    "viscosity": "monaghan",
    "viscosity_switch": "cullen_dehnen",
    "eos": "adiabatic",
    "dt": "courant",
    "t_end": 1e9,
    "output_interval": 1e9,
}


def case_config(case, n, threads, kernel):
    from .config import parse_config

    dim = CASES[case]
    R = 0.75
    volume = {1: 2 * R, 2: math.pi * R**2, 3: 4.0 / 3.0 * math.pi * R**3}[dim]
    body = [{"n_particles": n, "mass": 2.0, "radius": R}]
    if case == "binary2d":  # (areas 1 : 1/4, particles and masses 4 : 1)
        volume *= 1.25
        small = n // 5
        body = [
            {"n_particles": n - small, "mass": 2.0 * (n - small) / n, "radius": R, "center": [-1.0, 0.0]},
            {"n_particles": small, "mass": 2.0 * small / n, "radius": 0.5 * R, "center": [1.0, 0.0]},
        ]
    h = 1.2 * (volume / n) ** (1.0 / dim)
    data = {
        "dim": dim,
        "kernel": kernel,
        "neighbours": "cells",
        "smoothing_length": h,
        "dt": 1e-4,
        "steps": 1000,
        "k": 0.1,
        "n": 1.0,
        "damping": 1.0,
        "gravity": "equilibrium",
        "threads": threads,
        "body": body,
    }
    if case.endswith("-full"):
        data.update(FULL)
        del data["steps"]
    return parse_config(data, f"bench case {case}")


def bench_case(case, n, threads, kernel="cubic", repeats=5):
    """Time one case in this process; returns a JSON-able dict."""
    import numba
    import numpy as np

    from . import __version__
    from .neighbours.cells import neighbour_counts
    from .simulation import Simulation

    if case not in CASES:
        raise ValueError(f"unknown bench case {case!r}; allowed: {sorted(CASES)}")
    cfg = case_config(case, n, threads, kernel)
    idle = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # the interpreter with toystar, numba
    t0 = time.perf_counter()
    sim = Simulation(cfg)
    first = time.perf_counter() - t0
    sim.advance()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        sim.advance()
        times.append(time.perf_counter() - t)
    sec = statistics.median(times)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # before the count below
    nb = float(np.mean(neighbour_counts(sim.p.pos, sim.cutoff * float(np.median(sim.p.h)), sim.dim)))
    return {
        "case": case,
        "dim": sim.dim,
        "kernel": kernel,
        "n_particles": n,
        "threads": numba.get_num_threads(),
        "seconds_per_step": sec,
        "best_seconds_per_step": min(times),
        "ns_per_pair": 1e9 * sec / (n * nb) if nb > 0 else None,  # (None: no pairs, e.g. N = 1)
        "neighbours_per_particle": nb,
        "first_call_seconds": first,
        "peak_rss_mb": peak,
        "idle_rss_mb": idle,
        "bytes_per_particle": (peak - idle) * 2**20 / n,
        "repeats": repeats,
        "toystar": __version__,
        "numba": numba.__version__,
        "numpy": np.__version__,
    }


def standard_cases(large=False):
    """(case, n, threads, kernel) of the standard table."""
    sizes = [10_000, 100_000, 1_000_000] + ([4_000_000] if large else [])
    out = []
    for case in ("disc2d", "ball3d"):
        for kernel in ("cubic", "gaussian"):
            for n in sizes:
                for threads in (1, 2):
                    out.append((case, n, threads, kernel))
    return out


def run_in_subprocess(case, n, threads, kernel, repeats=5):
    """Run one case in a fresh interpreter and return its JSON result."""
    cmd = [sys.executable, "-m", "toystar.bench", case, str(n), str(threads), kernel, str(repeats)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def _cell(value, width, spec):
    """``value`` formatted to ``spec`` in ``width`` columns; None as "-"."""
    return f"{'-':>{width}}" if value is None else f"{value:>{width}{spec}}"


def print_table(results, echo=print):
    head = (
        f"{'case':11} {'kernel':8} {'N':>9} {'thr':>3} {'s/step':>9} {'ns/pair':>8} {'nb/part':>7} "
        f"{'first s':>7} {'RSS MB':>7} {'B/part':>6}"
    )
    echo(head)
    echo("-" * len(head))
    for r in results:
        echo(
            f"{r['case']:11} {r['kernel']:8} {r['n_particles']:>9d} {r['threads']:>3d} "
            f"{r['seconds_per_step']:>9.4f} {_cell(r['ns_per_pair'], 8, '.2f')} {r['neighbours_per_particle']:>7.1f} "
            f"{r['first_call_seconds']:>7.2f} {r['peak_rss_mb']:>7.0f} {r.get('bytes_per_particle', math.nan):>6.0f}"
        )


if __name__ == "__main__":
    case, n, threads, kernel, repeats = sys.argv[1:6]
    print(json.dumps(bench_case(case, int(n), int(threads), kernel, int(repeats))))
