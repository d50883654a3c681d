"""Movies of a run: one frame per snapshot, particles or a rendered field.

Frames are drawn with matplotlib on a fixed canvas (``size`` pixels,
1280 x 720 by default) with the same axes and colour scale for the whole run
(the union of the particles' extents; the largest value of the field over
the run), and a time label. MP4 (H.264, yuv420p, plays in browsers) goes
through imageio-ffmpeg, which ships an ffmpeg binary; GIF through Pillow.
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

from ..io.snapshot import SnapshotError, read_snapshot  # noqa: E402
from .maps import colour_norm, draw_render  # noqa: E402

BODY_COLOURS = ("tab:blue", "tab:red", "tab:green", "tab:orange", "tab:purple", "tab:brown")
FORMATS = (".mp4", ".gif", ".png")
#: the most frames per second a movie may have: 120 keeps a 1080p MP4 within
#: H.264 level 5.1 (what most players decode); a GIF's frames last whole
#: hundredths of a second, and viewers slow those below 0.02 s down to 0.1 s
MAX_FPS = {".mp4": 120, ".gif": 50, ".png": 120}
#: the widest or highest frame in pixels: H.264's largest (level 6.2: 8192 x 4320)
MAX_SIZE = 8192
#: pixels of a movie's rendered field along its longer side (more are mapped from these by
#: nearest pixel): the render is most of a frame's cost
MAX_RENDER = 640


def _extent(snaps, dim, axes, aspect):
    """The union over the snapshots of where the particles are (the 0.1 to
    99.9 percentiles on each image axis, so that a few ejected particles do
    not shrink the stars to a dot), grown by two median h, and widened to
    the axes' ``aspect`` (width / height)."""
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    k = [a for a in axes if a is not None]
    for s in snaps:
        pos = s.pos[:, k]
        ok = np.all(np.isfinite(pos), axis=1)
        if not ok.any():
            continue
        pad = 2.0 * float(np.median(s.h[ok]))
        lo[: len(k)] = np.minimum(lo[: len(k)], np.percentile(pos[ok], 0.1, axis=0) - pad)
        hi[: len(k)] = np.maximum(hi[: len(k)], np.percentile(pos[ok], 99.9, axis=0) + pad)
    if dim == 1:
        return (float(lo[0]), float(hi[0]), 0.0, 0.0)
    w, h = hi - lo
    cx, cy = 0.5 * (lo + hi)
    if w / h < aspect:
        w = h * aspect
    else:
        h = w / aspect
    return (float(cx - w / 2), float(cx + w / 2), float(cy - h / 2), float(cy + h / 2))


def _image_axes(dim, project, plane):
    """The position components along the image's x and y (the view checked
    as a render checks it: :func:`toystar.rendering.view_of`)."""
    from ..rendering import view_of

    _, los, _ = view_of(dim, project, plane)
    if dim < 3:
        return (0, 1) if dim == 2 else (0, None)
    return tuple(k for k in range(3) if k != los)


class _Writer:
    """Frames (H, W, 3) uint8 to an MP4 (imageio-ffmpeg) or a GIF (Pillow)."""

    def __init__(self, path, fps, size):
        self.path = Path(path)
        self.fps = fps
        self.tmp = self.path.with_name(f".{self.path.stem}.tmp{self.path.suffix}")
        self.frames = []
        self.gen = None
        self.only = None  # a .png: the frame of this index alone
        self.seen = 0
        if self.path.suffix == ".mp4":
            import imageio_ffmpeg

            self.gen = imageio_ffmpeg.write_frames(
                str(self.tmp),
                size,
                fps=fps,
                codec="libx264",
                pix_fmt_out="yuv420p",
                quality=7,
                macro_block_size=8,
                output_params=["-preset", "veryfast"],
                ffmpeg_log_level="error",  # (not its warnings, e.g. of a movie of two frames, on the user's terminal)
            )
            self.gen.send(None)

    def add(self, rgb):
        self.seen += 1
        if self.path.suffix == ".png":
            if self.seen - 1 == self.only:
                from PIL import Image

                Image.fromarray(np.ascontiguousarray(rgb)).save(self.tmp, format="PNG")
            return
        if self.gen is not None:
            self.gen.send(np.ascontiguousarray(rgb))
        else:
            from PIL import Image

            self.frames.append(Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE))

    def abandon(self):
        """After an error: stop ffmpeg and remove the partial file (a no-op after :meth:`close`)."""
        if self.gen is not None:
            try:
                self.gen.close()
            except Exception:  # noqa: BLE001 (ffmpeg may already have failed)
                pass
            self.gen = None
        self.tmp.unlink(missing_ok=True)

    def close(self):
        if self.path.suffix == ".png":
            pass
        elif self.gen is not None:
            self.gen.close()
            self.gen = None
        else:
            first, *rest = self.frames
            first.save(self.tmp, format="GIF", save_all=True, append_images=rest, duration=1000.0 / self.fps, loop=0)
        self.tmp.replace(self.path)


def write_movie(
    snapshot_paths, out, field=None, project=None, plane=None, log=False, fps=None, size=(1280, 720),
    resolution=None, title="", cmap="magma", seconds=6.0, frame=None, skipped=None, note=None,
):  # fmt: skip
    """Write the movie of a run's snapshots to ``out`` (.mp4 or .gif), or
    with ``out`` a .png its frame number ``frame`` alone (default the middle
    one), with the movie's axes and colour scale.

    ``field``: None for the particles (coloured by body, or by density for
    one body), or a field of :func:`toystar.rendering.field_of` rendered with
    the run's kernel (3D: ``project`` axis, default z, or ``plane`` "z=0").
    ``fps``: frames per second (default: the movie lasts about ``seconds``,
    between 5 and 30 frames per second). A snapshot that does not read
    (:class:`~toystar.io.snapshot.SnapshotError`: cut short, damaged) is
    left out of the movie and its error passed to ``skipped`` (a callable)
    when given; a run with no readable snapshot is refused. A render that
    no frame's particles reach (a slice past the star) is said through
    ``note`` (a callable) when given. Returns (path, frames, fps).
    """
    from ..rendering import field_of, render

    out = Path(out)
    if field is not None:
        field = field_of(field).name
    if out.suffix not in FORMATS:
        raise ValueError(f"movie {out}: the file must end in {' or '.join(FORMATS)}")
    if fps is not None and not 1 <= fps <= MAX_FPS[out.suffix]:
        kind = {".mp4": "an MP4", ".gif": "a GIF", ".png": "a movie"}[out.suffix]
        raise ValueError(f"fps = {fps}: frames per second must be from 1 to {MAX_FPS[out.suffix]} for {kind}")
    width, height = (int(v) for v in size)
    if min(width, height) < 16 or max(width, height) > MAX_SIZE or width % 2 or height % 2:
        raise ValueError(f"size {size}: needs even width and height of 16 to {MAX_SIZE} pixels")
    paths = list(snapshot_paths)
    if not paths:
        raise ValueError("the run has no snapshots to animate")
    snaps_meta = []  # (positions for the extent)
    errors = []
    for p in paths:
        try:
            snaps_meta.append(read_snapshot(p))
        except SnapshotError as err:
            errors.append(err)
            if skipped is not None:
                skipped(err)
    if not snaps_meta:
        raise ValueError(f"none of the run's {len(paths)} snapshots reads ({errors[0]})")
    paths = [s.path for s in snaps_meta]
    draw = paths
    if out.suffix == ".png":
        frame = len(paths) // 2 if frame is None else int(frame)
        if not -len(paths) <= frame < len(paths):
            raise ValueError(f"frame {frame}: the run has {len(paths)} snapshots (frames 0 to {len(paths) - 1})")
        draw = [paths[frame]]
    dim = snaps_meta[0].dim
    if dim == 3 and project is None and plane is None:
        project = "z"  # (particles: the view along z)
    axes = _image_axes(dim, project, plane)
    # keep the snapshots in memory when they are small (a study's runs), else re-read them per pass
    cache = {p: s for p, s in zip(paths, snaps_meta, strict=True)} if sum(len(s.mass) for s in snaps_meta) < 2e7 else {}

    def load(p):
        return cache[p] if p in cache else read_snapshot(p)

    frame_box = (0.07, 0.1, 0.76, 0.8)  # the image axes in figure fractions; the colour bar beside
    extent = _extent(snaps_meta, dim, axes, frame_box[2] * width / (frame_box[3] * height))
    del snaps_meta  # (the cache may still hold them)
    fps = fps or int(min(30, max(5, round(len(paths) / seconds))))
    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    ax = fig.add_axes(frame_box)
    cax = fig.add_axes([0.86, 0.1, 0.02, 0.8])
    writer = _Writer(out, fps, (width, height))
    writer.only = 0
    try:
        if field is not None:
            # pixels of the image: those of its axes on the frame (finer would only be averaged away)
            res = resolution or int(max(frame_box[2] * width, frame_box[3] * height))
            kw = {"project": project} if project is not None else ({"slice": plane} if plane is not None else {})
            # the colour scale of the whole run: one coarse pass for the range, then the frames
            ranges = []
            reached = 0
            for p in paths:
                coarse = render(load(p), field, max(64, res // 4), extent, **kw)
                reached += coarse.reached
                g = coarse.shown()
                g = g[np.isfinite(g)]
                if g.size:
                    ranges += [float(g.min()), float(g.max())]
            norm = colour_norm([np.array(ranges)], log)
            if not reached and note is not None:
                view = f"the plane {plane}" if plane is not None else "the view"
                note(f"every frame is empty: no particle's support meets {view} in any snapshot")
            art = None
            for p in draw:
                s = load(p)
                r = render(s, field, res, extent, **kw)
                label = f"{title}  t = {s.time:.3f}" + (f", {r.plane}" if r.plane else "")
                if r.kind == "profile":  # a line plot: drawn whole
                    ax.clear()
                    cax.set_visible(False)
                    draw_render(ax, r, norm, cmap, colorbar=False)
                    ax.set_title(label, fontsize=12)
                    writer.add(_rgb(fig, width, height))
                    continue
                if art is None:  # the first frame draws the axes and the colour bar once
                    art = draw_render(ax, r, norm, cmap, colorbar=False)
                    fig.colorbar(art, cax=cax).set_label(f"{r.label} [{r.units}]")
                    blit = _Blit(fig, ax, art, norm, cmap)
                    if resolution is None:  # render at the image's own pixels from now on
                        res = min(max(blit.shape), MAX_RENDER)
                        r = render(s, field, res, extent, **kw)
                writer.add(blit.frame(r.shown(), label, width, height))
        else:
            rho_top = max(float(np.nanmax(load(p).rho)) for p in paths)
            cax.set_visible(False)
            dots = None
            for p in draw:
                s = load(p)
                label = f"{title}  t = {s.time:.3f}, step {s.step}"
                if dots is None:  # the first frame draws the axes once
                    dots = _particles(ax, s, axes, extent, rho_top)
                    blit = _Blit(fig, ax, dots)
                else:
                    x = s.pos[:, axes[0]]
                    y = s.pos[:, axes[1]] if axes[1] is not None else s.rho
                    dots.set_offsets(np.column_stack([x, y]))
                    if int(s.body.max()) == 0:
                        dots.set_array(s.rho)
                    else:
                        dots.set_facecolors(np.array(BODY_COLOURS)[s.body % len(BODY_COLOURS)])
                writer.add(blit.frame(None, label, width, height))
        writer.close()
    finally:
        plt.close(fig)
        writer.abandon()
    return out, len(draw), fps


def _particles(ax, s, axes, extent, rho_top):
    x = s.pos[:, axes[0]]
    y = s.pos[:, axes[1]] if axes[1] is not None else s.rho
    if int(s.body.max()) > 0:
        colours = {"c": np.array(BODY_COLOURS)[s.body % len(BODY_COLOURS)]}
    else:
        colours = {"c": s.rho, "cmap": "viridis", "vmin": 0.0, "vmax": rho_top}
    size = max(1.0, min(20.0, 4e4 / max(len(x), 1)))
    dots = ax.scatter(x, y, s=size, linewidths=0, **colours)
    ax.set_xlim(extent[0], extent[1])
    if axes[1] is not None:
        ax.set_ylim(extent[2], extent[3])
        ax.set_aspect("equal", adjustable="box")
        ax.set_ylabel("xyz"[axes[1]])
    else:
        ax.set_ylim(0.0, 1.1 * rho_top)
        ax.set_ylabel(r"$\rho$")
    ax.set_xlabel("xyz"[axes[0]])
    return dots


class _Blit:
    """Frames that change only an image (or the particles) and the title.
    The figure without them is drawn once; each frame pastes that back,
    draws the title, and writes the image's pixels directly (the grid
    through the fixed colour scale, mapped to the axes' pixels) or draws the
    particles: no redrawing of ticks and colour bar, several times faster
    than a full draw."""

    def __init__(self, fig, ax, art, norm=None, cmap="magma"):
        self.fig, self.ax, self.art = fig, ax, art
        self.norm = norm
        self.cmap = plt.get_cmap(cmap)
        self.title = ax.set_title(" ", fontsize=12)
        art.set_visible(False)
        fig.canvas.draw()
        self.background = fig.canvas.copy_from_bbox(fig.bbox)
        box = ax.get_window_extent()
        height = fig.canvas.get_width_height()[1]
        # the pixels inside the axes' frame, rows from the top of the canvas
        self.cols = (int(round(box.x0)) + 1, int(round(box.x1)) - 1)
        self.rows = (height - int(round(box.y1)) + 1, height - int(round(box.y0)) - 1)

    @property
    def shape(self):
        """(rows, columns) of the image's pixels."""
        return self.rows[1] - self.rows[0], self.cols[1] - self.cols[0]

    def frame(self, grid, label, width, height):
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        self.title.set_text(label)
        self.ax.draw_artist(self.title)
        if grid is None:  # an artist (the particles) drawn by matplotlib, inside the axes
            self.art.set_visible(True)
            self.ax.draw_artist(self.art)
            for spine in self.ax.spines.values():
                self.ax.draw_artist(spine)
            buf = np.array(canvas.buffer_rgba())[..., :3]
            assert buf.shape[:2] == (height, width), buf.shape
            return buf
        buf = np.array(canvas.buffer_rgba())[..., :3]
        assert buf.shape[:2] == (height, width), buf.shape
        ny, nx = self.shape
        iy = np.minimum((np.arange(ny) + 0.5) * grid.shape[0] / ny, grid.shape[0] - 1).astype(int)
        ix = np.minimum((np.arange(nx) + 0.5) * grid.shape[1] / nx, grid.shape[1] - 1).astype(int)
        g = grid[iy[::-1]][:, ix]  # nearest pixel; row 0 of the grid is the bottom
        values = np.where(g > 0, g, np.nan) if isinstance(self.norm, LogNorm) else g
        rgba = self.cmap(self.norm(values), bytes=True)
        rgba[np.isnan(values)] = (0, 0, 0, 255)  # the axes' background
        buf[self.rows[0] : self.rows[1], self.cols[0] : self.cols[1]] = rgba[..., :3]
        return buf


def _rgb(fig, width, height):
    fig.canvas.draw()
    buf = np.asarray(fig.canvas.buffer_rgba())[..., :3]
    assert buf.shape[:2] == (height, width), buf.shape
    return buf
