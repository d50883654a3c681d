"""The Python API (toystar.load_config / run / load / load_run / render /
export / to_sarracen) and the exports, read back."""

import json
import re
import shutil
import subprocess

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

import toystar
from toystar.cli import main
from toystar.exports import read_splash
from toystar.runner import OutputError

# one worker under pytest-xdist for the module's shared fixture (Makefile: --dist loadgroup),
# with test_sweep.py after it (see there)
pytestmark = pytest.mark.xdist_group("api-sweep")

RUN_FILE = """
dim = 2
kernel = "cubic"
smoothing_length = "adaptive"
dt = 0.01
steps = 10
output_every = 5
damping = 1.0
gravity = "equilibrium"
[[body]]
n_particles = 400
mass = 2.0
radius = 0.75
lattice = "hexagonal"
"""


@pytest.fixture(scope="module")
def star(tmp_path_factory):
    folder = tmp_path_factory.mktemp("api")
    (folder / "star.toml").write_text(RUN_FILE)
    cfg = toystar.load_config(folder / "star.toml")
    cfg = cfg.model_copy(update={"steps": 20})
    run = toystar.run(cfg, out=folder / "runs" / "star")
    return folder, cfg, run


def test_the_readme_calls_work_as_written(star):
    folder, cfg, run = star
    assert cfg.steps == 20 and run.completed
    snap = toystar.load(folder / "runs/star/snapshots/snap_0004.h5")
    assert snap.time == pytest.approx(0.2) and snap.dim == 2 and snap.config.steps == 20
    n = cfg.n_particles
    assert snap.pos.shape == (n, 2) and snap.vel.shape == (n, 2)
    for a in (snap.mass, snap.rho, snap.pressure, snap.h, snap.ids, snap.body):
        assert a.shape == (n,)
    assert sorted(snap.ids) == list(range(1, n + 1))
    # pos is in the run's coordinates: the star is centred on the origin, not shifted into the box
    assert np.abs(snap.pos.mean(axis=0)).max() < 0.05
    assert snap.mass.sum() == pytest.approx(2.0)


def test_in_memory_run_equals_the_run_on_disk(star):
    folder, cfg, run = star
    mem = toystar.run(cfg)
    assert mem.path is None and len(mem.snapshots) == len(run.snapshots) == 5
    for a, b in zip(mem.snapshots, run.snapshots, strict=True):
        assert a.time == b.time and np.array_equal(a.pos, b.pos) and np.array_equal(a.rho, b.rho)
    for col in ("time", "kinetic", "total", "px"):
        assert np.array_equal(mem.diagnostics[col], run.diagnostics[col])


def test_run_takes_a_dict_of_run_file_keys_and_names_a_wrong_type(star):
    folder, cfg, run = star
    data = {"dim": 2, "dt": 0.01, "steps": 20, "output_every": 5, "body": [{"n_particles": 400}]}
    data.update(kernel="cubic", smoothing_length="adaptive", gravity="equilibrium")
    data["body"][0].update(mass=2.0, radius=0.75, lattice="hexagonal")
    mem = toystar.run(data)  # (RUN_FILE's keys, steps = 20: the star fixture's run)
    assert np.array_equal(mem.snapshots[-1].pos, run.snapshots[-1].pos)
    with pytest.raises(toystar.ConfigError, match="the config dict: key 'steps'"):
        toystar.run({**data, "steps": -1})
    with pytest.raises(TypeError, match=r"a dict of run-file keys or a run file's path \(got int\)"):
        toystar.run(42)


def test_restart_goes_on_past_the_end_as_one_longer_run(star, tmp_path):
    folder, cfg, run = star
    shutil.copytree(folder / "runs" / "star", tmp_path / "star")
    more = toystar.restart(tmp_path / "star", steps=30)
    assert more.completed and more.final.step == 30 and more.config.steps == 30
    whole = toystar.run(cfg.model_copy(update={"steps": 30}))
    assert np.array_equal(more.final.pos, whole.snapshots[-1].pos) and np.array_equal(more.final.rho, whole.final.rho)
    assert list(more.diagnostics.step) == [0, 5, 10, 15, 20, 25, 30]


def test_load_run_gives_columns_and_lazy_snapshots(star):
    folder, cfg, run = star
    lr = toystar.load_run(folder / "runs/star")
    assert lr.config.model_dump() == cfg.model_dump()
    assert list(lr.diagnostics.step) == [0, 5, 10, 15, 20]
    assert len(lr.snapshots) == 5 and lr.final.step == 20
    assert [s.step for s in lr.snapshots[1:3]] == [5, 10]
    with pytest.raises(OutputError, match="not a toystar run folder"):
        toystar.load_run(folder)


def test_model_copy_validates_and_rederives():
    cfg = toystar.parse_config(
        {"dim": 2, "n": 1.0, "body": [{"n_particles": 50}, {"n_particles": 50, "center": [3, 0]}]}
    )
    assert cfg.gamma == 2.0
    new = cfg.model_copy(update={"n": 1.5, "body[1].mass": 3.0})
    assert new.gamma == pytest.approx(1 + 1 / 1.5)  # re-derived, not kept from the old n
    assert new.body[1].mass == 3.0 and new.body[0].mass == cfg.body[0].mass
    with pytest.raises(toystar.ConfigError, match="key 'k' = -1"):
        cfg.model_copy(update={"k": -1})
    with pytest.raises(toystar.ConfigError, match="no body 5"):
        cfg.model_copy(update={"body[5].mass": 1.0})


def test_csv_export_reads_back(star, tmp_path):
    folder, cfg, run = star
    snap = run.final
    out = toystar.export(snap, "csv", tmp_path / "s.csv")
    df = pd.read_csv(out, comment="#")
    assert list(df.columns) == ["id", "body", "x", "y", "vx", "vy", "m", "h", "density", "u", "pressure"]
    assert np.array_equal(df["x"].to_numpy(), snap.pos[:, 0])  # %.17g: exact
    assert np.array_equal(df["density"].to_numpy(), snap.rho)
    assert np.array_equal(df["id"].to_numpy(), snap.ids)


@pytest.mark.parametrize("dim", [1, 3])
def test_splash_export_reads_back_in_every_dimension(dim, tmp_path):
    cfg = toystar.parse_config(
        {"dim": dim, "steps": 2, "output_every": 1, "smoothing_length": 0.2, "body": [{"n_particles": 100}]}
    )
    snap = toystar.run(cfg).final
    path = toystar.export(snap, "splash", tmp_path / "s.ascii")
    time, gamma, labels, data = read_splash(path)
    assert time == snap.time and gamma == pytest.approx(cfg.resolved_gamma())
    axes = "xyz"[:dim]
    assert labels == ["id", "body", *axes, *(f"v{a}" for a in axes), "m", "h", "density", "u", "pressure"]
    assert np.array_equal(data[:, 2 : 2 + dim], snap.pos)
    assert np.array_equal(data[:, labels.index("h")], snap.h)


@pytest.mark.skipif(shutil.which("splash") is None, reason="SPLASH is not installed (.ci/run installs Debian's splash)")
def test_splash_itself_reads_and_renders_the_export(star, tmp_path):
    """Real SPLASH (splash -f ascii) finds the time, gamma and every column
    from the labels, and its density map of the file agrees with toystar's
    render of the snapshot: the same total within 1%, and the median pixel
    inside the star (rho > 0.8 of the peak) within 0.5%. (SPLASH's map is up
    to ~1-2% lower where h is large, most at the star's edge; not traced to
    its cause yet: toystar's renders equal sarracen's and the brute-force sum
    to 1e-6.)"""
    folder, cfg, run = star
    snap = run.final
    path = toystar.export(snap, "splash", tmp_path / "star.ascii")
    res = subprocess.run(
        ["splash", "-x", "3", "-y", "4", "-r", "9", "-dev", "/png", "-o", "ascii", path.name],
        cwd=tmp_path, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120,
    )  # fmt: skip
    log = res.stdout + res.stderr
    assert "setting time" in log and "coords in cols  3 to  4" in log
    assert "density in column  9, mass in  7, h in  8" in log
    assert "thermal energy in 10" in log and "pressure in column 11" in log and "velocity in cols  5 to  6" in log
    pix = (tmp_path / "star.ascii_density_proj.pix").read_text().splitlines()
    header = [line for line in pix if line.startswith("#")]
    nx, ny = (int(v) for v in header[-1].split()[1:3])
    theirs = np.array(" ".join(line for line in pix if not line.startswith("#")).split(), float).reshape(ny, nx)
    num = r"[-+]?\d\.\d+E[-+]\d+"
    x0, _ = (float(v) for v in re.findall(num, next(h for h in header if "x axis" in h)))
    y0, y1 = (float(v) for v in re.findall(num, next(h for h in header if "y axis" in h)))
    d = (y1 - y0) / ny  # square pixels; SPLASH's pixel i spans [x0 + i d, x0 + (i + 1) d]
    ours = toystar.render(snap, "rho", max(nx, ny), extent=(x0, x0 + nx * d, y0, y0 + ny * d), conserve=False)
    assert ours.grid.shape == theirs.shape
    inner = theirs > 0.8 * theirs.max()
    assert inner.mean() > 0.2
    assert np.median(np.abs(ours.grid[inner] / theirs[inner] - 1)) < 5e-3
    assert theirs.sum() == pytest.approx(ours.grid.sum(), rel=1e-2)


def test_to_sarracen_round_trip(star):
    folder, cfg, run = star
    snap = run.final
    sdf = toystar.to_sarracen(snap)
    assert np.array_equal(sdf["x"].to_numpy(), snap.pos[:, 0]) and np.array_equal(sdf["rho"].to_numpy(), snap.rho)
    assert sdf.params["time"] == snap.time and sdf.get_dim() == 2
    assert type(sdf.kernel).__name__ == "CubicSplineKernel"
    # sarracen's own render of its frame equals toystar's (no normalisation, same pixels)
    r = toystar.render(snap, "rho", 120, conserve=False)
    x0, x1, y0, y1 = r.extent
    ny, nx = r.grid.shape
    theirs = sdf.sph_interpolate("rho", x_pixels=nx, y_pixels=ny, xlim=(x0, x1), ylim=(y0, y1), normalize=False)
    assert np.abs(theirs - r.grid).max() < 1e-5 * r.grid.max()


def test_cli_export(star, tmp_path):
    folder, cfg, run = star
    snap_path = folder / "runs/star/snapshots/snap_0004.h5"
    out = tmp_path / "x.csv"
    res = CliRunner().invoke(main, ["export", str(snap_path), "--to", "csv", "--out", str(out)])
    assert res.exit_code == 0 and out.exists(), res.output
    res = CliRunner().invoke(main, ["export", str(snap_path), "--to", "fits"])
    assert res.exit_code == 2 and "fits" in res.output
    res = CliRunner().invoke(main, ["export", str(tmp_path / "missing.h5"), "--to", "csv"])
    assert res.exit_code == 2 and "no such file" in res.output
    # a folder that does not exist: the file asked for is named (not its temporary name)
    res = CliRunner().invoke(main, ["export", str(snap_path), "--to", "csv", "--out", str(tmp_path / "no" / "x.csv")])
    assert res.exit_code == 2 and f"{tmp_path / 'no' / 'x.csv'}: No such file or directory" in res.output


def test_cli_takes_a_run_folder_for_its_last_complete_snapshot(star, tmp_path):
    folder, cfg, run = star
    copy = tmp_path / "star"
    shutil.copytree(folder / "runs/star", copy)
    snaps = sorted((copy / "snapshots").glob("snap_*.h5"))
    damaged = snaps[-1]
    damaged.write_bytes(damaged.read_bytes()[:2000])  # a run killed while writing: skipped
    last = snaps[-2]
    res = CliRunner().invoke(main, ["info", str(copy)])
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["path"] == str(last) and f"its last complete snapshot, {last}" in res.stderr
    out = tmp_path / "folder.csv"
    res = CliRunner().invoke(main, ["export", str(copy), "--to", "csv", "--out", str(out)])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["export", str(last), "--to", "csv", "--out", str(tmp_path / "file.csv")])
    assert res.exit_code == 0 and out.read_text() == (tmp_path / "file.csv").read_text()
    res = CliRunner().invoke(main, ["render", str(copy), "--field", "pressure", "--resolution", "64"])
    assert res.exit_code == 0 and last.with_name(f"{last.stem}_pressure.png").stat().st_size > 1000, res.output
    # a folder with no snapshots is still refused, saying what it is
    res = CliRunner().invoke(main, ["info", str(copy / "snapshots")])
    assert res.exit_code == 2 and "a folder, not a snapshot file" in res.output


def test_render_and_export_take_a_file_or_a_run_folder_as_the_cli_does(star, tmp_path):
    folder, cfg, run = star
    copy = tmp_path / "star"
    shutil.copytree(folder / "runs/star", copy)
    snaps = sorted((copy / "snapshots").glob("snap_*.h5"))
    snaps[-1].write_bytes(snaps[-1].read_bytes()[:2000])  # damaged: the folder stands for the one before
    last = toystar.load(snaps[-2])
    for given in (snaps[-2], str(snaps[-2]), copy):
        np.testing.assert_array_equal(toystar.render(given, "rho", 64).grid, toystar.render(last, "rho", 64).grid)
    toystar.export(copy, "csv", tmp_path / "folder.csv")
    toystar.export(last, "csv", tmp_path / "snap.csv")
    assert (tmp_path / "folder.csv").read_text() == (tmp_path / "snap.csv").read_text()
    assert len(toystar.to_sarracen(copy)) == cfg.n_particles
    with pytest.raises(TypeError, match=r"a snapshot file's path or a run folder \(got int\)"):
        toystar.render(42, "rho")
