"""The command line: help, version, run, info, plot, study, bench."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from toystar import __version__
from toystar.io.output import read_diagnostics, snapshot_paths
from toystar.io.snapshot import read_snapshot

SMALL = """
dim = 2
kernel = "cubic"
dt = 0.04
steps = 20
output_every = 5
threads = {threads}
[[body]]
n_particles = 150
"""


def toystar(*args, check=True):
    r = subprocess.run([sys.executable, "-m", "toystar.cli", *map(str, args)], capture_output=True, text=True)
    if check:
        assert r.returncode == 0, r.stderr
    return r


def test_help_and_version():
    assert "run" in toystar("--help").stdout and "study" in toystar("--help").stdout
    assert __version__ in toystar("--version").stdout


@pytest.fixture
def small_run(tmp_path):
    run_file = tmp_path / "small.toml"
    run_file.write_text(SMALL.format(threads=1))
    out = tmp_path / "out"
    toystar("run", run_file, "--out", out, "--quiet")
    return run_file, out


def test_run_writes_snapshots_diagnostics_and_figures(small_run):
    _, out = small_run
    snaps = snapshot_paths(out)
    assert [read_snapshot(s).step for s in snaps] == [0, 5, 10, 15, 20]
    rows = read_diagnostics(out)
    assert [r["step"] for r in rows] == [0, 5, 10, 15, 20]
    for name in ("particles.png", "animation.gif", "movie.mp4", "density_profile.png", "energy.png"):
        assert (out / "figures" / name).stat().st_size > 1000
    assert (out / "run.toml").exists()


def test_energy_history_draws_the_diagnostics(small_run, tmp_path):
    """figures.energy_history: the series drawn are the diagnostics' columns,
    and the total's relative change is (E - E_0) / |E_0| of diagnostics.csv."""
    from toystar.plotting.figures import energy_history

    _, out = small_run
    rows = read_diagnostics(out)
    drawn = energy_history(out, tmp_path / "e.png")
    assert (tmp_path / "e.png").stat().st_size > 10_000
    e = np.array([r["total"] for r in rows])
    np.testing.assert_array_equal(drawn["time"], [r["time"] for r in rows])
    np.testing.assert_array_equal(drawn["kinetic"], [r["kinetic"] for r in rows])
    np.testing.assert_allclose(drawn["change"], e / abs(e[0]) - np.sign(e[0]), rtol=0, atol=1e-15)
    assert drawn["change"][-1] < -1e-3  # (the report's damping takes energy out)
    assert energy_history(tmp_path, tmp_path / "none.png") is None  # (no diagnostics.csv)


def test_refuses_to_clobber_another_run(small_run):
    run_file, out = small_run
    before = {p: p.stat().st_mtime_ns for p in snapshot_paths(out)}
    r = toystar("run", run_file, "--out", out, check=False)
    assert r.returncode == 2 and "--overwrite" in r.stderr
    assert {p: p.stat().st_mtime_ns for p in snapshot_paths(out)} == before
    toystar("run", run_file, "--out", out, "--overwrite", "--quiet", "--no-figures")


def test_restart_of_a_complete_run_says_so_and_changes_no_snapshot(small_run):
    _, out = small_run
    before = {p: p.stat().st_mtime_ns for p in snapshot_paths(out)}
    r = toystar("run", "--restart", out, "--quiet", "--no-figures")
    assert "the run was complete already (step 20, t = 0.8); no steps taken" in r.stdout, r.stdout
    assert {p: p.stat().st_mtime_ns for p in snapshot_paths(out)} == before


def test_unwritable_folder_gives_a_clear_message(tmp_path, small_run):
    run_file, _ = small_run
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = toystar("run", run_file, "--out", blocker / "sub", check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "cannot write" in r.stderr


def test_same_run_file_identical_snapshots_at_1_and_2_threads(tmp_path, small_run):
    _, out1 = small_run
    f2 = tmp_path / "two.toml"
    f2.write_text(SMALL.format(threads=2))
    out2 = tmp_path / "out2"
    toystar("run", f2, "--out", out2, "--quiet", "--no-figures")
    for a, b in zip(snapshot_paths(out1), snapshot_paths(out2), strict=True):
        sa, sb = read_snapshot(a), read_snapshot(b)
        for name in ("pos", "vel", "rho", "pressure", "acc", "ids"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))


def test_more_threads_than_cores_are_named_and_the_results_do_not_change(tmp_path, small_run):
    _, out1 = small_run
    f = tmp_path / "many.toml"
    f.write_text(SMALL.format(threads=1000))
    r = toystar("run", f, "--out", tmp_path / "many", "--quiet", "--no-figures")
    used = re.search(r"threads = 1000 asked for; running on (\d+), the most numba has here", r.stderr)
    assert used, r.stderr
    log = (tmp_path / "many" / "run.log").read_text()
    assert f"| {used.group(1)} threads |" in log and "threads = 1000 asked for" in log
    sa, sb = read_snapshot(snapshot_paths(out1)[-1]), read_snapshot(snapshot_paths(tmp_path / "many")[-1])
    np.testing.assert_array_equal(sa.pos, sb.pos)


def test_info_and_plot(small_run, tmp_path):
    _, out = small_run
    snap = snapshot_paths(out)[-1]
    info = json.loads(toystar("info", snap).stdout)
    assert info["n_particles"] == 150 and info["step"] == 20 and info["dim"] == 2
    assert info["kernel"] == "cubic" and info["optional_fields"] == [] and len(info["center_of_mass"]) == 2
    # the energies and momentum of the same step in diagnostics.csv
    last = read_diagnostics(out)[-1]
    assert info["kinetic_energy"] == pytest.approx(last["kinetic"], rel=1e-12)
    assert info["momentum"] == pytest.approx([last["px"], last["py"]], abs=1e-14)
    s = read_snapshot(snap)
    assert info["h_range"] == [s.h.min(), s.h.max()]
    png = tmp_path / "p.png"
    toystar("plot", snap, "--out", png)
    assert png.stat().st_size > 1000


def test_plot_and_render_refuse_a_file_type_matplotlib_cannot_write(small_run, tmp_path):
    from click.testing import CliRunner

    from toystar.cli import main

    _, out = small_run
    for command in ("plot", "render"):
        res = CliRunner().invoke(main, [command, str(out), "--out", str(tmp_path / "p.txt")])
        assert res.exit_code == 2 and "matplotlib writes no '.txt' files; use .png" in res.output, res.output
        assert "Traceback" not in res.output and not (tmp_path / "p.txt").exists()


@pytest.mark.parametrize("command", ["info", "plot"])
def test_info_and_plot_refuse_foreign_files(tmp_path, command):
    bad = tmp_path / "bad.h5"
    bad.write_text("hello")
    r = toystar(command, bad, check=False)
    assert r.returncode == 2 and "not a readable HDF5 file" in r.stderr and "Traceback" not in r.stderr


def test_numerical_blow_up_is_caught(tmp_path):
    run_file = tmp_path / "unstable.toml"
    run_file.write_text("dt = 3.0\nsteps = 100\noutput_every = 1\n[[body]]\nn_particles = 100\n")
    out = tmp_path / "out"
    r = toystar("run", run_file, "--out", out, "--quiet", check=False)
    assert r.returncode == 3
    assert "at step" in r.stderr and "ids [" in r.stderr and "stability limit" in r.stderr
    assert "Traceback" not in r.stderr
    for s in snapshot_paths(out):  # every snapshot written before the failure is intact
        assert np.isfinite(read_snapshot(s).pos).all()


def test_bench_json_small_case():
    r = toystar("bench", "--case", "disc2d", "--n", 3000, "--threads", 1, "--repeats", 2, "--json")
    data = json.loads(r.stdout.strip().splitlines()[-1])
    for key in ("n_particles", "threads", "seconds_per_step", "neighbours_per_particle", "peak_rss_mb"):
        assert key in data
    assert data["n_particles"] == 3000 and data["threads"] == 1
    # h = 1.2 spacings, support 2h: pi (2.4)^2 = 18 neighbours in the bulk, fewer at the edge
    assert 13 < data["neighbours_per_particle"] < 19
    assert data["seconds_per_step"] > 0
    # memory above the idle interpreter, per particle
    assert 0 < data["idle_rss_mb"] <= data["peak_rss_mb"]
    expected = (data["peak_rss_mb"] - data["idle_rss_mb"]) * 2**20 / 3000
    assert abs(data["bytes_per_particle"] - expected) <= 1e-9 * max(expected, 1.0)


def test_bench_table_shows_no_time_per_pair_without_pairs():
    # (toystar bench --n 1 has no pairs: ns_per_pair is None, not 1e9 s / 1e-300
    # pairs, some 3e291 ns; a run of one particle is not run here, as its arrays
    # would compile the loops again: see test_one_step_and_one_particle_...)
    from toystar.bench import print_table

    r = {"case": "disc2d", "kernel": "cubic", "n_particles": 1, "threads": 1, "seconds_per_step": 2e-4}
    r |= {"ns_per_pair": None, "neighbours_per_particle": 0.0, "first_call_seconds": 0.6, "peak_rss_mb": 183.0}
    lines = []
    print_table([r, {**r, "ns_per_pair": 12.345}], echo=lines.append)
    assert lines[-2].split()[5] == "-" and lines[-1].split()[5] == "12.35"


def test_bench_binary_case_keeps_the_disc_spacing_in_two_unequal_stars():
    import math

    from toystar.bench import bench_case, case_config

    n = 3000
    disc, binary = case_config("disc2d", n, 2, "cubic"), case_config("binary2d", n, 2, "cubic")
    big, small = binary.body
    assert big.n_particles + small.n_particles == n and big.n_particles == 4 * small.n_particles
    assert big.mass + small.mass == pytest.approx(2.0, rel=1e-15)
    # the same mass per area in both stars, and h the same number of spacings
    assert big.mass / big.radius**2 == pytest.approx(small.mass / small.radius**2, rel=1e-12)
    spacing = math.sqrt(math.pi * (big.radius**2 + small.radius**2) / n)
    assert binary.smoothing_length == pytest.approx(1.2 * spacing, rel=1e-12)
    assert big.center[0] < -big.radius < 0 and small.center[0] > small.radius > 0  # apart along x
    assert binary.smoothing_length == pytest.approx(math.sqrt(1.25) * disc.smoothing_length, rel=1e-12)
    data = bench_case("binary2d", n, 2, repeats=1)
    assert 12 < data["neighbours_per_particle"] < 19


@pytest.mark.parametrize(
    "args, message",
    [
        (("--case", "disc3d"), "Invalid value for '--case': 'disc3d' is not one of"),
        (("--case", "disc2d", "--n", "0"), "Invalid value for '--n': 0 is not in the range x>=1"),
        (("--case", "disc2d", "--repeats", "-1"), "Invalid value for '--repeats'"),
        # (without --case these ran the whole standard table, sizes ignored)
        (("--n", "1"), "--n 1: applies to one case; give --case too"),
        (("--threads", "2", "--kernel", "quintic"), "--threads 2, --kernel quintic: apply to one case"),
        (("--case", "disc2d", "--large"), "--large adds N = 4e6 to the standard table"),
        (("--case", "disc2d", "--kernel", "cubic4"), "Invalid value for '--kernel': 'cubic4' is not one of"),
    ],
)
def test_bench_bad_options_give_a_clear_message(args, message):
    r = toystar("bench", *args, check=False)
    assert r.returncode == 2
    assert message in r.stderr and "Traceback" not in r.stderr


def test_full_disk_gives_a_clear_message_and_keeps_earlier_snapshots(tmp_path, monkeypatch):
    import errno

    import h5py
    from click.testing import CliRunner

    from toystar.cli import main
    from toystar.io import snapshot

    real = h5py.File
    calls = {"n": 0}

    def failing_file(path, mode="r", *args, **kwargs):
        if mode == "w" and kwargs.get("driver") != "core":  # (files on disk; not the run's in-memory layout)
            calls["n"] += 1
            if calls["n"] > 2:  # the third snapshot finds the disk full
                raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, mode, *args, **kwargs)

    monkeypatch.setattr(snapshot.h5py, "File", failing_file)
    run_file = tmp_path / "r.toml"
    run_file.write_text(SMALL.format(threads=1))
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["run", str(run_file), "--out", str(out), "--quiet", "--no-figures"])
    assert result.exit_code == 2
    assert "No space left on device" in result.output and "Traceback" not in result.output
    monkeypatch.setattr(snapshot.h5py, "File", real)
    assert [read_snapshot(s).step for s in snapshot_paths(out)] == [0, 5]
    assert not list(out.rglob("*.tmp"))


@pytest.mark.parametrize("dim,center", [(1, "[0.0]"), (3, "[0.0, 0.0, 0.0]")])
def test_run_in_1d_and_3d_writes_snapshots_and_figures(tmp_path, dim, center):
    run_file = tmp_path / f"star{dim}.toml"
    run_file.write_text(
        f"dim = {dim}\nsteps = 10\noutput_every = 5\n[[body]]\nn_particles = 200\ncenter = {center}\n"
        f"velocity = {center}\n"
    )
    out = tmp_path / "out"
    toystar("run", run_file, "--out", out, "--quiet")
    snap = read_snapshot(snapshot_paths(out)[-1])
    assert snap.dim == dim and snap.step == 10
    assert np.all(snap.pos[:, dim:] == 0.0) and np.isfinite(snap.rho).all()
    for name in ("particles.png", "animation.gif", "movie.mp4", "density_profile.png"):
        assert (out / "figures" / name).stat().st_size > 1000


def test_run_page_loads_in_a_browser(small_run, tmp_path):
    """toystar run writes index.html (toystar report rewrites it): the
    diagnostics, the run file, the figures and the movie, all loading."""
    from browser import open_page

    _, out = small_run
    (out / "index.html").unlink()
    toystar("report", out)
    text = (out / "index.html").read_text()
    assert "run.toml" in text and "kinetic" in text and "figures/movie.mp4" in text
    images, videos, failed = open_page(out / "index.html", tmp_path / "run.png")
    assert failed == [] and len(images) >= 3 and all(images.values())
    assert len(videos) == 1 and videos[0]["width"] == 1280
    res = toystar("report", tmp_path / "nothing", check=False)
    assert res.returncode == 2 and "no such folder" in res.stderr
    (tmp_path / "empty").mkdir()
    res = toystar("report", tmp_path / "empty", check=False)
    assert res.returncode == 2 and "holds no toystar outputs (a run's run.toml, a study's summary.json" in res.stderr


COLLISION = """
dim = 2
kernel = "cubic"
smoothing_length = "adaptive"
viscosity = "monaghan"
eos = "adiabatic"
dt = "courant"
t_end = 0.6
output_interval = 0.2
damping = 0.0
gravity = 1.0
threads = {threads}
[[body]]
n_particles = 400
radius = 0.5
center = [-0.55, -0.1]
velocity = [1.5, 0.0]
[[body]]
n_particles = 400
radius = 0.5
center = [0.55, 0.1]
velocity = [-1.5, 0.0]
"""


def test_adaptive_collision_identical_at_1_and_2_threads_in_separate_processes(tmp_path):
    # the adaptive-h traversal (quantile cells, large particles gathering
    # their own sums, later sweeps on the unconverged only) and the standard
    # scheme: each run in its own interpreter, every snapshot equal bit for bit
    outs = []
    for threads in (1, 2):
        run_file = tmp_path / f"c{threads}.toml"
        run_file.write_text(COLLISION.format(threads=threads))
        outs.append(tmp_path / f"out{threads}")
        toystar("run", run_file, "--out", outs[-1], "--quiet", "--no-figures")
    pairs = list(zip(snapshot_paths(outs[0]), snapshot_paths(outs[1]), strict=True))
    assert len(pairs) == 4
    last = read_snapshot(pairs[-1][0])
    assert last.h.max() > 2.0 * np.median(last.h)  # h did spread: the large-particle paths ran
    for a, b in pairs:
        sa, sb = read_snapshot(a), read_snapshot(b)
        for name in ("pos", "vel", "rho", "h", "u", "acc", "ids"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name))


def test_one_step_and_one_particle_are_said_in_the_singular(tmp_path):
    from click.testing import CliRunner

    from toystar.cli import _count, main

    # (two particles: one alone gives arrays numba types as another layout,
    # and the loops would compile again for it)
    run_file = tmp_path / "one.toml"
    run_file.write_text("dim = 2\nsteps = 1\n[[body]]\nn_particles = 2\n")
    res = CliRunner().invoke(main, ["run", str(run_file), "--out", str(tmp_path / "out"), "--quiet", "--no-figures"])
    assert res.exit_code == 0 and "toystar: 2 particles, 1 step in " in res.stdout, res.output
    assert (_count(1, "particle"), _count(0, "step"), _count(3, "step")) == ("1 particle", "0 steps", "3 steps")


def test_run_with_set_options_records_the_run_as_it_ran(tmp_path, monkeypatch):
    from click.testing import CliRunner

    from toystar.cli import main
    from toystar.config import load_config

    run_file = tmp_path / "star.toml"
    run_file.write_text("dim = 2\nsteps = 20\n[[body]]\nn_particles = 30\n")
    out = tmp_path / "out"
    args = ["run", str(run_file), "--out", str(out), "--quiet", "--no-figures", "--set", "steps=4", "--set", "n=1.5"]
    res = CliRunner().invoke(main, args)
    assert res.exit_code == 0, res.output
    ran = load_config(out / "run.toml")
    assert ran.steps == 4 and ran.n == 1.5 and read_snapshot(snapshot_paths(out)[-1]).step == 4
    # the closing line reports the total energy's change, as diagnostics.csv has it
    rows = read_diagnostics(out)
    e0, e1 = rows[0]["total"], rows[-1]["total"]
    m = re.search(r"total energy (\S+) to (\S+) \((\S+) relative\)", res.stdout)
    assert m is not None, res.stdout
    assert float(m[1]) == pytest.approx(e0, rel=1e-6) and float(m[2]) == pytest.approx(e1, rel=1e-6)
    assert float(m[3]) == pytest.approx((e1 - e0) / abs(e0), rel=1e-2) and e1 != e0
    res = CliRunner().invoke(main, ["show-config", str(run_file), "--set", "kernel=quintic"])
    assert res.exit_code == 0 and 'kernel = "quintic"' in res.stdout
    res = CliRunner().invoke(main, ["run", str(run_file), "--out", str(tmp_path / "bad"), "--set", "n=-1"])
    assert res.exit_code == 2 and "star.toml with n = -1: key 'n' = -1" in res.output
    assert not (tmp_path / "bad").exists()
    res = CliRunner().invoke(main, ["run", "--restart", str(out), "--set", "n=2"])
    assert res.exit_code == 2 and "takes no RUN_FILE, --out or --set" in res.output
    # a file on the command line is relative to the working directory, not to the run file's folder
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "star.toml").write_text("dim = 2\nsteps = 20\n")  # (the particles come from the file)
    snap = snapshot_paths(out)[-1]
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(
        main, ["show-config", "sub/star.toml", "--set", f"initial_conditions={snap.relative_to(tmp_path)}"]
    )
    assert res.exit_code == 0 and f'initial_conditions = "{snap.resolve()}"' in res.stdout, res.output


def test_a_step_past_a_stability_limit_is_said_at_the_start(tmp_path):
    """damping = 100 with dt = 0.04 (eps dt = 4 > 2): a note before the first
    step names the term and its limit, and the blow-up that follows is
    blamed on it; a stable run says nothing of the kind."""
    run_file = tmp_path / "damped.toml"
    text = SMALL.format(threads=1).replace("[[body]]", "damping = 100.0\n[[body]]")
    run_file.write_text(text)
    r = toystar("run", run_file, "--out", tmp_path / "out", "--quiet", "--no-figures", check=False)
    assert "note: dt = 0.04 is above the stability limit of damping (2 / eps) = 0.02 at t = 0" in r.stderr
    assert r.returncode == 3 and "is above the stability limit of damping (2 / eps) = 0.02" in r.stderr.splitlines()[-1]
    run_file.write_text(SMALL.format(threads=1))
    r = toystar("run", run_file, "--out", tmp_path / "fine", "--quiet", "--no-figures")
    assert "stability limit" not in r.stderr
