"""Your own initial conditions, written from numpy, run by toystar.

    python examples/own_initial_conditions.py --out runs/example_ic [--quick]

Builds a 2D star on a spiral of particles with a little rotation, writes it
with toystar.write_initial_conditions (an HDF5 file that toystar reads
through the run-file key initial_conditions), runs it into --out and
prints what the run conserved.
"""

import argparse
from pathlib import Path

import numpy as np

import toystar

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("runs/example_ic"))
parser.add_argument("--quick", action="store_true", help="fewer particles and steps (seconds)")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

n = 300 if args.quick else 2000
k = np.arange(n) + 0.5
r = 0.75 * np.sqrt(k / n)  # equal-area rings: uniform density
phi = k * np.pi * (3.0 - np.sqrt(5.0))  # the golden angle (a sunflower lattice)
pos = np.column_stack([r * np.cos(phi), r * np.sin(phi)])
omega = 0.3
vel = omega * np.column_stack([-pos[:, 1], pos[:, 0]])  # solid rotation
mass = np.full(n, 2.0 / n)
ic = args.out / "sunflower.h5"
toystar.write_initial_conditions(ic, pos, vel, mass, dim=2)

cfg = toystar.RunConfig(
    dim=2,
    initial_conditions=str(ic),
    smoothing_length="adaptive",
    viscosity="monaghan",
    eos="adiabatic",
    dt="courant",
    t_end=0.5 if args.quick else 2.0,
    output_interval=0.25,
    damping=0.0,
    gravity="equilibrium",
)
run = toystar.run(cfg, out=args.out / "run", overwrite=True)
d = run.diagnostics
print(f"{len(run.snapshots)} snapshots in {run.path}")
drift = abs(d.total[-1] - d.total[0]) / abs(d.total[0])
print(f"energy drift {drift:.2e}, angular momentum Lz {d.Lz[0]:.12g} -> {d.Lz[-1]:.12g}")
