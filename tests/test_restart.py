"""Crash safety and restart: stopped runs continue bit-identically; killed runs leave complete files."""

import re
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest

from conftest import make_config
from toystar.config import ConfigError, parse_config
from toystar.io.output import DIAGNOSTIC_COLUMNS, RunWriter, read_diagnostics, snapshot_paths
from toystar.io.snapshot import read_snapshot
from toystar.runner import restart_run, start_run
from toystar.simulation import Simulation

FIELDS = ("pos", "vel", "mass", "h", "rho", "pressure", "acc", "ids", "body")

LONG = """
dim = 2
kernel = "cubic"
smoothing_length = 0.012
dt = 0.005
steps = 400
output_every = 20
[[body]]
n_particles = 20000
"""


def assert_same(a, b):
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.step == b.step and a.time == b.time


@pytest.mark.parametrize(
    "physics",
    [
        {},
        {"eos": "adiabatic", "viscosity": "monaghan", "gravity": 0.0, "damping": 0.0},
        {"smoothing_length": "adaptive", "viscosity": "monaghan"},
        {
            "eos": "adiabatic",
            "viscosity": "monaghan",
            "viscosity_switch": "cullen_dehnen",
            "balsara": True,
            "conductivity": True,
            "smoothing_length": "adaptive",
        },
    ],
    ids=["report", "standard", "adaptive", "switch"],
)
def test_stop_and_restart_is_bit_identical(tmp_path, physics):
    over = {"damping": 0.7, **physics}
    cfg = make_config(steps=30, output_every=10, body=[{"n_particles": 120}], **over)
    whole, _ = start_run(cfg, tmp_path / "whole", progress=False)
    sim = Simulation(cfg)
    sim.run(on_output=RunWriter(tmp_path / "parts", cfg), should_stop=lambda: sim.step_number == 13)
    assert sim.step_number == 13
    assert read_snapshot(snapshot_paths(tmp_path / "parts")[-1]).step == 13
    restarted, result = restart_run(tmp_path / "parts", progress=False)
    assert result["completed"]
    a = read_snapshot(snapshot_paths(tmp_path / "whole")[-1])
    b = read_snapshot(snapshot_paths(tmp_path / "parts")[-1])
    assert_same(a, b)
    np.testing.assert_array_equal(a.u, b.u)
    expect = ["alpha", "divv", "du", "vsig"] if physics else []
    if "viscosity_switch" in physics:
        expect = sorted(expect + ["dalpha"])
    assert sorted(a.extra) == sorted(b.extra) == expect
    for name in a.extra:
        np.testing.assert_array_equal(a.extra[name], b.extra[name], err_msg=name)
    # the row written at the stop stays: it describes a real state of the run
    assert [r["step"] for r in read_diagnostics(tmp_path / "parts")] == [0, 10, 13, 20, 30]


def _start(run_file, out):
    return subprocess.Popen(
        [sys.executable, "-m", "toystar.cli", "run", str(run_file), "--out", str(out), "--quiet", "--no-figures"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_snapshots(out, count, proc, limit=120):
    t0 = time.time()
    while len(snapshot_paths(out)) < count:
        assert proc.poll() is None, proc.stderr.read()
        assert time.time() - t0 < limit
        time.sleep(0.02)


@pytest.fixture
def long_run_file(tmp_path):
    f = tmp_path / "long.toml"
    f.write_text(LONG)
    return f


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_then_restart_matches_an_uninterrupted_run(tmp_path, long_run_file, sig):
    out = tmp_path / "stopped"
    proc = _start(long_run_file, out)
    _wait_for_snapshots(out, 3, proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert f"toystar run --restart {out}" in err
    last = read_snapshot(snapshot_paths(out)[-1])
    assert 0 < last.step < 400
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", "--restart", str(out), "--quiet", "--no-figures"],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert f"{400 - last.step} steps in " in r.stdout and "now at step 400, t = " in r.stdout, r.stdout
    whole = tmp_path / "whole"
    proc = _start(long_run_file, whole)
    proc.communicate(timeout=300)
    assert proc.returncode == 0
    assert_same(read_snapshot(snapshot_paths(whole)[-1]), read_snapshot(snapshot_paths(out)[-1]))


def test_sigkill_leaves_only_complete_files(tmp_path, long_run_file):
    out = tmp_path / "killed"
    proc = _start(long_run_file, out)
    _wait_for_snapshots(out, 4, proc)
    time.sleep(0.05)
    proc.kill()
    proc.wait()
    snaps = snapshot_paths(out)
    steps = [read_snapshot(s).step for s in snaps]  # every file opens completely
    assert steps == [20 * i for i in range(len(snaps))]
    rows = read_diagnostics(out)
    assert all(len(r) == len(DIAGNOSTIC_COLUMNS) for r in rows) and rows[-1]["step"] <= steps[-1]
    sim, result = restart_run(out, progress=False)
    assert result["completed"] and sim.step_number == 400


def test_restart_refuses_folders_without_a_run(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", "--restart", str(tmp_path)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "no run.toml" in r.stderr


def test_restart_skips_a_damaged_last_snapshot_and_refuses_when_none_is_good(tmp_path):
    cfg = make_config(steps=20, output_every=5, body=[{"n_particles": 80}])
    start_run(cfg, tmp_path / "whole", progress=False)
    folder = tmp_path / "run"
    sim = Simulation(cfg)
    sim.run(on_output=RunWriter(folder, cfg), should_stop=lambda: sim.step_number == 12)
    snaps = snapshot_paths(folder)
    snaps[-1].write_bytes(snaps[-1].read_bytes()[:1500])  # the step-12 snapshot is truncated
    sim, result = restart_run(folder, progress=False)
    assert result["completed"]
    assert_same(read_snapshot(snapshot_paths(tmp_path / "whole")[-1]), read_snapshot(snapshot_paths(folder)[-1]))
    for s in snapshot_paths(folder):
        s.write_text("garbage")
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", "--restart", str(folder)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "no complete snapshot" in r.stderr and "Traceback" not in r.stderr


def test_courant_run_stopped_and_restarted_is_bit_identical(tmp_path):
    # time-bounded run: the step is chosen from the stored state (v_sig, a,
    # h), so the restarted run takes the same steps and lands on the same times
    physics = {"eos": "adiabatic", "viscosity": "monaghan", "gravity": 0.0, "damping": 0.0}
    base = {"dim": 2, "dt": "courant", "t_end": 0.5, "output_interval": 0.2, "smoothing_length": 0.15}
    cfg = parse_config({**base, **physics, "body": [{"n_particles": 150, "velocity": [0.5, 0.0]}]})
    start_run(cfg, tmp_path / "whole", progress=False)
    sim = Simulation(cfg)
    sim.run(on_output=RunWriter(tmp_path / "parts", cfg), should_stop=lambda: sim.step_number == 7)
    restart_run(tmp_path / "parts", progress=False)
    a = read_snapshot(snapshot_paths(tmp_path / "whole")[-1])
    b = read_snapshot(snapshot_paths(tmp_path / "parts")[-1])
    assert_same(a, b)
    assert a.time == 0.5
    times = [r["time"] for r in read_diagnostics(tmp_path / "whole")]
    assert times == [0.0, 0.2, 0.4, 0.5]
    steps = [r["dt"] for r in read_diagnostics(tmp_path / "parts")]
    assert all(dt > 0 for dt in steps[1:])


@pytest.mark.parametrize("timed", [False, True], ids=["steps", "t_end"])
def test_a_finished_run_extended_equals_one_run_to_the_later_end(tmp_path, timed):
    # restart_run(steps= or t_end=): the run goes on from its last snapshot to the new
    # end, with the same steps as a run to that end from the start (the old
    # end, a multiple of output_interval, is a step of that run too)
    physics = {"eos": "adiabatic", "viscosity": "monaghan", "gravity": 0.0, "damping": 0.0}
    body = {"body": [{"n_particles": 150, "velocity": [0.5, 0.0]}]}
    if timed:
        ends, key = (0.4, 0.6), "t_end"
        base = {"dim": 2, "dt": "courant", "output_interval": 0.2, "smoothing_length": 0.15, **physics, **body}
    else:
        ends, key = (10, 25), "steps"
        base = {"dim": 2, "dt": 0.02, "output_every": 5, **physics, **body}
    start_run(parse_config({**base, key: ends[1]}), tmp_path / "whole", progress=False)
    start_run(parse_config({**base, key: ends[0]}), tmp_path / "parts", progress=False)
    sim, result = restart_run(tmp_path / "parts", progress=False, **{key: ends[1]})
    assert result["completed"] and result["steps"] > 0
    assert_same(
        read_snapshot(snapshot_paths(tmp_path / "whole")[-1]), read_snapshot(snapshot_paths(tmp_path / "parts")[-1])
    )
    assert [p.name for p in snapshot_paths(tmp_path / "parts")] == [p.name for p in snapshot_paths(tmp_path / "whole")]
    assert getattr(parse_config(tomllib.loads((tmp_path / "parts" / "run.toml").read_text())), key) == ends[1]
    sim, result = restart_run(tmp_path / "parts", progress=False)  # (finished: no steps)
    assert result["completed"] and result["steps"] == 0
    # run.toml edited by hand to a later end (differs from the snapshot's in the end alone): goes on to it
    run_file = tmp_path / "parts" / "run.toml"
    later = {"t_end": 0.8, "steps": 30}[key]
    run_file.write_text(run_file.read_text().replace(f"{key} = {ends[1]}\n", f"{key} = {later}\n"))
    sim, result = restart_run(tmp_path / "parts", progress=False)
    last = read_snapshot(snapshot_paths(tmp_path / "parts")[-1])
    assert result["steps"] > 0 and (last.time == later if timed else last.step == later)


def test_restart_names_what_changed_and_refuses_an_end_already_past(tmp_path):
    cfg = make_config(steps=10, output_every=5, body=[{"n_particles": 80}])
    start_run(cfg, tmp_path / "run", progress=False)
    run_file = tmp_path / "run" / "run.toml"
    before = {p: p.read_bytes() for p in snapshot_paths(tmp_path / "run")}
    text = run_file.read_text()
    for end, words in (
        ({"steps": 6}, "steps = 6: the run is at step 10 already; give more steps"),
        # (below output_every = 5 too: the end is blamed, not output_every)
        ({"steps": 3}, "steps = 3: the run is at step 10 already; give more steps"),
        ({"t_end": 2.0}, "this run has a fixed dt; its end is steps"),
        ({"steps": 0}, "steps"),
    ):
        with pytest.raises(ConfigError, match=re.escape(words)):
            restart_run(tmp_path / "run", progress=False, **end)
    run_file.write_text(text.replace("damping = 1.0", "damping = 0.5"))
    with pytest.raises(ConfigError, match="in damping; restore it"):
        restart_run(tmp_path / "run", progress=False)
    assert {p: p.read_bytes() for p in snapshot_paths(tmp_path / "run")} == before
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", "--restart", str(tmp_path / "run"), "--t-end", "3", "-q"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 2 and "in damping" in r.stderr and "Traceback" not in r.stderr
