"""JIT cost: a first run with an empty numba cache, then a second one.

    python benchmarks/jit.py [--against SRC] [--rounds K]

For each kernel, in a fresh process with an empty cache and then with the
cache that process left, prints the seconds to build a 100-particle 2D
run and take one step (compilation or cache load included). Cost: about
1 minute.

``--against SRC`` (the ``src`` folder of another toystar checkout, e.g. a
``git worktree`` of issue 10's starting commit, a06437f) times instead the
cold cubic run of this toystar and of that one, alternated ``--rounds``
times (default 3) so that a host whose speed drifts sways both alike, and
prints each round's ratio and their median: issue 10 asks for the cold
start at least halved (a ratio of at most 0.5).
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import sys
import time
t0 = time.perf_counter()
from toystar.config import parse_config
from toystar.simulation import Simulation
t1 = time.perf_counter()
Simulation(parse_config({"kernel": sys.argv[1], "body": [{"n_particles": 100}]})).step()
t2 = time.perf_counter()
print(f'{{"import_seconds": {t1 - t0}, "first_step_seconds": {t2 - t1}}}')
"""

HERE_SRC = Path(__file__).resolve().parent.parent / "src"


def first_run(kernel, cache, src=None):
    """One process's import and first step (set-up included), as a dict."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    if src is not None:
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(src), os.environ.get("PYTHONPATH")) if p)
    out = subprocess.run([sys.executable, "-c", CHILD, kernel], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def against(src, rounds):
    """Cold cubic first steps of this toystar and of ``src``, alternated."""
    rows = []
    for k in range(rounds):
        times = {}
        for label, where in (("this", HERE_SRC), ("against", src))[:: 1 if k % 2 == 0 else -1]:
            with tempfile.TemporaryDirectory() as cache:
                times[label] = first_run("cubic", cache, where)["first_step_seconds"]
        rows.append({"round": k, **times, "ratio": times["this"] / times["against"]})
        print(json.dumps(rows[-1]), flush=True)
    print(json.dumps({"against": str(src), "median_ratio": statistics.median(r["ratio"] for r in rows)}))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", type=Path, default=None, metavar="SRC", help="another toystar's src folder")
    ap.add_argument("--rounds", type=int, default=3, help="alternations with --against (default 3)")
    args = ap.parse_args(argv)
    if args.against is not None:
        if not (args.against / "toystar" / "__init__.py").is_file():
            ap.error(f"--against {args.against}: no toystar package there (give a checkout's src folder)")
        if args.rounds < 1:
            ap.error(f"--rounds {args.rounds}: need at least 1")
        against(args.against.resolve(), args.rounds)
        return
    for kernel in ("cubic", "gaussian"):
        with tempfile.TemporaryDirectory() as cache:
            for label in ("cold cache", "warm cache"):
                print(json.dumps({"kernel": kernel, "run": label, **first_run(kernel, cache)}))


if __name__ == "__main__":
    main()
