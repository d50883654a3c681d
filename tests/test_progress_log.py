"""The progress bar (steps per second, simulated time, time left) and run.log."""

import io
import re

from click.testing import CliRunner

from conftest import make_config
from toystar.cli import main
from toystar.config import parse_config
from toystar.runner import Progress
from toystar.simulation import Simulation


def _drive(cfg):
    sim = Simulation(cfg)
    with Progress(sim, "run", True, interval=0.0, file=io.StringIO()) as bar:
        sim.run(progress=bar.update)
        return bar.line()


def test_progress_bar_shows_rate_time_and_time_left():
    text = _drive(make_config(steps=20, output_every=5))
    assert re.search(r"20/20 steps", text) and "steps/s" in text and "t = 0.8" in text  # 20 steps of 0.04
    assert "<" in text  # elapsed<remaining


def test_progress_bar_of_a_time_bounded_run():
    cfg = parse_config(
        {
            "dim": 2,
            "dt": "courant",
            "t_end": 0.05,
            "output_interval": 0.05,
            "smoothing_length": 0.3,
            "body": [{"n_particles": 60}],
        }
    )
    text = _drive(cfg)
    assert re.search(r"t 0\.05/0\.05", text) and "steps/s" in text


def test_run_log_records_command_versions_threads_and_timings(tmp_path):
    run = tmp_path / "r.toml"
    run.write_text("dim = 2\nsteps = 10\noutput_every = 5\nsmoothing_length = 0.3\n[[body]]\nn_particles = 50\n")
    out = tmp_path / "out"
    res = CliRunner().invoke(main, ["run", str(run), "--out", str(out), "--no-figures", "--quiet"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(main, ["run", "--restart", str(out), "--quiet", "--no-figures"])
    assert res.exit_code == 0, res.output
    lines = (out / "run.log").read_text().splitlines()
    assert len(lines) == 4  # start and end of the run, start and end of the restart
    assert "toystar 0." in lines[0] and "numba" in lines[0] and re.search(r"\d+ threads", lines[0])
    assert "50 particles, 2D" in lines[0] and "from step 0" in lines[0]
    assert re.search(r"completed at step 10, t = 0\.4: 10 steps in [\d.]+ s \([\d.e+]+ steps/s", lines[1])
    assert "first force evaluation" in lines[1]
    assert lines[2].split(" ", 1)[1].startswith("restart:") and "from step 10" in lines[2]
    assert "0 steps" in lines[3]


def test_compiling_notice_speaks_only_when_set_up_is_slow():
    # a set-up past the threshold (numba compiling) is announced, with its
    # duration; one that loads from the cache (fast) prints nothing
    import io
    import time

    from toystar.runner import compiling_notice

    slow = io.StringIO()
    with compiling_notice(after=0.05, out=slow):
        time.sleep(0.3)
    lines = slow.getvalue().splitlines()
    assert len(lines) == 2 and "compiling" in lines[0] and "once" in lines[0]
    assert lines[1].startswith("toystar: compiled in ") and float(lines[1].split()[-2]) >= 0.3
    fast = io.StringIO()
    with compiling_notice(after=0.5, out=fast):
        pass
    time.sleep(0.6)  # the cancelled timer never fires
    assert fast.getvalue() == ""
    quiet = io.StringIO()
    with compiling_notice(enabled=False, after=0.01, out=quiet):
        time.sleep(0.1)
    assert quiet.getvalue() == ""
