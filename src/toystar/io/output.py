"""A run's output folder: snapshots, diagnostics, the resolved run file.

    DIR/run.toml              resolved run file (defaults filled in)
    DIR/snapshots/snap_NNNN.h5
    DIR/diagnostics.csv       one row per snapshot, and every diagnostics_every steps
    DIR/bodies.csv            two or more bodies: a row per body at the same steps
    DIR/figures/              plots made from the snapshots

Every file is written to a temporary name and renamed, so what is on disk is
always complete; diagnostics.csv and bodies.csv alone are appended to (the
header and the rows a restart keeps written whole first), their rows
before each snapshot, so that a snapshot's rows are on disk when the
snapshot is, and a row cut short by a crash is the last one, after the last
snapshot, which :func:`read_diagnostics` leaves out (a restart drops it
with the others past its snapshot).
"""

import csv
import io
import math
import os
from pathlib import Path

from ..config import dumps_config
from .atomic import replacing
from .snapshot import Snapshot, SnapshotError, read_snapshot, write_snapshot

DIAGNOSTIC_COLUMNS = (
    "step",
    "time",
    "dt",
    "kinetic",
    "thermal",
    "potential",
    "total",
    "px",
    "py",
    "pz",
    "Lx",
    "Ly",
    "Lz",
)
#: bodies.csv: a row per body (:meth:`toystar.simulation.Simulation.body_diagnostics`)
BODY_COLUMNS = ("step", "time", "body", "n_particles", "mass", "x", "y", "z", "vx", "vy", "vz", "kinetic", "thermal")
#: the columns of integers
INT_COLUMNS = ("step", "body", "n_particles")


def atomic_write_text(path, text):
    """Write ``text`` to ``path`` through a temporary file, fsync and rename."""
    with replacing(path) as tmp, open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def snapshot_paths(folder):
    """The snapshots of a run folder, in output order."""
    return sorted(Path(folder, "snapshots").glob("snap_*.h5"))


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


def snapshot_of(snap) -> Snapshot:
    """The file-level record of ``snap``: a ``toystar.Snapshot`` (its
    ``raw``), such a record itself, or a path: a snapshot file, or a run
    folder, standing for its last complete snapshot (as the command line's
    SNAPSHOT arguments do). Anything else is a ``TypeError`` naming it."""
    raw = getattr(snap, "raw", snap)
    if isinstance(raw, Snapshot):
        return raw
    if isinstance(raw, str | os.PathLike):
        return last_snapshot(raw) if Path(raw).is_dir() and snapshot_paths(raw) else read_snapshot(raw)
    raise TypeError(
        f"snap = {snap!r}: must be a snapshot (toystar.load), a snapshot file's path or a run folder "
        f"(got {type(snap).__name__})"
    )


class _Table:
    """A CSV table that a run appends rows to (diagnostics.csv, bodies.csv):
    its header and the rows kept (a restart's) written whole first, then
    the rows recorded since the last :meth:`flush`, in one write each."""

    def __init__(self, path, columns, rows=()):
        self.path, self.columns, self.pending = path, columns, []
        atomic_write_text(path, _csv_rows(rows, columns, header=True))

    def flush(self):
        if self.pending:
            with open(self.path, "a") as f:
                f.write(_csv_rows(self.pending, self.columns))
            self.pending = []


class RunWriter:
    """``on_output`` callback of :meth:`toystar.simulation.Simulation.run`.

    Parameters
    ----------
    folder : the run's output folder (created if needed).
    cfg : the run configuration.
    rows : diagnostics rows already written (a restart passes those kept).
    body_rows : bodies.csv rows already written (a restart's, where the run
        has that file).

    :meth:`diagnose` (``on_diagnostics`` of ``run``) records a row between
    outputs; rows go to diagnostics.csv at each output (:meth:`flush`), or
    when the caller flushes them after a run that stopped with an error.
    A run of two or more bodies also writes bodies.csv, a row per body at
    the same steps (:meth:`toystar.simulation.Simulation.body_diagnostics`).
    """

    def __init__(self, folder, cfg, rows=None, body_rows=None):
        self.folder = Path(folder)
        self.cfg = cfg
        self.toml = dumps_config(cfg)
        rows = list(rows or [])
        self.last_step = max((int(r["step"]) for r in rows), default=-1)
        (self.folder / "snapshots").mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.folder / "run.toml", self.toml)
        self.table = _Table(self.folder / "diagnostics.csv", DIAGNOSTIC_COLUMNS, rows)
        # (made at the first row of a run of two or more bodies, or now for a restart's)
        self.bodies = None if body_rows is None else _Table(self.folder / "bodies.csv", BODY_COLUMNS, body_rows)
        if body_rows is None:  # (another run's, in a folder this one takes over)
            (self.folder / "bodies.csv").unlink(missing_ok=True)

    def snapshot_index(self, sim):
        """Number of the snapshot of ``sim``'s state: the count of regular
        outputs so far (every ``output_every`` steps, or every
        ``output_interval`` of time), plus one for a final or interrupted
        output between two regular ones."""
        if self.cfg.timed:
            k = sim.time / self.cfg.output_interval
            nearest = round(k)
            return int(nearest) if abs(k - nearest) <= 1e-9 * max(1.0, k) else int(math.floor(k)) + 1
        index = sim.step_number // self.cfg.output_every
        if sim.step_number % self.cfg.output_every:
            index += 1
        return index

    def __call__(self, sim):
        k = sim.kernel
        support = k.support if k.support is not None else min(sim.cutoff, 3.0)
        index = self.snapshot_index(sim)
        path = self.folder / "snapshots" / f"snap_{index:04d}.h5"
        self.diagnose(sim)
        self.flush()  # (the row before the snapshot: see the module's docstring)
        write_snapshot(
            path,
            sim.p,
            sim.time,
            sim.step_number,
            sim.dim,
            self.toml,
            k.name,
            support,
            k.swift_gamma[sim.dim - 1],
            self.cfg.resolved_gamma(),
            sim.scheme_description,
        )

    def diagnose(self, sim):
        """Record the diagnostics row of ``sim``'s state, and its bodies'
        (written at the next :meth:`flush`)."""
        if sim.step_number <= self.last_step:  # (one row a step)
            return
        self.table.pending.append(sim.diagnostics())
        if self.bodies is None and sim.n_bodies > 1:
            self.bodies = _Table(self.folder / "bodies.csv", BODY_COLUMNS)
        if self.bodies is not None:
            self.bodies.pending.extend(sim.body_diagnostics())
        self.last_step = sim.step_number

    def flush(self):
        """Append the recorded rows to diagnostics.csv (and bodies.csv)."""
        self.table.flush()
        if self.bodies is not None:
            self.bodies.flush()


def _csv_rows(rows, columns, header=False):
    """Rows as CSV text (floats as repr: read back to the bit; ``INT_COLUMNS`` as integers)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns)
    if header:
        w.writeheader()
    for r in rows:
        w.writerow({c: (int(r[c]) if c in INT_COLUMNS else repr(float(r.get(c, 0.0)))) for c in columns})
    return buf.getvalue()


def _read_table(path):
    """Rows of a run's CSV table as dicts of floats (``INT_COLUMNS`` as
    ints); a last row cut short (a crash while it was appended) is left out."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        text = f.read()
    rows = list(csv.DictReader(io.StringIO(text)))
    if rows and (not text.endswith("\n") or None in rows[-1].values()):
        rows.pop()
    return [{k: (int(v) if k in INT_COLUMNS else float(v)) for k, v in r.items()} for r in rows]


def read_diagnostics(folder):
    """Rows of DIR/diagnostics.csv as dicts of floats (step as int); a last
    row cut short (a crash while it was appended) is left out."""
    return _read_table(Path(folder, "diagnostics.csv"))


def read_bodies(folder):
    """Rows of DIR/bodies.csv (a row per body and step; none for a run of one body), as :func:`read_diagnostics`."""
    return _read_table(Path(folder, "bodies.csv"))
