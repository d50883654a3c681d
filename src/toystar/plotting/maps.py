"""Figures of rendered fields (:mod:`toystar.rendering`): a map with a colour bar, or a profile."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm, Normalize  # noqa: E402

AXIS_NAMES = "xyz"


def colour_norm(grids, log=False, vmin=None, vmax=None):
    """One colour scale for one or many grids (a movie keeps it fixed): the
    largest value, and for a log scale 1e-4 of it (zeros then show as the
    background). NaNs (pixels no particle covers) are left out; grids of
    nothing else give the scale 0 to 1."""
    finite = [g[np.isfinite(g)] for g in grids]
    finite = [g for g in finite if g.size]
    top = (max(float(g.max()) for g in finite) if finite else 1.0) if vmax is None else float(vmax)
    if log:
        top = top if top > 0 else 1.0
        low = top * 1e-4 if vmin is None else float(vmin)
        return LogNorm(vmin=low, vmax=top, clip=True)
    low = (min(float(g.min()) for g in finite) if finite else 0.0) if vmin is None else float(vmin)
    return Normalize(vmin=low, vmax=top if top > low else low + 1.0)


def draw_render(ax, r, norm, cmap="magma", colorbar=True):
    """Draw Render ``r`` on ``ax``; returns the image (or line) artist.
    Pixels that no particle covers (a normalised field) are left blank: the
    background, or a gap in a profile's line."""
    grid = r.shown()
    if r.kind == "profile":
        x0, x1 = r.extent[:2]
        nx = grid.shape[1]
        x = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
        (art,) = ax.plot(x, grid[0], color="tab:blue")
        ax.set_xlabel("x")
        ax.set_ylabel(f"{r.label} [{r.units}]")
        if isinstance(norm, LogNorm):
            ax.set_yscale("log")
        ax.set_ylim(norm.vmin, norm.vmax * 1.05)
        return art
    g = np.where(grid > 0, grid, np.nan) if isinstance(norm, LogNorm) else grid
    art = ax.imshow(g, origin="lower", extent=r.extent, norm=norm, cmap=cmap, interpolation="nearest")
    ax.set_facecolor("black")
    ax.set_aspect("equal")
    ax.set_xlabel(AXIS_NAMES[r.axes[0]])
    ax.set_ylabel(AXIS_NAMES[r.axes[1]])
    if colorbar:
        cb = ax.figure.colorbar(art, ax=ax, fraction=0.046, pad=0.04)
        cb.set_label(f"{r.label} [{r.units}]")
    return art


def render_figure(r, path, title="", log=False, vmin=None, vmax=None, cmap="magma", dpi=150):
    """Write Render ``r`` as a PNG at ``path`` (code units on the axes and the colour bar)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0) if r.kind == "profile" else (6.4, 5.6))
    draw_render(ax, r, colour_norm([r.shown()], log, vmin, vmax), cmap)
    parts = [title] if title else []
    parts.append(f"t = {r.time:.4g}" + (f", {r.plane}" if r.plane else ""))
    ax.set_title("\n".join(parts), fontsize=10)
    fig.tight_layout()
    # (cropped to what is drawn: a map taller than wide leaves the figure's
    # width empty beside it, the colour bar holding the axes to its side)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
