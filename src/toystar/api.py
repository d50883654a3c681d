"""The Python API: the CLI's verbs as functions, and runs and snapshots as objects.

::

    import toystar
    cfg = toystar.load_config("star.toml")           # or toystar.RunConfig(...)
    cfg = cfg.model_copy(update={"steps": 100})      # validated like a run file
    run = toystar.run(cfg, out="runs/star")          # out=None: in memory only; or a dict of keys
    snap = toystar.load("runs/star/snapshots/snap_0010.h5")
    snap.time, snap.dim, snap.config                 # the run configuration
    snap.pos, snap.vel, snap.mass, snap.rho, snap.pressure, snap.h, snap.ids, snap.body
    toystar.load_run("runs/star").diagnostics["total"]
    rows = toystar.parameter_sweep(cfg, "sweeps/n", axes={"n": [1.0, 1.5]})  # or a sweep file

Arrays are in the stored (cell-sorted) order of the snapshot; ``ids`` maps
them to particles. ``pos``, ``vel`` and ``acc`` are (N, dim) in the run's own
coordinates (the snapshot's storage shift undone).
"""

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .config import RunConfig, load_config, loads_config, parse_config
from .io.output import BODY_COLUMNS, DIAGNOSTIC_COLUMNS, INT_COLUMNS, read_bodies, read_diagnostics, snapshot_paths
from .io.snapshot import Snapshot as _RawSnapshot
from .io.snapshot import read_snapshot


class Snapshot:
    """One snapshot: the particles at one time, and the run configuration.

    Attributes: ``time``, ``step``, ``dim``, ``n``, ``path`` (None in memory),
    ``config`` (a :class:`~toystar.config.RunConfig`), ``pos``, ``vel``,
    ``acc`` (N, dim), ``mass``, ``rho``, ``pressure``, ``h``, ``u``, ``ids``,
    ``body`` (N,), and ``extra``, the optional fields by name (du, alpha,
    vsig, divv, dalpha). ``raw`` is the file-level record
    (:class:`toystar.io.snapshot.Snapshot`, positions as (N, 3)).
    """

    def __init__(self, raw: _RawSnapshot):
        self.raw = raw
        self._config = None

    time = property(lambda self: self.raw.time)
    step = property(lambda self: self.raw.step)
    dim = property(lambda self: self.raw.dim)
    path = property(lambda self: self.raw.path)
    mass = property(lambda self: self.raw.mass)
    rho = property(lambda self: self.raw.rho)
    pressure = property(lambda self: self.raw.pressure)
    h = property(lambda self: self.raw.h)
    u = property(lambda self: self.raw.u)
    ids = property(lambda self: self.raw.ids)
    body = property(lambda self: self.raw.body)
    extra = property(lambda self: dict(self.raw.extra or {}))

    @property
    def n(self) -> int:
        return int(len(self.raw.mass))

    @property
    def pos(self) -> np.ndarray:
        return self.raw.pos[:, : self.dim]

    @property
    def vel(self) -> np.ndarray:
        return self.raw.vel[:, : self.dim]

    @property
    def acc(self):
        return None if self.raw.acc is None else self.raw.acc[:, : self.dim]

    @property
    def config(self) -> RunConfig:
        """The run configuration stored in the snapshot."""
        if self._config is None:
            self._config = loads_config(
                self.raw.config_toml, f"{self.path or 'snapshot'} run configuration", read_files=False
            )
        return self._config

    def render(self, field="rho", resolution=512, **kwargs):
        """:func:`toystar.rendering.render` of this snapshot."""
        from .rendering import render

        return render(self.raw, field, resolution, **kwargs)

    def to_sarracen(self):
        """:func:`toystar.exports.to_sarracen` of this snapshot."""
        from .exports import to_sarracen

        return to_sarracen(self)

    def to_yt(self):
        """:func:`toystar.exports.to_yt` of this snapshot (3D)."""
        from .exports import to_yt

        return to_yt(self)

    def __repr__(self):
        where = f" from {self.path}" if self.path else ""
        return f"<toystar.Snapshot {self.dim}D, {self.n} particles, t = {self.time:g}, step {self.step}{where}>"


def load(path) -> Snapshot:
    """Read the snapshot at ``path`` (a :class:`~toystar.io.snapshot.SnapshotError` if it is not one)."""
    return Snapshot(read_snapshot(path))


class Diagnostics(dict):
    """The diagnostics of a run as named columns (numpy arrays), one entry per
    output: step, time, dt, kinetic, thermal, potential, total (energy), px,
    py, pz (momentum), Lx, Ly, Lz (angular momentum)
    (:data:`toystar.io.output.DIAGNOSTIC_COLUMNS`); also as attributes. A
    run's ``bodies`` are the same, of bodies.csv's columns
    (:data:`toystar.io.output.BODY_COLUMNS`: a row per body and step)."""

    @classmethod
    def from_rows(cls, rows, columns=DIAGNOSTIC_COLUMNS):
        out = cls()
        for c in columns:
            out[c] = np.array([r.get(c, 0.0) for r in rows], dtype=np.int64 if c in INT_COLUMNS else np.float64)
        return out

    def __getattr__(self, name):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(name) from None

    def __repr__(self):
        return f"<toystar.Diagnostics {len(self.get('step', []))} rows: {', '.join(self)}>"


class Snapshots(Sequence):
    """The snapshots of a run, read from disk when indexed (lazily), or held in memory."""

    def __init__(self, paths=(), items=None):
        self.paths = list(paths)
        self._items = items

    def __len__(self):
        return len(self._items) if self._items is not None else len(self.paths)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        if self._items is not None:
            return self._items[k]
        return load(self.paths[k])

    def __repr__(self):
        return f"<toystar.Snapshots {len(self)}>"


class Run:
    """A run: ``config``, ``path`` (None in memory), ``diagnostics``
    (:class:`Diagnostics`), ``bodies`` (each body's mass, centre of mass,
    bulk velocity and energies at the same steps, for two or more bodies:
    :class:`Diagnostics` of bodies.csv; empty columns for one),
    ``snapshots`` (:class:`Snapshots`), ``final`` (the last snapshot);
    after :func:`run` also ``completed`` and ``wall_seconds``."""

    def __init__(self, config, path, diagnostics, snapshots, completed=True, wall_seconds=None, bodies=None):
        self.config = config
        self.path = path
        self.diagnostics = diagnostics
        self.bodies = Diagnostics.from_rows([], BODY_COLUMNS) if bodies is None else bodies
        self.snapshots = snapshots
        self.completed = completed
        self.wall_seconds = wall_seconds

    @property
    def final(self) -> Snapshot:
        return self.snapshots[-1]

    def __repr__(self):
        where = str(self.path) if self.path else "in memory"
        return f"<toystar.Run {where}: {len(self.snapshots)} snapshots>"


def load_run(folder) -> Run:
    """Open a run folder: its run.toml, diagnostics.csv and snapshots (read lazily)."""
    from .runner import OutputError

    folder = Path(folder)
    run_file = folder / "run.toml"
    if not run_file.is_file():
        raise OutputError(f"{folder}: not a toystar run folder (no run.toml)")
    cfg = loads_config(run_file.read_text(), str(run_file), read_files=False)
    return Run(
        cfg, folder, Diagnostics.from_rows(read_diagnostics(folder)), Snapshots(snapshot_paths(folder)),
        bodies=Diagnostics.from_rows(read_bodies(folder), BODY_COLUMNS),
    )  # fmt: skip


class _MemoryWriter:
    """``on_output`` of an in-memory run: snapshots and diagnostics kept in lists."""

    def __init__(self, cfg):
        from .config import dumps_config

        self.toml = dumps_config(cfg)
        self.snaps = []
        self.rows = []
        self.body_rows = []

    def __call__(self, sim):
        p = sim.p
        copy = lambda a: None if a is None else np.array(a)  # noqa: E731
        gamma = sim.cfg.resolved_gamma()
        u = copy(p.u) if p.u is not None else p.pressure / ((gamma - 1.0) * p.rho)
        extra = {a: copy(getattr(p, a)) for a in ("du", "alpha", "vsig", "divv", "dalpha") if getattr(p, a) is not None}
        raw = _RawSnapshot(
            time=sim.time, step=sim.step_number, dim=sim.dim, pos=copy(p.pos), vel=copy(p.vel), mass=copy(p.mass),
            ids=copy(p.ids), rho=copy(p.rho), pressure=copy(p.pressure), h=copy(p.h), body=copy(p.body),
            acc=copy(p.acc), config_toml=self.toml, u=u, extra=extra,
        )  # fmt: skip
        self.snaps.append(Snapshot(raw))
        self.diagnose(sim)

    def diagnose(self, sim):
        """The diagnostics row of ``sim``'s state, and its bodies' where it
        has two or more (``on_diagnostics``; one a step)."""
        if not self.rows or int(self.rows[-1]["step"]) < sim.step_number:
            self.rows.append(sim.diagnostics())
            if sim.n_bodies > 1:
                self.body_rows.extend(sim.body_diagnostics())


def _as_config(config) -> RunConfig:
    """``config`` as a :class:`~toystar.config.RunConfig`: itself, a dict of
    run-file keys (validated as a run file is) or a run file's path."""
    if isinstance(config, RunConfig):
        return config
    if isinstance(config, dict):
        return parse_config(config, "the config dict")
    if isinstance(config, str | Path):
        return load_config(config)
    raise TypeError(
        f"config = {config!r}: must be a RunConfig, a dict of run-file keys or a run file's path "
        f"(got {type(config).__name__})"
    )


def run(config, out=None, overwrite=False, progress=False, figures=False) -> Run:
    """Run ``config`` (a :class:`~toystar.config.RunConfig`, a dict of
    run-file keys or a run file's path) to its end, as ``toystar run`` does.

    ``out``: the output folder (snapshots, diagnostics.csv, run.toml), or
    None to keep the snapshots and diagnostics in memory only.
    ``overwrite``: replace another run's outputs in ``out``. ``progress``: a
    progress bar. ``figures``: the figures and animations of ``toystar run``
    (with ``out``). Returns a :class:`Run`.
    """
    from .runner import execute, start_run
    from .simulation import Simulation

    cfg = _as_config(config)
    if out is None:
        sim = Simulation(cfg)
        writer = _MemoryWriter(cfg)
        result = execute(sim, writer, "run", progress)
        return Run(
            cfg, None, Diagnostics.from_rows(writer.rows), Snapshots(items=writer.snaps), result["completed"],
            result["wall_seconds"], Diagnostics.from_rows(writer.body_rows, BODY_COLUMNS),
        )  # fmt: skip
    sim, result = start_run(cfg, out, overwrite=overwrite, progress=progress)
    return _finished(out, sim, result, figures)


def _finished(folder, sim, result, figures):
    """The :class:`Run` in ``folder`` after ``sim`` ran (``result``: of
    :func:`toystar.runner.execute`), with the figures of ``toystar run`` first if ``figures``."""
    if figures:
        from .plotting.figures import run_figures

        run_figures(folder, snapshot_paths(folder), sim.cfg, sim.gravity, Path(folder).name)
    r = load_run(folder)
    r.completed, r.wall_seconds = result["completed"], result["wall_seconds"]
    return r


def restart(folder, steps=None, t_end=None, progress=False, figures=False) -> Run:
    """Continue the run in ``folder`` from its last complete snapshot, as
    ``toystar run --restart`` does; ``steps`` (a fixed dt) or ``t_end``
    (dt = "courant") moves its end, so a finished run goes on to it
    (:func:`toystar.runner.restart_run`). Returns the :class:`Run`."""
    from .runner import restart_run

    sim, result = restart_run(folder, progress=progress, steps=steps, t_end=t_end)
    return _finished(folder, sim, result, figures)


def parameter_sweep(
    spec, out, axes=None, combine="product", workers=None, scheduler=None, overwrite=False, progress=False
):
    """Run a parameter sweep on dask.distributed, as ``toystar sweep`` does;
    returns its table: one dict a run, the rows of ``out/sweep.csv`` (name,
    the axis values, status, wall_seconds, time, the energies, momentum,
    ...). Each run is ``toystar.load_run(Path(out) / "runs" / row["name"])``.

    ``spec``: a sweep file's path; or, with ``axes``, the base run, a
    :class:`~toystar.config.RunConfig` or a run file's path, and ``axes`` a
    dict ``{key: [values]}`` of run-file keys (``body[i].key`` for one
    body's), combined as ``combine`` says ("product" or "zip"). Every
    combination is validated before anything runs
    (:class:`~toystar.sweep.SweepError`). ``workers``: a local cluster of
    that many processes (default one per core); ``scheduler``: an existing
    scheduler's address instead. Running the same sweep into ``out`` again
    skips the finished runs and continues the others; ``overwrite`` starts
    afresh. A run that blows up is a row whose status starts "failed:".
    """
    from .sweep import SweepError, load_sweep, run_sweep, sweep_of

    if axes is None and not isinstance(spec, str | Path):
        raise SweepError(
            f"spec = {spec!r}: without axes it is a sweep file's path; a RunConfig, a dict of run-file keys "
            "or a run file's path takes axes={key: [values]}"
        )
    plan = load_sweep(spec) if axes is None else sweep_of(spec, axes, combine)
    if workers is not None and scheduler is not None:
        raise SweepError("give workers (a local cluster) or scheduler (an existing one), not both")
    if workers is not None and workers < 1:
        raise SweepError(f"workers = {workers}: must be at least 1")
    rows, _ = run_sweep(plan, out, workers, scheduler, overwrite, progress=progress, echo=print if progress else _quiet)
    return rows


def _quiet(*args, **kwargs):
    pass
