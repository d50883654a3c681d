"""Where a fixed step goes unstable, kernel by kernel: the undamped report
star's energy error against dt in units of h / c.

    python benchmarks/sound_limit.py [--kernels cubic,wendland_c6] [--factors 0.6,0.8,1.0]
                                     [--h-scale 1.0] [--n 1000] [--t-end 16] [--dim 2]

The star of the report (mass 2, radius 0.75, k = 0.1, n = 1, eq. 22
gravity; 2D, or ``--dim``) without damping, a fixed h = 0.04 eta_K / 1.2
(the report's h for N = 1000 in 2D, scaled by the kernel's default eta
against the cubic spline's; in 1D and 3D by the mean particle spacing
against the 2D one), times ``--h-scale``. c is the largest sound speed of the start (v_sig / 2:
:meth:`toystar.simulation.Simulation.stability_limits`). For each factor f
the run takes dt = f h / c to ``--t-end`` and prints the largest relative
change of the total energy over its outputs (the leapfrog holds it to
O(dt^2) while stable; an unstable step makes it grow many-fold). What
``toystar.kernels.Kernel.sound_limit`` holds, each kernel's largest f
before that growth, was read from this script's output (RESULTS.md,
session 34).
"""

import argparse
import json
import math


def _spacing(dim, n, radius=0.75):
    volume = {1: 2.0 * radius, 2: math.pi * radius**2, 3: 4.0 / 3.0 * math.pi * radius**3}[dim]
    return (volume / n) ** (1.0 / dim)


def energy_errors(kernel, factors, h_scale=1.0, n=1000, t_end=16.0, dim=2):
    """{f: max |E / E_0 - 1|} over the outputs of runs at dt = f h / c
    ("blew up at step K" where the run stopped), h and h / c."""
    from toystar.config import parse_config
    from toystar.kernels import get_kernel
    from toystar.simulation import NumericalError, Simulation

    h = 0.04 * get_kernel(kernel).eta / 1.2 * h_scale * _spacing(dim, n) / _spacing(2, 1000)
    base = {
        "dim": dim, "kernel": kernel, "smoothing_length": h, "damping": 0.0, "body": [{"n_particles": n}],
        "dt": 0.01, "steps": 10, "output_every": 10,
    }  # fmt: skip
    start = Simulation(parse_config(base))
    h_over_c = start.stability_limits()[start.sound_name] / start.sound_limit
    out = {}
    for f in factors:
        dt = f * h_over_c
        steps = max(10, round(t_end / dt))
        sim = Simulation(parse_config({**base, "dt": dt, "steps": steps, "output_every": max(1, steps // 40)}))
        totals = []
        try:
            sim.run(on_output=lambda s, totals=totals: totals.append(s.diagnostics()["total"]))
            out[f] = max(abs(e / totals[0] - 1.0) for e in totals)
        except NumericalError:
            out[f] = f"blew up at step {sim.step_number}"
    return out, h, h_over_c


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--kernels", default="cubic,gaussian,quintic,wendland_c2,wendland_c4,wendland_c6")
    ap.add_argument("--factors", default="0.5,0.6,0.7,0.8,0.9,1.0,1.2")
    ap.add_argument("--h-scale", type=float, default=1.0)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--t-end", type=float, default=16.0)
    ap.add_argument("--dim", type=int, default=2, choices=(1, 2, 3))
    args = ap.parse_args()
    from toystar.kernels import get_kernel

    factors = [float(x) for x in args.factors.split(",")]
    for kernel in args.kernels.split(","):
        errors, h, h_over_c = energy_errors(kernel, factors, args.h_scale, args.n, args.t_end, args.dim)
        row = {
            "kernel": kernel,
            "dim": args.dim,
            "n": args.n,
            "h": h,
            "h_over_c": h_over_c,
            "sound_limit": get_kernel(kernel).sound_limit,
        }
        print(json.dumps({**row, "energy_error": {f"{f:g}": e for f, e in errors.items()}}), flush=True)


if __name__ == "__main__":
    main()
