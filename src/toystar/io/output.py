"""A run's output folder: snapshots, diagnostics, the resolved run file.

    DIR/run.toml              resolved run file (defaults filled in)
    DIR/snapshots/snap_NNNN.h5
    DIR/diagnostics.csv       one row per snapshot
    DIR/figures/              plots made from the snapshots

Every file is written to a temporary name and renamed, so what is on disk is
always complete.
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


class RunWriter:
    """``on_output`` callback of :meth:`toystar.simulation.Simulation.run`.

    Parameters
    ----------
    folder : the run's output folder (created if needed).
    cfg : the run configuration.
    rows : diagnostics rows already written (a restart passes those kept).
    """

    def __init__(self, folder, cfg, rows=None):
        self.folder = Path(folder)
        self.cfg = cfg
        self.toml = dumps_config(cfg)
        self.rows = list(rows or [])
        (self.folder / "snapshots").mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.folder / "run.toml", self.toml)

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
        self.rows = [r for r in self.rows if int(r["step"]) < sim.step_number]
        self.rows.append(sim.diagnostics())
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=DIAGNOSTIC_COLUMNS)
        w.writeheader()
        for r in self.rows:
            w.writerow({c: (repr(float(r.get(c, 0.0))) if c != "step" else int(r[c])) for c in DIAGNOSTIC_COLUMNS})
        atomic_write_text(self.folder / "diagnostics.csv", buf.getvalue())


def read_diagnostics(folder):
    """Rows of DIR/diagnostics.csv as dicts of floats (step as int)."""
    path = Path(folder, "diagnostics.csv")
    if not path.exists():
        return []
    with open(path) as f:
        return [{k: (int(v) if k == "step" else float(v)) for k, v in r.items()} for r in csv.DictReader(f)]
