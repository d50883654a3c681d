"""Sweeps on dask.distributed: validation, a LocalCluster sweep, a real
scheduler with a worker SIGKILLed mid-sweep, and reruns."""

import csv
import os
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import h5py
import numpy as np
import pytest

import toystar
from toystar.config import ConfigError, dumps_config, load_config
from toystar.io.output import snapshot_paths
from toystar.sweep import SweepError, load_sweep, run_sweep, sweep_of

# one worker under pytest-xdist for the module's shared fixture (Makefile: --dist loadgroup),
# the group of test_api.py, whose module runs first: its README calls compile the loops
# the sweeps' runs use (adaptive h, 2D cubic), so that on a cold numba cache the sweep's
# dask workers load them instead of compiling them at once, beside the other worker's
# compile of the same (benchmarks/RESULTS.md, session 26)
pytestmark = pytest.mark.xdist_group("api-sweep")

BASE = """
dim = 2
smoothing_length = "adaptive"
viscosity = "monaghan"
eos = "adiabatic"
dt = 0.004
steps = {steps}
output_every = 20
damping = 0.5
gravity = "equilibrium"
[[body]]
n_particles = {n}
lattice = "hexagonal"
"""

SWEEP = """
base = "base.toml"
combine = "product"
[[axis]]
key = "n"
values = [1.0, 1.5]
[[axis]]
key = "body[0].mass"
values = [1.0, 2.0]
"""


AXES = {"n": [1.0, 1.5], "body[0].mass": [1.0, 2.0]}  # SWEEP's, for the Python API


def write(folder, steps=400, n=600, sweep=SWEEP):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE.format(steps=steps, n=n))
    (folder / "sweep.toml").write_text(sweep)
    return folder / "sweep.toml"


def table(out):
    with open(out / "sweep.csv") as f:
        return list(csv.DictReader(f))


def final_arrays(folder):
    with h5py.File(snapshot_paths(folder)[-1]) as f:
        return {k: f["PartType0"][k][...] for k in ("CodeCoordinates", "Velocities", "Densities", "InternalEnergies")}


def same_run(a, b):
    fa, fb = final_arrays(a), final_arrays(b)
    return all(np.array_equal(fa[k], fb[k]) for k in fa)


@pytest.mark.parametrize(
    "text,words",
    [
        ('base = "missing.toml"\n[[axis]]\nkey = "n"\nvalues = [1.0]\n', "no such run file"),
        ('base = "base.toml"\ncolour = 1\n[[axis]]\nkey = "n"\nvalues = [1.0]\n', "unknown key 'colour'"),
        ('base = "base.toml"\ncombine = "outer"\n[[axis]]\nkey = "n"\nvalues = [1.0]\n', 'allowed: "product"'),
        ('base = "base.toml"\n', "at least one [[axis]]"),
        ('base = "base.toml"\n[[axis]]\nkey = "n"\nvalues = []\n', "non-empty list"),
        (
            'base = "base.toml"\ncombine = "zip"\n[[axis]]\nkey = "n"\nvalues = [1.0, 2.0]\n'
            '[[axis]]\nkey = "k"\nvalues = [0.1]\n',
            "equal length (n: 2, k: 1)",
        ),
        (
            'base = "base.toml"\n[[axis]]\nkey = "n"\nvalues = [1.0, -3.0]\n',
            "run 1 (n = -3.0) is invalid: base.toml with n = -3.0: key 'n' = -3.0",
        ),
        ('base = "base.toml"\n[[axis]]\nkey = "body[2].mass"\nvalues = [1.0]\n', "there is no body 2"),
        ('base = "base.toml"\n[[axis]]\nkey = "colour"\nvalues = [1]\n', "unknown key 'colour'"),
        (
            'base = "base.toml"\n[[axis]]\nkey = "n"\nvalues = [1.0, 1.5, 1]\n[[axis]]\nkey = "k"\nvalues = [0.1]\n',
            "run 2 (n = 1, k = 0.1) repeats run 0: an axis gives a value twice",
        ),
    ],
)
def test_invalid_sweep_files_are_refused_before_anything_runs(tmp_path, text, words):
    path = write(tmp_path, sweep=text)
    with pytest.raises(SweepError) as err:
        load_sweep(path)
    assert words in str(err.value)
    res = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "sweep", str(path), "--out", str(tmp_path / "out")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 2 and words in res.stderr
    assert not (tmp_path / "out").exists()


def test_the_api_plans_the_sweep_files_runs_from_a_config_or_a_run_file(tmp_path):
    path = write(tmp_path)
    base = tmp_path / "base.toml"
    data = tomllib.loads(base.read_text())
    plans = [load_sweep(path), sweep_of(load_config(base), AXES), sweep_of(base, AXES), sweep_of(data, AXES)]
    runs = [[(name, values, dumps_config(cfg)) for name, values, cfg in plan.runs] for plan in plans]
    assert len(runs[0]) == 4 and runs[1] == runs[0] and runs[2] == runs[0] and runs[3] == runs[0]
    assert data == tomllib.loads(base.read_text())  # (the caller's dict is left as it was)
    with pytest.raises(ConfigError, match="the base dict: key 'n'"):
        sweep_of({**data, "n": -1.0}, AXES)
    with pytest.raises(SweepError, match="base = 42: must be a RunConfig, a dict of run-file keys or a run file"):
        sweep_of(42, AXES)
    with pytest.raises(SweepError, match="without axes it is a sweep file's path"):
        toystar.parameter_sweep(data, tmp_path / "never")
    assert not (tmp_path / "never").exists()
    # the keys as given are varied, so that derived defaults follow: gamma = 1 + 1/n
    assert [cfg.gamma for _, _, cfg in plans[1].runs] == [2.0, 2.0, 1.0 + 1.0 / 1.5, 1.0 + 1.0 / 1.5]
    zipped = sweep_of(base, AXES, combine="zip")
    assert [values for _, values, _ in zipped.runs] == [
        {"n": 1.0, "body[0].mass": 1.0},
        {"n": 1.5, "body[0].mass": 2.0},
    ]
    for axes, combine, words in [
        ({"n": [1.0, -3.0]}, "product", "run 1 (n = -3.0) is invalid: the base RunConfig with n = -3.0: key 'n'"),
        ([("n", [1.0])], "product", "must be a dict"),
        ({"n": []}, "product", "axis 'n' = []: values must be a non-empty list"),
        ({"n": [1.0]}, "outer", 'allowed: "product", "zip"'),
        ({"n": [1.0, 2.0], "k": [0.1]}, "zip", "equal length (n: 2, k: 1)"),
        ({"body[0].velocity": [[1, 0], [1.0, 0.0]]}, "product", "run 1 (body[0].velocity = [1.0, 0.0]) repeats run 0"),
        ({"n": [1.0, 1.0], "k": [0.1, 0.1]}, "zip", "run 1 (n = 1.0, k = 0.1) repeats run 0"),
    ]:
        with pytest.raises(SweepError) as err:
            toystar.parameter_sweep(load_config(base), tmp_path / "out", axes=axes, combine=combine)
        assert words in str(err.value)
    # zip pairs: one axis may repeat a value where another differs
    assert len(sweep_of(base, {"n": [1.0, 1.0], "k": [0.1, 0.2]}, combine="zip").runs) == 2
    with pytest.raises(SweepError, match="workers = 0: must be at least 1"):
        toystar.parameter_sweep(path, tmp_path / "out", workers=0)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "args,words",
    [
        (["--axis", "n=1.5"], "axis 'n' = 1.5: values must be a non-empty list"),
        (["--axis", "n"], "--axis 'n': expected KEY=VALUE, e.g. n=[1.0, 1.5]"),
        (["--axis", "n=[1.0, -3.0]"], "run 1 (n = -3.0) is invalid: base.toml with n = -3.0: key 'n'"),
        (["--axis", "n=[1.0]", "--axis", "k=[0.1, 0.2]", "--zip"], "equal length (n: 1, k: 2)"),
        (["--zip"], "--zip pairs the values of --axis options"),
        (["--axis", "n=[1.0]", "--axis", "n=[1.5]"], "--axis n=... is given 2 times: give each key once"),
    ],
)
def test_axes_on_the_command_line_are_validated_before_anything_runs(tmp_path, args, words):
    from click.testing import CliRunner

    from toystar.cli import main

    path = write(tmp_path)
    base = path if "--axis" not in args else tmp_path / "base.toml"
    res = CliRunner().invoke(main, ["sweep", str(base), *args, "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and words in res.output
    assert not (tmp_path / "out").exists()


def test_a_local_cluster_starts_at_most_one_worker_a_core_and_a_run():
    from toystar.sweep import _client

    said = []
    client, cluster = _client(1000, tasks=1, echo=said.append)
    try:
        assert len(client.scheduler_info()["workers"]) == 1
    finally:
        client.close()
        cluster.close()
    assert said == [
        f"toystar: workers = 1000 asked for; starting 1, at most one a core ({os.cpu_count()} here) and one a run (1)"
    ]


def test_a_run_that_blows_up_is_a_failed_row_not_a_retried_task(tmp_path, monkeypatch):
    # a NumericalError is the run's own, the same at every try: the task
    # returns it as the run's row, with the diagnostics up to there (raised,
    # dask retried it three times and logged each try as a crash)
    from toystar import _numba
    from toystar.sweep import prepare, run_task

    monkeypatch.setattr(_numba, "MAX_THREADS", _numba.MAX_THREADS)  # (a task sets it: put back afterwards)
    folder = tmp_path / "blow"
    folder.mkdir()
    (folder / "base.toml").write_text(
        'dim = 2\nkernel = "cubic"\nsmoothing_length = 0.1\n[[body]]\nn_particles = 200\n'
    )
    (folder / "sweep.toml").write_text('base = "base.toml"\n[[axis]]\nkey = "dt"\nvalues = [3.0]\n')
    (run,) = prepare(load_sweep(folder / "sweep.toml"), tmp_path / "out")
    row = run_task(str(run), 1)
    assert row["status"].startswith("failed: NumericalError: particles beyond"), row["status"]
    assert "stability limit" in row["status"] and row["time"] == 0.0  # (the diagnostics of step 0)
    last = (run / "run.log").read_text().splitlines()[-1]  # (the folder's record of how it ended)
    assert "failed after" in last and "particles beyond" in last


def test_run_names_carry_the_axis_values(tmp_path):
    sweep = load_sweep(write(tmp_path))
    names = [name for name, _, _ in sweep.runs]
    assert names == ["000_n=1_body0.mass=1", "001_n=1_body0.mass=2", "002_n=1.5_body0.mass=1", "003_n=1.5_body0.mass=2"]
    assert sweep.runs[3][2].n == 1.5 and sweep.runs[3][2].body[0].mass == 2.0


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    path = write(folder)
    rows, seconds = run_sweep(path, folder / "out", workers=2, progress=False, echo=lambda *a: None)
    return folder, path, rows


def test_local_cluster_sweep_of_four_runs(local_sweep):
    folder, path, rows = local_sweep
    out = folder / "out"
    rows = table(out)
    assert [r["status"] for r in rows] == ["done"] * 4
    assert [r["n"] for r in rows] == ["1.0", "1.0", "1.5", "1.5"]
    assert all(float(r["time"]) == pytest.approx(1.6) for r in rows)
    assert all(float(r["l1_density_error"]) < 0.2 for r in rows)  # single star with gravity: the L1 column
    assert all(float(r["energy_change"]) < 0 for r in rows)  # the damping removes energy
    assert (out / "sweep.png").stat().st_size > 10_000
    # each run is an ordinary run folder: the same run done alone gives the same final snapshot
    name = rows[3]["name"]
    alone = folder / "alone"
    res = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", str(out / "runs" / name / "run.toml"), "--out", str(alone),
         "--quiet", "--no-figures"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert same_run(out / "runs" / name, alone)


def test_sweep_page_links_every_run_and_loads_in_a_browser(local_sweep, tmp_path):
    folder, _, _ = local_sweep
    out = folder / "out"
    text = (out / "index.html").read_text()
    names = [r["name"] for r in table(out)]
    for name in names:  # the table's row and the link to the run's own page
        assert f'<td class="text">{name}</td>' in text and f'href="runs/{name}/index.html"' in text
        assert (out / "runs" / name / "index.html").exists()
    assert text.count('<tr class="pass">') == 4 and "4 runs: 4 done" in text
    from browser import open_page

    images, _, failed = open_page(out / "index.html", tmp_path / "sweep_page.png")
    assert failed == [] and images == {"sweep.png": True}


def test_rerun_skips_finished_runs_and_continues_unfinished_ones(local_sweep, tmp_path):
    folder, path, _ = local_sweep
    out = folder / "out"
    # cut one run back to a middle snapshot, as if its worker had died there
    victim = out / "runs" / table(out)[1]["name"]
    reference = final_arrays(victim)
    for p in snapshot_paths(victim)[3:]:
        p.unlink()
    # (rerun through the Python API, from the base run and the axes: the same
    # four runs, or their folders would be refused as another configuration's)
    rows = toystar.parameter_sweep(load_config(folder / "base.toml"), out, axes=AXES, workers=2)
    statuses = [r["status"] for r in table(out)]
    assert statuses.count("done (earlier)") == 3 and statuses[1] == "done (continued)"
    assert [r["status"] for r in rows] == statuses and [r["name"] for r in rows] == [r["name"] for r in table(out)]
    # and through the CLI, the axes as --axis options on the base run file: the same runs, all finished
    axes = ["--axis", "n=[1.0, 1.5]", "--axis", "body[0].mass=[1.0, 2.0]"]
    res = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "sweep", str(folder / "base.toml"), *axes, "--out", str(out),
         "--workers", "2", "--quiet"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert [r["status"] for r in table(out)] == ["done (earlier)"] * 4
    after = final_arrays(victim)
    assert all(np.array_equal(after[k], reference[k]) for k in reference)


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask(*args):
    exe = Path(sys.executable).with_name("dask")
    return subprocess.Popen(
        [str(exe), *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ)
    )


def test_sigkill_a_worker_mid_sweep_on_a_real_scheduler(local_sweep, tmp_path):
    """dask scheduler and two dask worker processes on 127.0.0.1; the sweep
    submitted by address; one worker SIGKILLed while its run is part-way.
    The sweep completes and every run equals the undisturbed LocalCluster
    sweep's, bit for bit."""
    folder, path, _ = local_sweep
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard")]
    try:
        time.sleep(2.0)
        workers = [
            _dask("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-nanny", "--no-dashboard",
                  "--host", "127.0.0.1")
            for _ in range(2)
        ]  # fmt: skip
        procs += workers
        out = tmp_path / "out"
        sweep = subprocess.Popen(
            [sys.executable, "-m", "toystar.cli", "sweep", str(path), "--out", str(out), "--scheduler", address, "-q"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        from distributed import Client

        watcher = Client(address, timeout="30s")
        killed = None
        deadline = time.time() + 240
        while time.time() < deadline and sweep.poll() is None and killed is None:
            runs = sorted((out / "runs").glob("*")) if (out / "runs").exists() else []
            partial = [r.name for r in runs if 2 < len(snapshot_paths(r)) < 18]
            if partial:
                for worker, keys in watcher.processing().items():
                    if f"toystar-run-{partial[0]}" in keys:  # the worker running that run
                        pid = watcher.run(os.getpid, workers=[worker])[worker]
                        os.kill(pid, signal.SIGKILL)
                        killed = partial[0]
                        break
            time.sleep(0.05)
        watcher.close()
        assert killed, "no run was seen part-way"
        stdout, stderr = sweep.communicate(timeout=300)
        assert sweep.returncode == 0, stderr
    finally:
        for p in procs:
            p.kill()
            p.wait()
    rows = table(out)
    assert all(r["status"].startswith("done") for r in rows)
    status = {r["name"]: r["status"] for r in rows}
    assert status[killed] == "done (continued)", rows  # the killed run went on from its snapshot
    for r in rows:
        assert same_run(out / "runs" / r["name"], folder / "out" / "runs" / r["name"])


def test_ctrl_c_stops_a_sweep_cleanly(tmp_path):
    """SIGINT to toystar sweep: exit 130 with a message, no worker left
    running, and the same command afterwards finishes the sweep."""
    path = write(tmp_path, steps=1000)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "toystar.cli", "sweep", str(path), "--out", str(out), "--workers", "2", "-q"]
    # SIGINT back to its default in the child: a test run started in the
    # background by a shell inherits SIGINT ignored, and Python then leaves
    # it ignored (the sweep ran to the end and exited 0)
    proc = subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.time() + 120
    while time.time() < deadline and not any(
        len(snapshot_paths(r)) > 2 for r in (out / "runs").glob("*") if (out / "runs").exists()
    ):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert "rerunning the sweep continues" in stdout + stderr
    time.sleep(1.0)
    ps = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(out) not in ps  # no run of this sweep is still going
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert all(r["status"].startswith("done") for r in table(out))
