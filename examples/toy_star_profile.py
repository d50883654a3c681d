"""A 2D toy star relaxes to equilibrium; its density profile against the exact curve.

    python examples/toy_star_profile.py --out runs/example_star [--quick]

Runs in memory (toystar.run with out=None), then writes profile.png and
prints the L1 error of the SPH density against the analytic profile
rho(r) = (g / (4 k))(R^2 - r^2) (report eq. 20, n = 1).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import toystar  # noqa: E402
from toystar.analysis import l1_density_error, radii_from_centre  # noqa: E402
from toystar.exact.polytrope import density_profile  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("runs/example_star"))
parser.add_argument("--quick", action="store_true", help="fewer particles and steps (seconds)")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

cfg = toystar.RunConfig(
    dim=2,
    kernel="cubic",  # "quintic": L1 error 0.0013 against 0.0020 at N = 3000 (it compiles its own loops)
    smoothing_length="adaptive",
    dt="courant",
    t_end=2.0 if args.quick else 6.0,
    output_interval=0.5,
    damping=2.5,  # relax: the damping removes the start's oscillations
    gravity="equilibrium",  # g of eq. (22): the star's radius is 0.75
    body=[{"n_particles": 400 if args.quick else 3000, "mass": 2.0, "radius": 0.75}],
)
run = toystar.run(cfg)  # in memory
snap = run.final
g, R = cfg.resolved_gravity(), cfg.body[0].radius
error = l1_density_error(snap.raw.pos, snap.mass, snap.rho, g, R, cfg.k, cfg.n)
print(f"{snap.n} particles, t = {snap.time:.2f}: L1 density error {error:.4f}")

r = radii_from_centre(snap.raw.pos, snap.mass)
curve = np.linspace(0.0, 1.05 * R, 200)
fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(r, snap.rho, ".", ms=2, label="SPH particles")
ax.plot(curve, density_profile(curve, g, R, cfg.k, cfg.n), "k-", label="exact (eq. 20)")
ax.set_xlabel("r")
ax.set_ylabel(r"$\rho$")
ax.set_title(f"toy star, N = {snap.n}, t = {snap.time:.2f}, L1 = {error:.4f}")
ax.legend()
fig.tight_layout()
fig.savefig(args.out / "profile.png", dpi=120)
print(f"wrote {args.out / 'profile.png'}")
