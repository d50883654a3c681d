"""toystar against a hand-written C step (the team's yardstick).

    python benchmarks/yardstick.py --source DIR [--n 1e6] [--threads 2] [--rounds 3]

``DIR`` holds the yardstick: ``sph.c`` (one 2D SPH step, cubic spline,
fixed h, P = k rho^2, the pair-once mode 3) and ``make_ic.py`` (its
particles); ``TOYSTAR_YARDSTICK`` in the environment may name it instead.
The C code is built here with gcc (``-O3 -march=native -fopenmp
-ffast-math``) when gcc is on the PATH, in a temporary folder; nothing is
copied into the project.

The two run one after the other, ``--rounds`` times (the machines are
shared and noisy: alternate and take the best): the C step's median
``t_total`` of 10 timed steps, and ``toystar bench --case disc2d`` at the
same N and thread count. Prints one JSON line per run and the ratio
toystar / C of the best of each (``ratio``), with the ratio of each round
(toystar's run against the C run just before it) and their median
(``median_round_ratio``), which a host whose speed drifts between rounds
sways less; writes them to ``benchmarks/results/yardstick.json``.

``--paired W`` compares in ``W`` short windows instead: one toystar run is
kept in this process, and each window runs the C step (1 warm-up and 3
timed steps, about two seconds) and right after it 3 of toystar's steps,
so the two numbers of a window are seconds apart, not the tens of seconds
of a round (each round starts a process and builds a million particles).
Prints each window's ratio toystar / C (``paired_ratios``) and their
median (``median_paired_ratio``), into ``yardstick.json`` too.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def build(source: Path, work: Path) -> Path:
    """Compile the yardstick's sph.c into ``work``; returns the executable."""
    gcc = shutil.which("gcc")
    if gcc is None:
        sys.exit("yardstick: gcc is not on the PATH; it is needed to build the C step")
    exe = work / "sph"
    cmd = [gcc, "-O3", "-march=native", "-fopenmp", "-ffast-math", "-o", str(exe), str(source / "sph.c"), "-lm"]
    subprocess.run(cmd, check=True)
    return exe


def run_c(exe: Path, ic: Path, n: int, threads: int, warm: int = 3, timed: int = 10) -> dict:
    """The C step in mode 3 (pair-once), ``warm`` steps then ``timed`` steps;
    returns its JSON line (``t_total``: the median step)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    cmd = [str(exe), str(ic), str(n), "3", str(warm), str(timed)]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"yardstick: the C step failed ({out.returncode}): {out.stderr.strip()}")
    line = [s for s in out.stdout.splitlines() if s.startswith("{")][-1]
    return json.loads(line)


def run_toystar(n: int, threads: int) -> dict:
    cli = "from toystar.cli import main; main()"
    cmd = [sys.executable, "-c", cli, "bench", "--case", "disc2d", "--n", str(n), "--threads", str(threads)]
    out = subprocess.run([*cmd, "--repeats", "10", "--json"], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def toystar_stepper(n: int, threads: int, case: str = "disc2d"):
    """One run of ``toystar bench``'s ``case`` kept in this process (built
    and stepped twice, so its loops are loaded); returns a function that
    times k more steps and gives their median in seconds (also used by
    ``full_ratio.py``)."""
    from toystar.bench import case_config
    from toystar.simulation import Simulation

    sim = Simulation(case_config(case, n, threads, "cubic"))
    sim.advance()
    sim.advance()

    def steps(k: int) -> float:
        times = []
        for _ in range(k):
            t = time.perf_counter()
            sim.advance()
            times.append(time.perf_counter() - t)
        return statistics.median(times)

    return steps


def paired(exe: Path, ic: Path, n: int, threads: int, windows: int) -> dict:
    """``windows`` windows of C (3 timed steps) then toystar (3 steps)."""
    steps = toystar_stepper(n, threads)
    rows = []
    for k in range(windows):
        c = run_c(exe, ic, n, threads, warm=1, timed=3)["t_total"]
        t = steps(3)
        rows.append({"window": k, "c": c, "toystar": t, "ratio": t / c})
        print(json.dumps(rows[-1]), flush=True)
    ratios = [r["ratio"] for r in rows]
    return {
        "n": n,
        "threads": threads,
        "paired_ratios": ratios,
        "median_paired_ratio": statistics.median(ratios),
        "best_c": min(r["c"] for r in rows),
        "best_toystar": min(r["toystar"] for r in rows),
        "windows": rows,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--source", type=Path, default=os.environ.get("TOYSTAR_YARDSTICK"), help="the yardstick's folder")
    ap.add_argument("--n", type=float, default=1e6, help="particles (default 1e6)")
    ap.add_argument("--threads", type=int, default=2, help="threads of both (default 2)")
    ap.add_argument("--rounds", type=int, default=3, help="alternations of C and toystar (default 3)")
    ap.add_argument("--paired", type=int, default=0, metavar="W", help="compare in W short windows instead of rounds")
    args = ap.parse_args(argv)
    if args.source is None:
        ap.error("name the yardstick's folder with --source DIR (or TOYSTAR_YARDSTICK)")
    source = Path(args.source)
    for name in ("sph.c", "make_ic.py"):
        if not (source / name).is_file():
            ap.error(f"--source {source}: no {name} there; the folder must hold the yardstick's sph.c and make_ic.py")
    if args.n < 1000 or args.rounds < 1 or args.threads < 1 or args.paired < 0:
        ap.error(
            f"--n {args.n:g}, --threads {args.threads}, --rounds {args.rounds}, --paired {args.paired}:"
            " need n >= 1000, threads and rounds >= 1, paired >= 0"
        )
    n = int(args.n)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        exe = build(source, work)
        ic = work / "ic.bin"
        subprocess.run([sys.executable, str(source / "make_ic.py"), str(n), str(ic)], check=True)
        if args.paired:
            result = paired(exe, ic, n, args.threads, args.paired)
            summary = {k: v for k, v in result.items() if k != "windows"}
            print(json.dumps(summary))
            write({"summary": summary, "windows": result["windows"]})
            return
        for k in range(args.rounds):
            c = run_c(exe, ic, n, args.threads)
            rows.append({"round": k, "impl": "c", "seconds_per_step": c["t_total"], "peak_rss_mb": c["peak_rss_mb"]})
            print(json.dumps(rows[-1]), flush=True)
            t = run_toystar(n, args.threads)
            rows.append(
                {
                    "round": k,
                    "impl": "toystar",
                    "seconds_per_step": t["seconds_per_step"],
                    "peak_rss_mb": t["peak_rss_mb"],
                }
            )
            print(json.dumps(rows[-1]), flush=True)
    best = {impl: min(r["seconds_per_step"] for r in rows if r["impl"] == impl) for impl in ("c", "toystar")}
    summary = {"n": n, "threads": args.threads, "best_c": best["c"], "best_toystar": best["toystar"]}
    summary["ratio"] = best["toystar"] / best["c"]
    per_round = {(r["round"], r["impl"]): r["seconds_per_step"] for r in rows}
    summary["round_ratios"] = [per_round[k, "toystar"] / per_round[k, "c"] for k in range(args.rounds)]
    summary["median_round_ratio"] = statistics.median(summary["round_ratios"])
    print(json.dumps(summary))
    write({"summary": summary, "runs": rows})


def write(result: dict) -> None:
    out = HERE / "results" / "yardstick.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
