"""Figures and animations made from snapshots only; no physics runs here."""

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..analysis import body_separations, radii_from_centre  # noqa: E402
from ..exact.polytrope import density_profile  # noqa: E402
from ..io.output import read_bodies, read_diagnostics  # noqa: E402
from ..io.snapshot import read_snapshot  # noqa: E402

BODY_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown")


def _limits(snaps):
    """One square frame for every panel, (centre x, centre y, half-width):
    where the particles' bounding box over all ``snaps`` holds the origin
    (a star about it, the report's figures), the square about the origin
    out to 1.05 max(|x|, 1); elsewhere that box's own square, 5% wider."""
    dims = min(2, snaps[0].dim)
    lo = np.min([s.pos[:, :dims].min(0) for s in snaps], axis=0)
    hi = np.max([s.pos[:, :dims].max(0) for s in snaps], axis=0)
    if np.all(lo <= 0.0) and np.all(hi >= 0.0):
        return 0.0, 0.0, 1.05 * max(float(np.abs([lo, hi]).max()), 1.0)
    mid = np.append(0.5 * (lo + hi), 0.0)
    half = 0.5 * float((hi - lo).max())
    return float(mid[0]), float(mid[1]), 1.05 * (half if half > 0.0 else 1.0)


def _xy(snap):
    return np.column_stack([snap.pos[:, 0], snap.pos[:, 1] if snap.dim > 1 else snap.rho])


def _colours(snap):
    """Colour by body when there are several bodies, else by density."""
    if int(snap.body.max()) > 0:
        return {"c": np.array(BODY_COLOURS)[snap.body % len(BODY_COLOURS)]}
    return {"c": snap.rho, "cmap": "viridis"}


def _draw(ax, snap, lim, ylim=None):
    cx, cy, half = lim
    xy = _xy(snap)
    art = ax.scatter(xy[:, 0], xy[:, 1], s=4, linewidths=0, **_colours(snap))
    ax.set_xlim(cx - half, cx + half)
    ax.set_xlabel("x", fontsize=8, labelpad=1)
    if snap.dim > 1:
        ax.set_ylim(cy - half, cy + half)
        ax.set_aspect("equal")
        ax.set_ylabel("y", fontsize=8, labelpad=1)
    else:
        ax.set_ylim(0, ylim or 1.1 * float(snap.rho.max()))
        ax.set_ylabel(r"$\rho$")
    ax.set_title(f"step {snap.step}, t = {snap.time:.2f}", fontsize=9)
    return art


def _pick(items, k):
    """At most ``k`` evenly spaced items, first and last included."""
    index = np.unique(np.linspace(0, len(items) - 1, min(k, len(items))).round().astype(int))
    return [items[i] for i in index]


def _load(items):
    return [read_snapshot(s) if isinstance(s, (str, Path)) else s for s in items]


def particle_panels(snaps, path, title="", n_panels=6):
    """Particles at ``n_panels`` evenly spaced outputs (report Figures 1-3, 5-8).

    ``snaps``: snapshots or snapshot paths (only those drawn are read).
    Coloured by body when there are several, else by density. 1D runs show
    density against x. Writes a PNG to ``path``.
    """
    chosen = _load(_pick(snaps, n_panels))
    lim = _limits(chosen)
    cols = min(3, len(chosen))  # (one snapshot: one panel, not a row of three)
    rows = int(np.ceil(len(chosen) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 3.2 * rows), squeeze=False)
    for ax, snap in zip(axes.flat, chosen, strict=False):
        _draw(ax, snap, lim)
    for ax in list(axes.flat)[len(chosen) :]:
        ax.axis("off")
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def comparison(snaps_a, snaps_b, path, titles=("a", "b"), n_panels=4):
    """Two runs side by side (one row each) at ``n_panels`` times: evenly
    spaced outputs of the first, and the output of the second nearest in
    time to each (seed-plus: report physics above, full physics below)."""
    first = _load(_pick(snaps_a, n_panels))
    all_b = _load(snaps_b)
    times_b = np.array([s.time for s in all_b])
    second = [all_b[int(np.argmin(np.abs(times_b - s.time)))] for s in first]
    lim = _limits(first + second)
    fig, axes = plt.subplots(2, len(first), figsize=(3.0 * len(first), 6.2), squeeze=False)
    for row, (snaps, title) in enumerate(zip((first, second), titles, strict=True)):
        for ax, snap in zip(axes[row], snaps, strict=True):
            _draw(ax, snap, lim)
        axes[row, 0].set_ylabel(title)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def density_profile_plot(snap, g, R, k, n, path, title="", ax=None):
    """Density against radius with the exact profile of eq. (20) (report Figure 4)."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(4.5, 3.5))
    r = radii_from_centre(snap.pos, snap.mass)
    ax.scatter(r, snap.rho, s=6, c="tab:blue", label="toystar")
    rr = np.linspace(0.0, 1.05 * max(R, float(r.max())), 300)
    ax.plot(rr, density_profile(rr, g, R, k, n), "r-", label="exact, eq. (20)")
    ax.set_xlabel("r")
    ax.set_ylabel(r"$\rho$")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    if own:
        fig.tight_layout()
        fig.savefig(path, dpi=100)
        plt.close(fig)


def figure4(items, path):
    """Side-by-side density profiles (report Figure 4): items of (snap, g, R, k, n, title)."""
    fig, axes = plt.subplots(1, len(items), figsize=(4.5 * len(items), 3.5), squeeze=False)
    for ax, (snap, g, R, k, n, title) in zip(axes.flat, items, strict=False):
        density_profile_plot(snap, g, R, k, n, None, title, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def energy_history(folder, path, title=""):
    """The energies of ``folder/diagnostics.csv`` against time: kinetic,
    thermal, potential and total above, and below the total's relative
    change (E - E_0) / |E_0| (damping takes energy out; without it, the
    integrator's error). Writes a PNG to ``path``; returns the series
    drawn, or None where the run has fewer than two rows."""
    rows = read_diagnostics(folder)
    if len(rows) < 2:
        return None
    t = np.array([r["time"] for r in rows])
    series = {k: np.array([r[k] for r in rows]) for k in ("kinetic", "thermal", "potential", "total")}
    e0 = series["total"][0]
    change = (series["total"] - e0) / (abs(e0) if e0 != 0.0 else 1.0)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True, height_ratios=(2, 1))
    for (k, v), style in zip(series.items(), ("-", "-", "-", "k-"), strict=True):
        top.plot(t, v, style, label=k, lw=1.2)
    top.set_ylabel("energy")
    top.legend(fontsize=8, ncol=4, loc="best")
    top.set_title(title, fontsize=9)
    bottom.plot(t, change, "k-", lw=1.2)
    bottom.axhline(0.0, color="0.7", lw=0.8)
    bottom.set_ylabel(r"$(E - E_0) / |E_0|$" if e0 != 0.0 else r"$E - E_0$")
    bottom.set_xlabel("t")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return {"time": t, **series, "change": change}


def body_tracks(folder, path, title=""):
    """The bodies of ``folder/bodies.csv`` against time: above, the
    distance between the centres of mass of each pair of bodies (of a
    collision: how close the stars come, whether they merge); below, each
    body's bulk speed |sum_b m v| / M_b. Writes a PNG to ``path``; returns
    {(a, b): distances} and {b: speeds}, or None where the run has no
    bodies.csv (one body) or fewer than two steps of it."""
    t, pairs, track = body_separations(read_bodies(folder))
    if not pairs or len(t) < 2:
        return None
    bodies = sorted(track)
    speed = {b: np.linalg.norm(track[b][:, 3:], axis=1) for b in bodies}
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 5.2), sharex=True)
    for (a, b), d in list(pairs.items())[:15]:  # (a legend of at most 15 pairs: 6 bodies)
        top.plot(t, d, lw=1.2, label=f"bodies {a} and {b}")
    top.set_ylabel("distance of the centres of mass")
    top.legend(fontsize=8, loc="best")
    top.set_title(title, fontsize=9)
    for b in bodies:
        bottom.plot(t, speed[b], lw=1.2, color=BODY_COLOURS[b % len(BODY_COLOURS)], label=f"body {b}")
    bottom.set_ylabel("bulk speed")
    bottom.set_xlabel("t")
    bottom.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return pairs, speed


def run_figures(folder, snaps, cfg, g, name):
    """All figures of one run into ``folder/figures``; returns the paths written.

    ``snaps``: the run's snapshots or snapshot paths, in output order.
    """
    out = Path(folder, "figures")
    out.mkdir(parents=True, exist_ok=True)
    title = f"{name}: {cfg.description}" if cfg.description else name
    from .movie import write_movie

    written = [out / "particles.png", out / "animation.gif", out / "movie.mp4"]
    particle_panels(snaps, written[0], title)
    paths = [s if isinstance(s, (str, Path)) else s.path for s in snaps]
    # the GIF: particles, 720 x 720, at most 100 frames; the MP4: the density rendered with the
    # run's kernel (1D: the particles), 1280 x 720, every snapshot
    write_movie(_pick(paths, 100), written[1], size=(720, 720), title=name)
    write_movie(paths, written[2], field="rho" if cfg.dim >= 2 else None, title=name)
    if energy_history(folder, out / "energy.png", name) is not None:
        written.append(out / "energy.png")
    if body_tracks(folder, out / "bodies.png", name) is not None:
        written.append(out / "bodies.png")
    if len(cfg.body) == 1 and cfg.gravity == "equilibrium":
        written.append(out / "density_profile.png")
        density_profile_plot(_load(snaps[-1:])[0], g, cfg.body[0].radius, cfg.k, cfg.n, written[-1], name)
    return written
