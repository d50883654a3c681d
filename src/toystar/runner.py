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

from .config import ConfigError, loads_config, parse_config, set_key
from .io.output import RunWriter, last_snapshot, read_bodies, read_diagnostics, snapshot_paths
from .io.snapshot import SnapshotError, particles_from_snapshot
from .simulation import NumericalError, Simulation, check_memory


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


class Progress:
    """The progress bar of a run (tqdm): steps, or simulated time for a
    time-bounded run, with the steps per second, the simulated time and the
    time left. ``update(x)`` is told of each step (x = 1, or the step's dt);
    the postfix is refreshed at most every ``interval`` seconds."""

    def __init__(self, sim, desc, enabled, interval=0.25, file=None):
        from tqdm import tqdm

        self.sim = sim
        self.interval = interval
        self.steps = 0
        self.t0 = time.perf_counter()
        self.shown = self.t0
        disable = (None if file is None else False) if enabled else True
        kw = {"file": file} if file is not None else {}
        if sim.cfg.timed:
            fmt = "{l_bar}{bar}| t {n:.4g}/{total:.4g} [{elapsed}<{remaining}{postfix}]"
            self.bar = tqdm(
                total=sim.cfg.t_end, initial=sim.time, desc=desc, disable=disable, leave=False, bar_format=fmt, **kw
            )
        else:
            fmt = "{l_bar}{bar}| {n_fmt}/{total_fmt} steps [{elapsed}<{remaining}{postfix}]"
            self.bar = tqdm(
                total=sim.cfg.steps,
                initial=sim.step_number,
                desc=desc,
                disable=disable,
                leave=False,
                bar_format=fmt,
                **kw,
            )

    def update(self, x):
        self.steps += 1
        self.bar.update(x)
        now = time.perf_counter()
        if now - self.shown >= self.interval:
            self.shown = now
            rate = self.steps / max(now - self.t0, 1e-9)
            self.bar.set_postfix_str(f"{rate:.3g} steps/s, t = {self.sim.time:.4g}", refresh=False)

    def line(self):
        """The bar as it reads now."""
        return self.bar.format_meter(**self.bar.format_dict)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.bar.close()


def _versions():
    import platform

    import numba
    import numpy

    from . import __version__

    py = platform.python_version()
    return f"toystar {__version__}, python {py}, numpy {numpy.__version__}, numba {numba.__version__}"


def log_line(folder, text):
    """Append a time-stamped line to ``folder/run.log`` (what ran, with which
    versions and threads, and how long it took); a log that cannot be
    written does not stop the run."""
    import datetime

    if folder is None:
        return
    stamp = datetime.datetime.now().isoformat(timespec="seconds")
    try:
        with open(Path(folder) / "run.log", "a") as f:
            f.write(f"{stamp} {text}\n")
    except OSError:
        pass


def execute(sim, writer, desc="run", progress=True, folder=None):
    """Run ``sim`` with ``writer``, a progress bar and signal handling;
    ``folder`` gets the run.log lines (start: command, versions, threads,
    particles; end: steps, wall time, steps per second, or the NumericalError
    that stopped the run).

    Returns a dict with ``completed`` (bool), ``wall_seconds``, ``steps``
    (taken in this call) and ``signal`` (the signal number that stopped the
    run, or None).
    """
    import numba

    flag = StopFlag()
    step0 = sim.step_number
    command = " ".join(sys.argv) if sys.argv and sys.argv[0] else "(python)"
    log_line(
        folder,
        f"{desc}: {command} | {_versions()} | {numba.get_num_threads()} threads | {sim.p.n} particles, "
        f"{sim.dim}D, scheme {sim.scheme_name}, kernel {sim.kernel.name} | from step {step0}, t = {sim.time:.6g}",
    )
    if sim.cfg.threads > sim.threads:  # (set_threads keeps to the cores numba sees)
        note = f"threads = {sim.cfg.threads} asked for; running on {sim.threads}, the most numba has here"
        print(f"toystar: {note}", file=sys.stderr, flush=True)
        log_line(folder, f"{desc}: {note}")
    terms = sim.unstable_step()
    if terms:
        note = (
            f"dt = {sim.cfg.dt:g} is above the stability limit of {terms} at t = {sim.time:g}: expect the energy "
            'to grow, or the run to blow up; use a smaller dt or dt = "courant"'
        )
        print(f"toystar: note: {note}", file=sys.stderr, flush=True)
        log_line(folder, f"{desc}: {note}")
    t0 = time.perf_counter()
    try:
        with catch_signals(flag), Progress(sim, desc, progress) as bar:
            rows = getattr(writer, "diagnose", None)  # (rows between snapshots: diagnostics_every)
            completed = sim.run(on_output=writer, progress=bar.update, should_stop=flag, on_diagnostics=rows)
    except NumericalError as err:  # (the folder's record says how the run ended)
        if hasattr(writer, "flush"):  # (the rows of the good steps since the last snapshot: how it went wrong)
            writer.flush()
        log_line(folder, f"{desc}: failed after {time.perf_counter() - t0:.3f} s: {err}")
        raise
    wall = time.perf_counter() - t0
    steps = sim.step_number - step0
    state = "completed" if completed else f"stopped by signal {flag.signal}"
    log_line(
        folder,
        f"{desc}: {state} at step {sim.step_number}, t = {sim.time:.6g}: {steps} steps in {wall:.3f} s "
        f"({steps / max(wall, 1e-9):.4g} steps/s, {1e3 * wall / max(steps, 1):.4g} ms/step, "
        f"first force evaluation {sim.setup_seconds:.3f} s)",
    )
    return {"completed": completed, "wall_seconds": wall, "steps": steps, "signal": flag.signal}


#: seconds of set-up after which :func:`compiling_notice` speaks
COMPILE_NOTICE_AFTER = 1.5


@contextmanager
def compiling_notice(enabled=True, after=None, out=None):
    """Say that numba is compiling when the block (a simulation's set-up)
    takes longer than ``after`` seconds (:data:`COMPILE_NOTICE_AFTER`), and
    how long it took. A set-up that loads the loops from numba's cache takes
    well under a second and stays silent. (A timer thread prints: LLVM
    compiles with the interpreter lock released.)"""
    import threading

    out = sys.stderr if out is None else out
    t0 = time.perf_counter()
    spoke = threading.Event()

    def speak():
        spoke.set()
        print(
            "toystar: compiling the SPH loops for this scheme, kernel and dimension (numba); this happens once, "
            "later runs load them from the cache ...",
            file=out,
            flush=True,
        )

    timer = threading.Timer(COMPILE_NOTICE_AFTER if after is None else after, speak)
    if enabled:
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        timer.cancel()
        if spoke.is_set():
            print(f"toystar: compiled in {time.perf_counter() - t0:.1f} s", file=out, flush=True)


def start_run(cfg, out, overwrite=False, progress=True, desc="run"):
    """A fresh run of ``cfg`` into ``out``; returns (sim, result of :func:`execute`)."""
    check_memory(cfg)  # (before the folder: --overwrite would have removed its snapshots)
    out = prepare_folder(out, overwrite)
    with compiling_notice(progress):
        sim = Simulation(cfg)
    writer = RunWriter(out, cfg)
    return sim, execute(sim, writer, desc, progress, folder=out)


#: the keys in which a restart's run.toml may differ from the configuration
#: stored in its snapshot, and which :func:`restart_run` may change: where
#: the run ends (``steps`` with a fixed dt, ``t_end`` with dt = "courant")
END_KEYS = ("steps", "t_end")


def _check_end(key, value, snap):
    """A restart's end (``steps`` or ``t_end``) must not lie before the snapshot it goes on from."""
    if key == "t_end" and isinstance(value, int | float) and value < snap.time:
        raise ConfigError(f"t_end = {value!r}: the run is at t = {snap.time:.6g} already; give a later t_end")
    if key == "steps" and isinstance(value, int) and value < snap.step:
        raise ConfigError(f"steps = {value}: the run is at step {snap.step} already; give more steps")


def restart_run(folder, progress=True, steps=None, t_end=None):
    """Continue the run stored in ``folder`` from its last complete snapshot.

    ``steps`` (fixed dt) or ``t_end`` (dt = "courant"): a new end for the
    run, past the snapshot's step or time: a finished run goes on to it
    (run.toml is rewritten with it). run.toml may
    also differ from the configuration stored in the snapshot in those keys
    (:data:`END_KEYS`) alone, edited by hand; any other change is refused.
    The run then takes the same steps as one run to the new end from the
    start, provided the old end lies on a step of that run (a multiple of
    ``output_interval`` with dt = "courant"; any step with a fixed dt)."""
    folder = Path(folder)
    run_file = folder / "run.toml"
    if not run_file.exists():
        raise OutputError(f"{folder}: not a toystar run folder (no run.toml)")
    # (read_files=False: the run goes on from a snapshot, not from initial_conditions)
    cfg = loads_config(run_file.read_text(), str(run_file), read_files=False)
    snap = last_snapshot(folder)
    stored = loads_config(snap.config_toml, f"{snap.path} /Toystar RunConfig", read_files=False)
    theirs, ours = stored.model_dump(), cfg.model_dump()
    changed = [key for key in ours if ours[key] != theirs.get(key)]
    if [key for key in changed if key not in END_KEYS]:
        raise ConfigError(
            f"{run_file}: differs from the run file stored in {snap.path} in {', '.join(changed)}; restore it to "
            f"restart (only {' or '.join(END_KEYS)} may change, to move the run's end)"
        )
    end = {k: v for k, v in (("steps", steps), ("t_end", t_end)) if v is not None}
    if end:
        key = "t_end" if cfg.timed else "steps"
        given = ", ".join(f"{k} = {v!r}" for k, v in end.items())
        if set(end) != {key}:
            kind = 'dt = "courant"' if cfg.timed else "a fixed dt"
            raise ConfigError(f"{given}: this run has {kind}; its end is {key}")
        _check_end(key, end[key], snap)  # (before the run file's own checks, which would blame output_every)
        data = cfg.to_dict()
        set_key(data, key, end[key])
        cfg = parse_config(data, f"{run_file} with {given}", base=cfg._base, read_files=False)
    _check_end("t_end" if cfg.timed else "steps", cfg.t_end if cfg.timed else cfg.steps, snap)
    if snap.acc is None:
        raise SnapshotError(f"{snap.path}: has no Accelerations; cannot restart from it")
    p = particles_from_snapshot(snap)
    with compiling_notice(progress):
        sim = Simulation(cfg, particles=p, time=snap.time, step=snap.step, resume=True)
    rows = [r for r in read_diagnostics(folder) if r["step"] <= snap.step]
    body_rows = [r for r in read_bodies(folder) if r["step"] <= snap.step] if (folder / "bodies.csv").exists() else None
    writer = RunWriter(folder, cfg, rows=rows, body_rows=body_rows)
    return sim, execute(sim, writer, "restart", progress, folder=folder)


def report_stop(result, folder, out=sys.stderr):
    if not result["completed"]:
        name = signal.Signals(result["signal"]).name if result["signal"] else "a stop request"
        print(
            f"toystar: stopped by {name}; the last snapshot is complete. Continue with: toystar run --restart {folder}",
            file=out,
        )
