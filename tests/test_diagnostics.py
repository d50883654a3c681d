"""diagnostics.csv between snapshots (``diagnostics_every``): rows at the
steps asked for, the same run either way, restarts, blow-ups and a row cut
short by a crash."""

import subprocess
import sys

import numpy as np
import pytest

from conftest import make_config
from toystar import api
from toystar.config import ConfigError, parse_config
from toystar.io.output import RunWriter, read_diagnostics, snapshot_paths
from toystar.io.snapshot import read_snapshot
from toystar.runner import restart_run, start_run
from toystar.simulation import NumericalError, Simulation

STANDARD = {"eos": "adiabatic", "viscosity": "monaghan", "gravity": 0.0, "damping": 0.0}


def _steps(folder):
    return [r["step"] for r in read_diagnostics(folder)]


def test_rows_every_few_steps_and_the_run_unchanged(tmp_path):
    cfg = make_config(steps=25, output_every=10, diagnostics_every=3, **STANDARD)
    plain = make_config(steps=25, output_every=10, **STANDARD)
    start_run(cfg, tmp_path / "every", progress=False)
    start_run(plain, tmp_path / "plain", progress=False)
    assert _steps(tmp_path / "every") == [0, 3, 6, 9, 10, 12, 15, 18, 20, 21, 24, 25]
    assert _steps(tmp_path / "plain") == [0, 10, 20, 25]
    # recording the rows leaves the run as it was, to the bit
    for a, b in zip(snapshot_paths(tmp_path / "every"), snapshot_paths(tmp_path / "plain"), strict=True):
        sa, sb = read_snapshot(a), read_snapshot(b)
        for name in ("pos", "vel", "u", "h", "acc"):
            np.testing.assert_array_equal(getattr(sa, name), getattr(sb, name), err_msg=name)
    rows = {r["step"]: r for r in read_diagnostics(tmp_path / "every")}
    for r in read_diagnostics(tmp_path / "plain"):
        assert rows[r["step"]] == r
    # a row between snapshots is that step's state: stepped by hand
    sim = Simulation(cfg)
    for _ in range(6):
        sim.step()
    expect = sim.diagnostics()
    assert rows[6] == expect
    # the ideal gas without damping conserves the total energy at every row
    totals = np.array([r["total"] for r in rows.values()])
    assert np.max(np.abs(totals / totals[0] - 1.0)) < 1e-2


def test_rows_of_a_timed_run_and_its_dt(tmp_path):
    data = {"dim": 2, "dt": "courant", "t_end": 0.3, "output_interval": 0.1, "diagnostics_every": 2, **STANDARD}
    data["smoothing_length"] = 0.15
    cfg = parse_config({**data, "body": [{"n_particles": 60}]})
    start_run(cfg, tmp_path / "t", progress=False)
    rows = read_diagnostics(tmp_path / "t")
    steps = [r["step"] for r in rows]
    assert steps == sorted(set(steps)) and len(steps) > 5
    outputs = [read_snapshot(p).step for p in snapshot_paths(tmp_path / "t")]
    assert set(outputs) <= set(steps)
    assert all(s % 2 == 0 or s in outputs for s in steps)
    # every step's dt is in the row after it: between two consecutive
    # steps the time advances by the later row's dt
    for a, b in zip(rows, rows[1:], strict=False):
        if b["step"] == a["step"] + 1:
            assert b["time"] - a["time"] == pytest.approx(b["dt"], rel=1e-12)
    assert rows[-1]["time"] == 0.3


def test_restart_keeps_the_rows_of_one_run(tmp_path):
    cfg = make_config(steps=30, output_every=10, diagnostics_every=4, damping=0.7)
    start_run(cfg, tmp_path / "whole", progress=False)
    sim = Simulation(cfg)
    writer = RunWriter(tmp_path / "parts", cfg)
    sim.run(on_output=writer, on_diagnostics=writer.diagnose, should_stop=lambda: sim.step_number == 13)
    assert _steps(tmp_path / "parts") == [0, 4, 8, 10, 12, 13]
    # a row past the stop's snapshot, as a run that went on and died would
    # leave: dropped on restart
    with open(tmp_path / "parts" / "diagnostics.csv", "a") as f:
        f.write("14,0.56,0.04,1.0,1.0,1.0,3.0,0.0,0.0,0.0,0.0,0.0,0.0\r\n")
    restart_run(tmp_path / "parts", progress=False)
    whole = read_diagnostics(tmp_path / "whole")
    parts = read_diagnostics(tmp_path / "parts")
    # the stop's row stays (a real state of the run); the others are the whole run's, to the bit
    assert [r for r in parts if r["step"] != 13] == whole
    assert _steps(tmp_path / "whole") == [0, 4, 8, 10, 12, 16, 20, 24, 28, 30]


def test_a_blow_up_keeps_the_rows_before_it(tmp_path):
    # damping = 50 with dt = 0.1: eps dt = 5 > 2, the explicit damping term
    # is unstable and the velocities grow until the runaway check stops it
    cfg = make_config(steps=400, output_every=100, diagnostics_every=1, damping=50.0, dt=0.1)
    with pytest.raises(NumericalError):
        start_run(cfg, tmp_path / "b", progress=False)
    steps = _steps(tmp_path / "b")
    assert steps == list(range(len(steps)))
    assert steps[-1] > 1  # (rows past the step-0 snapshot: the good steps before the failure)
    kinetic = [r["kinetic"] for r in read_diagnostics(tmp_path / "b")]
    assert kinetic[-1] > 1e3 * max(kinetic[1], 1e-300)  # the growth the rows show


def test_a_row_cut_short_is_left_out(tmp_path):
    cfg = make_config(steps=10, output_every=5)
    start_run(cfg, tmp_path / "r", progress=False)
    path = tmp_path / "r" / "diagnostics.csv"
    whole = read_diagnostics(tmp_path / "r")
    text = path.read_text()
    path.write_text(text + "15,0.6,0.04,1.2")  # (a crash while the next row was written)
    assert read_diagnostics(tmp_path / "r") == whole
    path.write_text(text + "15,0.6,0.04\r\n")  # (a whole line, fields missing)
    assert read_diagnostics(tmp_path / "r") == whole


def test_in_memory_runs_take_the_rows_too():
    run = api.run({**make_config(steps=12, output_every=6).to_dict(), "diagnostics_every": 5})
    assert list(run.diagnostics["step"]) == [0, 5, 6, 10, 12]


@pytest.mark.parametrize(
    ("value", "words"),
    [(0, "diagnostics_every"), (-3, "diagnostics_every"), (1.5, "diagnostics_every")],
)
def test_bad_values_are_refused(value, words):
    with pytest.raises(ConfigError, match=words):
        make_config(diagnostics_every=value)


def test_too_many_rows_are_refused():
    with pytest.raises(ConfigError, match=r"'diagnostics_every' = 1: gives 2e\+07 rows"):
        make_config(steps=20_000_000, output_every=1000, diagnostics_every=1)


def test_the_cli_refuses_it_by_name(tmp_path):
    run_file = tmp_path / "s.toml"
    run_file.write_text("steps = 10\noutput_every = 5\ndiagnostics_every = 0\n[[body]]\nn_particles = 40\n")
    res = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", str(run_file), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    assert "diagnostics_every" in res.stderr and "0" in res.stderr
    assert not (tmp_path / "o").exists()


TWO = [
    {"n_particles": 40, "mass": 1.0, "radius": 0.3, "center": [-0.6, 0.0], "velocity": [1.0, 0.0]},
    {"n_particles": 30, "mass": 0.5, "radius": 0.25, "center": [0.6, 0.1], "velocity": [-1.0, 0.2]},
]


def test_each_bodys_row_is_the_sums_over_its_particles():
    sim = Simulation(make_config(body=TWO, **STANDARD))
    for _ in range(3):
        sim.step()
    rows = sim.body_diagnostics()
    p, whole = sim.p, sim.diagnostics()
    assert [r["body"] for r in rows] == [0, 1] and [r["n_particles"] for r in rows] == [40, 30]
    for r in rows:
        mine = p.body == r["body"]
        m = p.mass[mine]
        assert r["mass"] == pytest.approx(m.sum(), rel=1e-14)
        centre = (m[:, None] * p.pos[mine]).sum(0) / m.sum()
        bulk = (m[:, None] * p.vel[mine]).sum(0) / m.sum()
        assert [r["x"], r["y"], r["z"]] == pytest.approx(centre, rel=1e-12, abs=1e-15)
        assert [r["vx"], r["vy"], r["vz"]] == pytest.approx(bulk, rel=1e-12, abs=1e-15)
        assert r["kinetic"] == pytest.approx(0.5 * (m * (p.vel[mine] ** 2).sum(1)).sum(), rel=1e-12)
        assert r["thermal"] == pytest.approx((m * p.u[mine]).sum(), rel=1e-12)
    # the bodies add up to the whole: energies, and momentum sum_b M_b v_b
    assert sum(r["kinetic"] for r in rows) == pytest.approx(whole["kinetic"], rel=1e-13)
    assert sum(r["thermal"] for r in rows) == pytest.approx(whole["thermal"], rel=1e-13)
    assert sum(r["mass"] * r["vx"] for r in rows) == pytest.approx(whole["px"], abs=1e-14)


def test_bodies_csv_of_a_collision_its_restart_and_its_figure(tmp_path):
    from toystar.io.output import read_bodies
    from toystar.plotting.figures import body_tracks

    cfg = make_config(steps=30, output_every=10, diagnostics_every=4, body=TWO, **STANDARD)
    start_run(cfg, tmp_path / "whole", progress=False)
    rows = read_bodies(tmp_path / "whole")
    assert [r["step"] for r in rows[::2]] == _steps(tmp_path / "whole") and [r["body"] for r in rows[:4]] == [0, 1] * 2
    # the rows at a snapshot are that snapshot's bodies
    snap = read_snapshot(snapshot_paths(tmp_path / "whole")[1])
    at = {r["body"]: r for r in rows if r["step"] == snap.step}
    for b in (0, 1):
        mine = snap.body == b
        centre = (snap.mass[mine, None] * snap.pos[mine]).sum(0) / snap.mass[mine].sum()
        assert [at[b]["x"], at[b]["y"]] == pytest.approx(centre[:2], rel=1e-12)
    # a stopped run's restart gives the whole run's rows, to the bit (the stop's rows aside)
    sim = Simulation(cfg)
    writer = RunWriter(tmp_path / "parts", cfg)
    sim.run(on_output=writer, on_diagnostics=writer.diagnose, should_stop=lambda: sim.step_number == 13)
    restart_run(tmp_path / "parts", progress=False)
    assert [r for r in read_bodies(tmp_path / "parts") if r["step"] != 13] == rows
    # the figure's distances are those of the rows' centres
    pairs, speeds = body_tracks(tmp_path / "whole", tmp_path / "b.png")
    first = [r for r in rows if r["step"] == 0]
    gap = np.hypot(first[0]["x"] - first[1]["x"], first[0]["y"] - first[1]["y"])
    assert pairs[(0, 1)][0] == pytest.approx(gap, rel=1e-14) and (tmp_path / "b.png").stat().st_size > 5000
    assert speeds[1][0] == pytest.approx(np.hypot(first[1]["vx"], first[1]["vy"]), rel=1e-14)
    # one body: no bodies.csv, and none left by the run it replaces
    start_run(make_config(steps=10, output_every=5), tmp_path / "whole", overwrite=True, progress=False)
    assert not (tmp_path / "whole" / "bodies.csv").exists()
    assert body_tracks(tmp_path / "whole", tmp_path / "none.png") is None


def test_the_api_gives_the_bodies():
    run = api.run({**make_config(steps=8, output_every=4, body=TWO, **STANDARD).to_dict(), "diagnostics_every": 2})
    assert list(run.bodies["step"]) == [0, 0, 2, 2, 4, 4, 6, 6, 8, 8]
    assert list(run.bodies["body"][:2]) == [0, 1] and run.bodies["mass"][1] == pytest.approx(0.5)
    assert len(api.run(make_config(steps=4, output_every=2)).bodies["step"]) == 0


def test_a_sweeps_closest_approach_of_two_bodies(tmp_path):
    from toystar.sweep import _closest

    apart = [dict(TWO[0], velocity=[-1.0, 0.0]), dict(TWO[1], velocity=[1.0, 0.0])]
    for name, bodies in (("apart", apart), ("towards", TWO)):
        cfg = make_config(steps=20, output_every=10, diagnostics_every=2, body=bodies, damping=0.0, gravity=0.0)
        start_run(cfg, tmp_path / name, progress=False)
    first = read_snapshot(snapshot_paths(tmp_path / "apart")[0])
    centres = [(first.mass[first.body == b, None] * first.pos[first.body == b]).sum(0) for b in (0, 1)]
    gap = np.linalg.norm(centres[0] / 1.0 - centres[1] / 0.5)  # (the bodies' masses: 1 and 0.5)
    # moving apart, the closest is the start; moving together, nearer than it
    assert _closest(tmp_path / "apart")["closest_approach"] == pytest.approx(gap, rel=1e-12)
    assert _closest(tmp_path / "towards")["closest_approach"] < 0.9 * gap
    start_run(make_config(steps=10, output_every=5), tmp_path / "one", progress=False)
    assert _closest(tmp_path / "one") == {}
