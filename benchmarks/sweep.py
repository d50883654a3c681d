"""Sweep of 8 runs on a 2-worker LocalCluster against the same 8 runs one after another.

    python benchmarks/sweep.py [--steps 600] [--n 1500]

Prints the wall time of each, their ratio, and the cluster's start-up cost
(LocalCluster + Client + the first task's round trip). The sequential runs
use all the cores (threads = 0); the sweep gives each of its workers
cores / workers threads. Runs: a 2D star, adaptive h, viscosity, the energy
equation, damping; 4 values of n x 2 masses.
"""

import argparse
import shutil
import tempfile
import time
from pathlib import Path

from toystar.config import parse_config
from toystar.runner import start_run
from toystar.sweep import load_sweep, run_sweep

BASE = """
dim = 2
smoothing_length = "adaptive"
viscosity = "monaghan"
eos = "adiabatic"
dt = 0.004
steps = {steps}
output_every = 50
damping = 0.5
gravity = "equilibrium"
[[body]]
n_particles = {n}
lattice = "hexagonal"
"""

SWEEP = """
base = "base.toml"
[[axis]]
key = "n"
values = [0.8, 1.0, 1.2, 1.5]
[[axis]]
key = "body[0].mass"
values = [1.0, 2.0]
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--n", type=int, default=1500)
    ap.add_argument("--seq-threads", type=int, default=0, help="threads of the sequential runs (0: all cores)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="toystar-sweep-bench-"))
    try:
        (work / "base.toml").write_text(BASE.format(steps=args.steps, n=args.n))
        (work / "sweep.toml").write_text(SWEEP)
        sweep = load_sweep(work / "sweep.toml")
        # warm the compile cache once (both measurements then load it)
        cfg0 = sweep.runs[0][2].model_copy(update={"steps": 2, "output_every": 1})
        start_run(cfg0, work / "warm", progress=False)

        t0 = time.perf_counter()
        for name, _, cfg in sweep.runs:
            start_run(parse_config(dict(cfg.to_dict(), threads=args.seq_threads)), work / "seq" / name, progress=False)
        sequential = time.perf_counter() - t0

        from distributed import Client, LocalCluster

        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
        client.submit(lambda: 1).result()
        startup = time.perf_counter() - t0
        client.close()
        cluster.close()

        _, swept = run_sweep(work / "sweep.toml", work / "sweep", workers=2, progress=False, echo=lambda *a: None)
        print(f"8 runs ({args.n} particles, {args.steps} steps each), this machine's cores")
        print(f"  one after another ({args.seq_threads or 'all'} threads each):  {sequential:7.2f} s")
        print(f"  sweep, 2 workers x 1 thread:        {swept:7.2f} s (cluster start included)")
        print(f"  ratio:                              {sequential / swept:7.2f}x")
        print(f"  LocalCluster(2) start-up + first task: {startup:.2f} s")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
