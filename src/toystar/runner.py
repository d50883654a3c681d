"""Run a simulation into an output folder: fresh runs, restarts, signals.

This is the layer between the CLI and the physics: it owns the output
folder, the progress bar and signal handling, and passes the snapshot
writer to :meth:`toystar.simulation.Simulation.run`.
"""

import signal
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from .config import ConfigError, loads_config
from .io.output import RunWriter, read_diagnostics, snapshot_paths
from .io.snapshot import SnapshotError, particles_from_snapshot, read_snapshot
from .simulation import Simulation


class OutputError(RuntimeError):
    """The output folder cannot be used (exists, unwritable, ...)."""


def _is_run_folder(path: Path) -> bool:
    return (path / "run.toml").exists() or (path / "snapshots").exists()


def prepare_folder(out, overwrite=False):
    """Check that ``out`` may receive a new run; create it.

    A folder that holds another run's outputs is refused unless
    ``overwrite``; an unwritable place gives an :class:`OutputError`.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(f"{out}: exists and is not a folder")
    if out.exists() and _is_run_folder(out) and not overwrite:
        raise OutputError(f"{out}: holds another run's outputs; choose another folder or pass --overwrite")
    try:
        out.mkdir(parents=True, exist_ok=True)
        if overwrite:
            for old in snapshot_paths(out):
                old.unlink()
        probe = out / ".toystar-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as err:
        raise OutputError(f"{out}: cannot write there ({err.strerror})") from None
    return out


class StopFlag:
    """Set by SIGINT / SIGTERM: the run finishes its step, writes and stops."""

    def __init__(self):
        self.signal = None

    def __call__(self):
        return self.signal is not None


@contextmanager
def catch_signals(flag):
    def handler(signum, frame):
        flag.signal = signum

    old = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            old[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread
            pass
    try:
        yield flag
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)


def _progress_bar(sim, desc, enabled):
    """A bar over steps, or over simulated time for a time-bounded run."""
    from tqdm import tqdm

    disable = None if enabled else True
    if sim.cfg.timed:
        fmt = "{l_bar}{bar}| t = {n:.4g}/{total:.4g} [{elapsed}<{remaining}, {rate_fmt}]"
        return tqdm(
            total=sim.cfg.t_end, initial=sim.time, desc=desc, unit="t", disable=disable, leave=False, bar_format=fmt
        )
    return tqdm(total=sim.cfg.steps, initial=sim.step_number, desc=desc, unit="step", disable=disable, leave=False)


def execute(sim, writer, desc="run", progress=True):
    """Run ``sim`` with ``writer``, a progress bar and signal handling.

    Returns a dict with ``completed`` (bool), ``wall_seconds`` and
    ``signal`` (the signal number that stopped the run, or None).
    """
    flag = StopFlag()
    t0 = time.perf_counter()
    with catch_signals(flag), _progress_bar(sim, desc, progress) as bar:
        completed = sim.run(on_output=writer, progress=bar.update, should_stop=flag)
    return {"completed": completed, "wall_seconds": time.perf_counter() - t0, "signal": flag.signal}


def start_run(cfg, out, overwrite=False, progress=True, desc="run"):
    """A fresh run of ``cfg`` into ``out``; returns (sim, result of :func:`execute`)."""
    out = prepare_folder(out, overwrite)
    sim = Simulation(cfg)
    writer = RunWriter(out, cfg)
    return sim, execute(sim, writer, desc, progress)


def last_snapshot(folder):
    """The last snapshot of ``folder`` that reads completely (damaged ones are skipped)."""
    errors = []
    for path in reversed(snapshot_paths(folder)):
        try:
            return read_snapshot(path)
        except SnapshotError as err:
            errors.append(str(err))
    detail = f" ({errors[0]})" if errors else ""
    raise SnapshotError(f"{folder}: no complete snapshot to restart from{detail}")


def restart_run(folder, progress=True):
    """Continue the run stored in ``folder`` from its last complete snapshot."""
    folder = Path(folder)
    run_file = folder / "run.toml"
    if not run_file.exists():
        raise OutputError(f"{folder}: not a toystar run folder (no run.toml)")
    # (read_files=False: the run goes on from a snapshot, not from initial_conditions)
    cfg = loads_config(run_file.read_text(), str(run_file), read_files=False)
    snap = last_snapshot(folder)
    stored = loads_config(snap.config_toml, f"{snap.path} /Toystar RunConfig", read_files=False)
    if stored.model_dump() != cfg.model_dump():
        raise ConfigError(f"{run_file}: differs from the run file stored in {snap.path}; restore it to restart")
    if snap.acc is None:
        raise SnapshotError(f"{snap.path}: has no Accelerations; cannot restart from it")
    p = particles_from_snapshot(snap)
    sim = Simulation(cfg, particles=p, time=snap.time, step=snap.step, resume=True)
    rows = [r for r in read_diagnostics(folder) if r["step"] <= snap.step]
    writer = RunWriter(folder, cfg, rows=rows)
    return sim, execute(sim, writer, "restart", progress)


def report_stop(result, folder, out=sys.stderr):
    if not result["completed"]:
        name = signal.Signals(result["signal"]).name if result["signal"] else "a stop request"
        print(
            f"toystar: stopped by {name}; the last snapshot is complete. Continue with: toystar run --restart {folder}",
            file=out,
        )
