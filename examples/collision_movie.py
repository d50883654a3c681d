"""Two toy stars collide head-on; the density, rendered with the run's kernel, as a movie.

    python examples/collision_movie.py --out runs/example_collision [--quick]

Runs the collision into --out with toystar.run, renders every snapshot
with toystar.render (one colour scale for the whole run) and writes
collision.gif.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

import toystar  # noqa: E402
from toystar.plotting.maps import colour_norm  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("runs/example_collision"))
parser.add_argument("--quick", action="store_true", help="fewer particles and frames (seconds)")
args = parser.parse_args()

n = 300 if args.quick else 1500
star = {"n_particles": n, "mass": 1.0, "radius": 0.5}
cfg = toystar.RunConfig(
    dim=2,
    smoothing_length="adaptive",
    viscosity="monaghan",
    viscosity_switch="cullen_dehnen",
    eos="adiabatic",
    dt="courant",
    t_end=0.6 if args.quick else 3.0,
    output_interval=0.1 if args.quick else 0.05,
    damping=0.0,
    gravity=0.0,
    body=[
        dict(star, center=[-0.8, 0.0], velocity=[1.0, 0.0]),
        dict(star, center=[0.8, 0.0], velocity=[-1.0, 0.0]),
    ],
)
run = toystar.run(cfg, out=args.out, overwrite=True)
extent = (-1.6, 1.6, -1.0, 1.0)
renders = [toystar.render(s, "rho", 160 if args.quick else 400, extent=extent) for s in run.snapshots]
norm = colour_norm([r.grid for r in renders])
fig, ax = plt.subplots(figsize=(6.4, 4.2))
image = ax.imshow(renders[0].grid, origin="lower", extent=extent, norm=norm, cmap="magma")
fig.colorbar(image, ax=ax, label=f"{renders[0].label} [{renders[0].units}]")
title = ax.set_title("")


def frame(k):
    image.set_data(renders[k].grid)
    title.set_text(f"t = {renders[k].time:.2f}")
    return image, title


FuncAnimation(fig, frame, frames=len(renders)).save(args.out / "collision.gif", writer=PillowWriter(fps=10))
print(f"{len(renders)} frames -> {args.out / 'collision.gif'}")
