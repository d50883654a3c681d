"""The step of ``disc2d-full`` against the step of ``disc2d`` (the bound
of 2x in the physics and speed issues), paired in one process.

    python benchmarks/full_ratio.py [--n 1e6] [--threads 2] [--windows 8]

Both runs of ``toystar bench`` are built in this process and kept (about
1.2 GB at N = 1e6). Each window times 3 steps of one and then 3 steps of
the other (medians), the order swapped from window to window, so the two
numbers of a window are a few seconds apart and a host whose speed drifts
(steal time on a shared VM) sways the ratio less than runs tens of seconds
apart do. Prints one JSON line per window (``disc2d``, ``disc2d_full``,
``ratio``) and the median of the ratios (``median_ratio``), and writes
them to ``benchmarks/results/full_ratio.json``.
"""

import argparse
import json
import statistics
from pathlib import Path

from yardstick import toystar_stepper

HERE = Path(__file__).resolve().parent


def paired(n: int, threads: int, windows: int) -> dict:
    """``windows`` windows of 3 steps of each case, alternating which goes first."""
    base = toystar_stepper(n, threads, "disc2d")
    full = toystar_stepper(n, threads, "disc2d-full")
    rows = []
    for k in range(windows):
        if k % 2 == 0:
            b, f = base(3), full(3)
        else:
            f, b = full(3), base(3)
        rows.append({"window": k, "disc2d": b, "disc2d_full": f, "ratio": f / b})
        print(json.dumps(rows[-1]), flush=True)
    ratios = [r["ratio"] for r in rows]
    summary = {
        "n": n,
        "threads": threads,
        "ratios": ratios,
        "median_ratio": statistics.median(ratios),
        "best_disc2d": min(r["disc2d"] for r in rows),
        "best_disc2d_full": min(r["disc2d_full"] for r in rows),
    }
    return {"summary": summary, "windows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=float, default=1e6, help="particles (default 1e6)")
    ap.add_argument("--threads", type=int, default=2, help="threads (default 2)")
    ap.add_argument("--windows", type=int, default=8, help="paired windows (default 8)")
    args = ap.parse_args(argv)
    if args.n < 1000 or args.threads < 1 or args.windows < 1:
        ap.error(
            f"--n {args.n:g}, --threads {args.threads}, --windows {args.windows}:"
            " need n >= 1000, threads and windows >= 1"
        )
    result = paired(int(args.n), args.threads, args.windows)
    print(json.dumps(result["summary"]))
    out = HERE / "results" / "full_ratio.json"
    out.parent.mkdir(exist_ok=True)
    out.write_text(json.dumps(result, indent=1) + "\n")


if __name__ == "__main__":
    main()
