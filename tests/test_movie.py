"""Movies (toystar animate): one frame per snapshot, a fixed colour scale, MP4 and GIF."""

import imageio_ffmpeg
import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from toystar.cli import main
from toystar.io.output import snapshot_paths
from toystar.plotting import movie

# one worker under pytest-xdist for the module's shared fixture (Makefile: --dist loadgroup);
# the same as tests/test_movie.py's and tests/test_interop.py's, which compile the same 3D loops
pytestmark = pytest.mark.xdist_group("interop-movie")

RUN = """
dim = {dim}
smoothing_length = "adaptive"
dt = 0.01
steps = 12
output_every = 2
damping = 0.0
gravity = 0.0
viscosity = "monaghan"
eos = "adiabatic"
[[body]]
n_particles = 150
mass = 1.0
radius = 0.4
center = {left}
velocity = {right_v}
[[body]]
n_particles = 150
mass = 1.0
radius = 0.4
center = {right}
velocity = {left_v}
"""


def _run(tmp_path, dim):
    zeros = [0.0] * (dim - 1)
    text = RUN.format(dim=dim, left=[-0.5, *zeros], right=[0.5, *zeros], right_v=[2.0, *zeros], left_v=[-2.0, *zeros])
    (tmp_path / "c.toml").write_text(text)
    out = tmp_path / f"run{dim}"
    res = CliRunner().invoke(main, ["run", str(tmp_path / "c.toml"), "--out", str(out), "--quiet", "--no-figures"])
    assert res.exit_code == 0, res.output
    return out


@pytest.fixture(scope="module")
def run2d(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("movie"), 2)


def test_mp4_has_one_frame_per_snapshot_at_720p(run2d, tmp_path):
    out = tmp_path / "m.mp4"
    res = CliRunner().invoke(main, ["animate", str(run2d), "--out", str(out), "--render", "rho"])
    assert res.exit_code == 0, res.output
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = list(reader)
    assert meta["codec"] == "h264" and min(meta["size"]) >= 720
    assert len(frames) == len(snapshot_paths(run2d)) == 7


def test_colour_scale_and_axes_are_fixed_over_the_run(run2d, tmp_path, monkeypatch):
    """The colour bar and the axes (everything outside the image and the
    title) are the same pixels in every frame; the image itself changes."""
    frames = []
    monkeypatch.setattr(movie._Writer, "add", lambda self, rgb: frames.append(rgb.copy()))
    monkeypatch.setattr(movie._Writer, "close", lambda self: None)
    movie.write_movie(snapshot_paths(run2d), tmp_path / "x.mp4", field="rho", size=(640, 360))
    assert len(frames) == 7
    bar = (slice(36, 324), slice(int(0.86 * 640), int(0.92 * 640)))  # the colour bar and its ticks
    for f in frames[1:]:
        assert np.array_equal(f[bar], frames[0][bar])
    image = (slice(60, 300), slice(60, 500))
    assert not np.array_equal(frames[0][image], frames[-1][image])


def test_gif_of_particles_and_of_a_3d_column(tmp_path):
    out3 = _run(tmp_path, 3)
    gif = tmp_path / "p.gif"
    res = CliRunner().invoke(main, ["animate", str(out3), "--out", str(gif), "--size", "720x720"])
    assert res.exit_code == 0, res.output
    im = Image.open(gif)
    assert im.size == (720, 720) and im.n_frames == 7
    col = tmp_path / "col.mp4"
    res = CliRunner().invoke(main, ["animate", str(out3), "--out", str(col), "--render", "rho", "--log"])
    assert res.exit_code == 0 and "7 frames" in res.output, res.output
    # a slice past the stars is drawn, and said to be empty; a view of no axis is refused, not a KeyError
    res = CliRunner().invoke(main, ["animate", str(out3), "--out", str(col), "--render", "rho", "--slice", "z=50"])
    assert res.exit_code == 0 and "every frame is empty" in res.output and "the plane z=50" in res.output
    for args, words in ((["--project", "q"], "project 'q': the line of sight must be x, y or z"),
                        (["--project", "x", "--slice", "z=0"], "give one of project, slice, not both")):  # fmt: skip
        res = CliRunner().invoke(main, ["animate", str(out3), "--out", str(tmp_path / "x.gif"), *args])
        assert res.exit_code == 2 and words in res.output and "Traceback" not in res.output, res.output


def test_bad_movie_requests_are_refused(run2d, tmp_path):
    for args, words in (
        (["--out", str(tmp_path / "m.avi")], ".mp4 or .gif"),
        (["--out", str(tmp_path / "m.mp4"), "--size", "big"], "WIDTHxHEIGHT"),
        (["--out", str(tmp_path / "m.mp4"), "--size", "641x360"], "even"),
        (["--out", str(tmp_path / "m.gif"), "--size", "100000x100000"], "of 16 to 8192 pixels"),
        (["--out", str(tmp_path / "m.mp4"), "--render", "colour"], "allowed: rho"),
        (["--out", str(tmp_path / "m.mp4"), "--field", "colour"], "allowed: rho"),  # (render's name for it)
        (
            ["--out", str(tmp_path / "m.mp4"), "--fps", "0"],
            "fps = 0: frames per second must be from 1 to 120 for an MP4",
        ),
        (["--out", str(tmp_path / "m.gif"), "--fps", "60"], "from 1 to 50 for a GIF"),
        (["--out", str(tmp_path / "m.mp4"), "--fps", "1000000"], "from 1 to 120"),
        (
            ["--out", str(tmp_path / "m.mp4"), "--project", "x"],
            "project and slice apply to 3D snapshots; this one is 2D",
        ),
    ):
        res = CliRunner().invoke(main, ["animate", str(run2d), *args])
        assert res.exit_code == 2 and words in res.output, (args, res.output)
    res = CliRunner().invoke(main, ["animate", str(tmp_path / "nothing"), "--out", str(tmp_path / "m.mp4")])
    assert res.exit_code == 2 and "no such run folder" in res.output
    assert not list(tmp_path.glob("*.mp4")) and not list(tmp_path.glob(".*tmp*"))


def test_one_frame_as_png(run2d, tmp_path):
    out = tmp_path / "f.png"
    res = CliRunner().invoke(main, ["animate", str(run2d), "--render", "rho", "--out", str(out), "--frame", "3"])
    assert res.exit_code == 0, res.output
    assert Image.open(out).size == (1280, 720)
    res = CliRunner().invoke(main, ["animate", str(run2d), "--out", str(tmp_path / "g.png"), "--frame", "7"])
    assert res.exit_code == 2 and "frames 0 to 6" in res.output


def test_the_schemes_fields_from_the_snapshot_files(run2d, tmp_path):
    # the standard scheme's alpha (1 everywhere without a switch) read back
    # from the files renders to itself, in a render and in a movie's frame
    grid = tmp_path / "a.npz"
    res = CliRunner().invoke(
        main, ["render", str(run2d), "--field", "alpha", "--out", str(tmp_path / "a.png"), "--save-grid", str(grid)]
    )
    assert res.exit_code == 0, res.output
    g = np.load(grid)["grid"]
    assert np.abs(g[g > 0] - 1.0).max() < 1e-12 and (g > 0).mean() > 0.1
    out = tmp_path / "f.png"
    res = CliRunner().invoke(main, ["animate", str(run2d), "--render", "divv", "--out", str(out), "--frame", "3"])
    assert res.exit_code == 0, res.output
    assert Image.open(out).size == (1280, 720)


def test_a_damaged_snapshot_is_left_out_and_named(run2d, tmp_path):
    """A snapshot cut short (a copy interrupted) is left out of the movie,
    named on stderr, and not touched; a run with none readable is refused."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(run2d, run)
    paths = snapshot_paths(run)
    cut = paths[3]
    cut.write_bytes(cut.read_bytes()[:2000])
    gif = tmp_path / "p.gif"
    res = CliRunner().invoke(main, ["animate", str(run), "--out", str(gif), "--size", "320x320"])
    assert res.exit_code == 0, res.output
    assert Image.open(gif).n_frames == len(paths) - 1 == 6
    assert f"left out {cut}" in res.output and "6 frames" in res.output
    assert cut.stat().st_size == 2000
    for p in paths:
        p.write_bytes(b"")
    res = CliRunner().invoke(main, ["animate", str(run), "--out", str(tmp_path / "q.gif")])
    assert res.exit_code == 2 and "none of the run's 7 snapshots reads" in res.output, res.output
    assert not (tmp_path / "q.gif").exists()


def test_ffmpeg_says_nothing_on_the_terminal(run2d, tmp_path):
    """ffmpeg's warnings (two frames at 120 fps: "not enough frames to
    estimate rate") stay off the user's terminal; toystar's own line stays."""
    import shutil
    import subprocess
    import sys

    run = tmp_path / "run"
    shutil.copytree(run2d, run)
    for p in snapshot_paths(run)[2:]:
        p.unlink()
    out = tmp_path / "two.mp4"
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "animate", str(run), "--out", str(out), "--fps", "120"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "2 frames" in r.stdout, r.stderr
    assert r.stderr == "", r.stderr


def _points(pos):
    from types import SimpleNamespace

    pos = np.asarray(pos, dtype=float)
    full = np.zeros((len(pos), 3))
    full[:, : pos.shape[1]] = pos
    return SimpleNamespace(pos=full, dim=pos.shape[1])


def test_particle_panels_frame_the_particles():
    """figures._limits: a star about the origin keeps the report's frame, at
    least the unit square, 5% wider than the particles (1.05 x max(|x|, 1));
    a body elsewhere (a box from 2 to 3) is framed where it is, not with
    the origin."""
    from toystar.plotting.figures import _limits

    star = _points([[-0.7, 0.1], [0.75, -0.2], [0.0, 0.7]])
    assert _limits([star]) == (0.0, 0.0, 1.05)
    collision = _points([[-1.75, 0.0], [1.75, 0.5], [0.0, -0.5]])
    assert _limits([collision]) == (0.0, 0.0, pytest.approx(1.05 * 1.75))
    box = _points([[2.0, 2.0], [3.0, 2.5]])
    cx, cy, half = _limits([box, _points([[2.0, 2.0], [3.0, 3.0]])])
    assert (cx, cy, half) == (2.5, 2.5, pytest.approx(0.525))
    line = _points([[5.0], [7.0]])
    assert _limits([line]) == (6.0, 0.0, pytest.approx(1.05))
