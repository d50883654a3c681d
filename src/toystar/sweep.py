"""Parameter sweeps: many runs of one base run file, on dask.distributed.

A sweep file (TOML)::

    base = "collision.toml"      # a run file, relative to this file
    combine = "product"          # or "zip"
    [[axis]]
    key = "body[1].velocity"
    values = [[-0.5, 0.0], [-1.0, 0.0], [-2.0, 0.0]]
    [[axis]]
    key = "n"
    values = [1.0, 1.5]

Every combination of the axes' values (the Cartesian product, or the i-th
value of each axis with ``zip``) is one run: the base run file with those
keys set (:func:`toystar.config.set_key`), validated before anything runs,
written to ``DIR/runs/NAME/run.toml`` and run there as an ordinary,
restartable run folder.

Runs go to a ``distributed.LocalCluster`` of worker processes (at most one
a core and one a run; one run per worker at a time; each run's compiled
loops get cores / workers threads) or
to an existing scheduler. A run is a task that starts its folder afresh,
continues it from its last snapshot (a worker killed mid-run, or an earlier
sweep stopped part-way), or returns at once when it has finished: dask
retries a task whose worker died, so a SIGKILLed worker costs only the steps
since that run's last snapshot, and each run's final snapshot is
bit-identical to the same run done alone (restarts and thread counts do not
change results). ``DIR/sweep.csv`` has one row per run; ``DIR/sweep.png``
plots each measure against each axis.
"""

import csv
import io
import itertools
import json
import math
import os
import re
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from .config import ConfigError, dumps_config, overrides_label, with_overrides


class SweepError(ConfigError):
    """A sweep file that cannot run (bad keys, values, base file, combinations)."""


@dataclass
class Sweep:
    """A validated sweep: the base file, the axes and one resolved run configuration per combination."""

    path: Path
    base: Path
    combine: str
    axes: list  # [(key, [values])]
    runs: list = field(default_factory=list)  # [(name, {key: value}, RunConfig)]


def _fmt_value(v):
    if isinstance(v, list):
        return ",".join(_fmt_value(x) for x in v)
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def run_name(index, values):
    """Folder name of a run: its index and its axis values, e.g.
    ``003_body1.velocity=-1,0_n=1.5`` (characters outside [A-Za-z0-9._,=-]
    become '-')."""
    parts = [f"{key.replace('[', '').replace(']', '')}={_fmt_value(v)}" for key, v in values.items()]
    return re.sub(r"[^A-Za-z0-9._,=-]", "-", f"{index:03d}_" + "_".join(parts))


def load_sweep(path) -> Sweep:
    """Read and validate a sweep file; every combination is validated as a
    run file. Raises :class:`SweepError` naming the problem (for a bad
    combination: its axis values, the key and what is allowed)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as err:
        raise SweepError(f"{path}: cannot read sweep file ({err.strerror})") from None
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{path}: malformed TOML: {err}") from None
    allowed = {"base", "combine", "axis", "description"}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise SweepError(f"{path}: unknown key {unknown[0]!r} (allowed keys: {', '.join(sorted(allowed))})")
    if not isinstance(doc.get("base"), str):
        raise SweepError(f"{path}: key 'base' is required: the run file the sweep varies (a path)")
    base = (path.parent / doc["base"]).resolve()
    if not base.is_file():
        raise SweepError(f"{path}: key 'base' = {doc['base']!r}: no such run file ({base})")
    axes_doc = doc.get("axis")
    if not isinstance(axes_doc, list) or not axes_doc:
        raise SweepError(f"{path}: needs at least one [[axis]] table with key and values")
    axes = []
    for i, ax in enumerate(axes_doc):
        if not isinstance(ax, dict) or set(ax) - {"key", "values"}:
            extra = sorted(set(ax) - {"key", "values"}) if isinstance(ax, dict) else ["?"]
            raise SweepError(f"{path}: [[axis]] {i}: unknown key {extra[0]!r} (allowed: key, values)")
        axes.append((ax.get("key"), ax.get("values")))
    try:
        base_data = tomllib.loads(base.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{base}: malformed TOML: {err}") from None
    return make_sweep(base_data, base.name, base.parent, axes, doc.get("combine", "product"), path, base)


def make_sweep(base_data, base_name, base_dir, axes, combine="product", path="sweep", base=None) -> Sweep:
    """The sweep of ``axes`` ([(key, [values])]) over the run-file data
    ``base_data`` (a dict, as TOML reads it; ``base_name`` names it in
    messages, ``base_dir`` is what its relative paths are relative to),
    every combination validated as a run file; ``path`` names the sweep in
    messages. Raises :class:`SweepError` as :func:`load_sweep` does."""
    if combine not in ("product", "zip"):
        raise SweepError(f'{path}: key \'combine\' = {combine!r}: allowed: "product", "zip"')
    if not axes:
        raise SweepError(f"{path}: needs at least one [[axis]] table with key and values")
    for i, (key, values) in enumerate(axes):
        if not isinstance(key, str):
            raise SweepError(f'{path}: [[axis]] {i}: needs key = "a run-file key" (or "body[i].key")')
        if not isinstance(values, list) or not values:
            raise SweepError(f"{path}: [[axis]] {i} ({key}): values must be a non-empty list")
    keys = [k for k, _ in axes]
    if len(set(keys)) != len(keys):
        raise SweepError(f"{path}: the axis key {next(k for k in keys if keys.count(k) > 1)!r} appears twice")
    if combine == "zip" and len({len(v) for _, v in axes}) != 1:
        lengths = ", ".join(f"{k}: {len(v)}" for k, v in axes)
        raise SweepError(f'{path}: combine = "zip" needs axes of equal length ({lengths})')
    lists = [v for _, v in axes]
    combos = itertools.product(*lists) if combine == "product" else zip(*lists, strict=True)
    sweep = Sweep(path, base, combine, list(axes))
    seen = {}
    for index, combo in enumerate(combos):
        values = dict(zip(keys, combo, strict=True))
        same = seen.setdefault(_as_key(combo), index)
        if same != index:
            raise SweepError(
                f"{path}: run {index} ({overrides_label(values)}) repeats run {same}: an axis gives a value twice "
                "(the two runs would be identical)"
            )
        try:
            cfg = with_overrides(base_data, values, base_name, base_dir)
        except ConfigError as err:
            raise SweepError(f"{path}: run {index} ({overrides_label(values)}) is invalid: {err}") from None
        sweep.runs.append((run_name(index, values), values, cfg))
    return sweep


def _as_key(value):
    """A hashable form of an axis value in which equal values are equal (1 and 1.0 alike)."""
    if isinstance(value, list | tuple):
        return tuple(_as_key(v) for v in value)
    if isinstance(value, dict):
        return tuple(sorted((k, _as_key(v)) for k, v in value.items()))
    if isinstance(value, bool):
        return ("bool", value)
    return float(value) if isinstance(value, int | float) else value


def sweep_of(base, axes, combine="product") -> Sweep:
    """The sweep of ``axes`` (a dict ``{key: [values]}``) over ``base``, a
    :class:`~toystar.config.RunConfig` (the keys as it was given, so that
    derived defaults such as gamma from n follow the axes), a dict of
    run-file keys or a run file's path; validated as :func:`load_sweep`
    validates a sweep file."""
    from .config import RunConfig, load_config, parse_config

    if not isinstance(axes, dict):
        raise SweepError(f"axes = {axes!r}: must be a dict {{key: [values]}}")
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"axis {key!r} = {values!r}: values must be a non-empty list [v1, v2, ...]")
    if isinstance(base, RunConfig):
        data = base._source if base._source is not None else base.to_dict()
        return make_sweep(data, "the base RunConfig", base._base, list(axes.items()), combine)
    if isinstance(base, dict):
        parse_config(base, "the base dict")  # the base itself valid first: its own errors, not a combination's
        return make_sweep(base, "the base dict", None, list(axes.items()), combine)
    if not isinstance(base, str | Path):
        raise SweepError(f"base = {base!r}: must be a RunConfig, a dict of run-file keys or a run file's path")
    path = Path(base)
    load_config(path)  # the base itself valid first: its own errors, not a combination's
    data = tomllib.loads(path.read_text())
    return make_sweep(data, path.name, path.resolve().parent, list(axes.items()), combine, "sweep", path.resolve())


# ---- one run, as a task --------------------------------------------------------
def failed_status(err):
    """The status column of a run that raised ``err``."""
    return f"failed: {type(err).__name__}: {err}"[:300]


def finished(row):
    """Whether a row of sweep.csv is a run that reached its end ("done", "done (earlier)", ...)."""
    return str(row.get("status", "")).startswith("done")


def run_task(folder, threads):
    """Run, continue or report the run folder ``folder`` (a task on a
    worker): returns its row of sweep.csv without the axis values."""
    from . import _numba
    from .io.output import read_diagnostics, snapshot_paths
    from .runner import restart_run, start_run
    from .simulation import NumericalError

    folder = Path(folder)
    _numba.MAX_THREADS = int(threads)
    t0 = time.perf_counter()
    state = _state(folder)
    try:
        if state == "done":
            status = "done (earlier)"
        elif state == "partial":
            sim, result = restart_run(folder, progress=False)
            status = "done (continued)" if result["completed"] else "stopped"
        else:
            from .config import loads_config

            cfg = loads_config((folder / "run.toml").read_text(), str(folder / "run.toml"))
            sim, result = start_run(cfg, folder, overwrite=True, progress=False)
            status = "done" if result["completed"] else "stopped"
    except NumericalError as err:
        # (the run's own failure, the same at every try: its row, not an
        # exception that dask would retry and log as a crash)
        status = failed_status(err)
    row = {"status": status, "wall_seconds": round(time.perf_counter() - t0, 3)}
    rows = read_diagnostics(folder)
    if rows:
        first, last = rows[0], rows[-1]
        row.update({k: last[k] for k in ("time", "kinetic", "thermal", "potential", "total", "px", "py", "pz")})
        row["energy_change"] = (last["total"] - first["total"]) / abs(first["total"]) if first["total"] else math.nan
    row.update(_l1(folder, snapshot_paths(folder)))
    row.update(_closest(folder))
    return row


def _state(folder):
    """ "done" (the last snapshot is the run's end), "partial" (snapshots, not
    at the end) or "new"."""
    from .config import loads_config
    from .io.output import last_snapshot, snapshot_paths

    if not snapshot_paths(folder):
        return "new"
    cfg = loads_config((folder / "run.toml").read_text(), str(folder / "run.toml"), read_files=False)
    try:
        snap = last_snapshot(folder)
    except Exception:  # noqa: BLE001 (no complete snapshot: start afresh)
        return "new"
    end = snap.time >= cfg.t_end * (1 - 1e-12) if cfg.timed else snap.step >= cfg.steps
    return "done" if end else "partial"


def _closest(folder):
    """For a run of two or more bodies (bodies.csv), ``closest_approach``:
    the smallest distance between two bodies' centres of mass over its
    rows (how near a collision's stars came; near 0 where they merged)."""
    from .analysis import body_separations
    from .io.output import read_bodies

    _, pairs, _ = body_separations(read_bodies(folder))
    return {"closest_approach": float(min(d.min() for d in pairs.values()))} if pairs else {}


def _l1(folder, paths):
    """L1 density error of the final snapshot against the exact equilibrium, for single-star runs with gravity."""
    from .analysis import has_exact_profile, l1_density_error
    from .config import loads_config
    from .io.snapshot import read_snapshot

    cfg = loads_config((Path(folder) / "run.toml").read_text(), "run.toml", read_files=False)
    if not paths or cfg.initial_conditions is not None or not has_exact_profile(cfg):
        return {}
    s = read_snapshot(paths[-1])
    return {
        "l1_density_error": l1_density_error(
            s.pos, s.mass, s.rho, cfg.resolved_gravity(), cfg.body[0].radius, cfg.k, cfg.n
        )
    }


# ---- the sweep ------------------------------------------------------------------
def prepare(sweep, out, overwrite=False, threads=1):
    """Write each run's run.toml into ``out/runs/NAME`` (kept when an earlier
    sweep of the same configuration left it, so the run continues);
    returns the run folders."""
    from .runner import OutputError

    out = Path(out)
    runs_dir = out / "runs"
    if overwrite and runs_dir.exists():
        import shutil

        shutil.rmtree(runs_dir)
    folders = []
    for name, _values, cfg in sweep.runs:
        folder = runs_dir / name
        cfg = cfg.model_copy(update={"threads": int(threads)}) if cfg.threads != threads else cfg
        text = dumps_config(cfg)
        run_file = folder / "run.toml"
        if run_file.exists() and run_file.read_text() != text:
            raise OutputError(
                f"{folder}: holds a run of another configuration; pass --overwrite to start the sweep afresh"
            )
        folder.mkdir(parents=True, exist_ok=True)
        if not run_file.exists():
            from .io.output import atomic_write_text

            atomic_write_text(run_file, text)
        folders.append(folder)
    return folders


def with_threads(threads, fn, *args):
    """``fn(*args)`` with this process's runs capped at ``threads`` threads (a
    task on a worker: the NUMBA_NUM_THREADS of the worker's environment is
    not always in force, as numba may be imported before it is set)."""
    import numba

    from . import _numba

    _numba.MAX_THREADS = int(threads)
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    return fn(*args)


def worker_threads(client, scheduler=None):
    """Threads for each run on ``client``'s workers: cores / workers on a local cluster, 1 on a scheduler's."""
    if scheduler is not None:
        return 1
    n = max(1, len(client.scheduler_info()["workers"]))
    return max(1, (os.cpu_count() or 1) // n)


def _client(workers=None, scheduler=None, tasks=None, echo=None):
    """A dask client: to ``scheduler``, or to a new LocalCluster of
    ``workers`` processes (default: the cores) with one thread each, at
    most one a core and one a task (``tasks``, where known): more would
    only share the cores, or wait idle, and each holds its own compiled
    loops. A cap below what ``workers`` asked for is said through ``echo``."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.scheduler.allowed-failures": 5, "distributed.worker.daemon": False})
    if scheduler is not None:
        return Client(scheduler, timeout="30s"), None
    cores = os.cpu_count() or 1
    n = min(workers or cores, cores, tasks or cores)
    if workers is not None and n < workers and echo is not None:
        why = f"one a core ({cores} here)" + (f" and one a run ({tasks})" if tasks is not None else "")
        echo(f"toystar: workers = {workers} asked for; starting {n}, at most {why}")
    # (each task caps its runs' threads itself, with_threads / run_task: an environment variable
    # would reach numba too late in a spawned worker, and changing it later breaks numba's compiler)
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None)
    return Client(cluster), cluster


def run_sweep(path, out, workers=None, scheduler=None, overwrite=False, progress=True, echo=print):
    """Run the sweep file ``path`` (or a :class:`Sweep`) into ``out``: returns (rows, seconds).
    Writes ``out/sweep.csv``, ``out/sweep.png`` and the page ``out/index.html``."""
    from tqdm import tqdm

    sweep = path if isinstance(path, Sweep) else load_sweep(path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    client, cluster = _client(workers, scheduler, len(sweep.runs), echo)
    try:
        threads = worker_threads(client, scheduler)
        folders = prepare(sweep, out, overwrite, threads)
        start_seconds = time.perf_counter() - t0
        futures = {
            client.submit(run_task, str(f), threads, key=f"toystar-run-{f.name}", retries=3, pure=False): i
            for i, f in enumerate(folders)
        }
        rows = [None] * len(folders)
        from distributed import as_completed

        with tqdm(total=len(folders), desc="sweep", unit="run", disable=None if progress else True) as bar:
            for fut in as_completed(futures):
                i = futures[fut]
                name, values, _ = sweep.runs[i]
                try:
                    row = fut.result()
                except Exception as err:  # noqa: BLE001 (a failed run is a row, the sweep goes on)
                    row = {"status": failed_status(err)}
                rows[i] = {
                    "name": name,
                    **{k: json.dumps(v) if isinstance(v, list) else v for k, v in values.items()},
                    **row,
                }
                bar.update(1)
    except KeyboardInterrupt:
        echo("toystar: sweep interrupted; finished runs are kept, and rerunning the sweep continues the others")
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    seconds = time.perf_counter() - t0
    write_table(out / "sweep.csv", rows, [k for k, _ in sweep.axes])
    try:
        plot(out / "sweep.png", rows, sweep.axes)
    except Exception as err:  # noqa: BLE001 (a figure must not lose the table)
        echo(f"toystar: sweep.png not written ({err})")
    try:
        from .report import sweep_report

        sweep_report(out)
    except Exception as err:  # noqa: BLE001 (nor must the page)
        echo(f"toystar: index.html not written ({err})")
    echo(f"toystar: {len(rows)} runs in {seconds:.1f} s (cluster start {start_seconds:.1f} s) -> {out / 'sweep.csv'}")
    return rows, seconds


COLUMNS = ("status", "wall_seconds", "time", "kinetic", "thermal", "potential", "total", "energy_change", "px",
           "py", "pz", "l1_density_error", "closest_approach")  # fmt: skip


def write_table(path, rows, axis_keys):
    from .io.output import atomic_write_text

    cols = ["name", *axis_keys, *COLUMNS]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({c: r.get(c, "") for c in cols})
    atomic_write_text(path, buf.getvalue())


def plot(path, rows, axes):
    """Each numeric measure against each axis (list values by index, labelled)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    measures = [c for c in COLUMNS if c != "status" and any(isinstance(r.get(c), (int, float)) for r in rows)]
    if not measures:
        return
    fig, grid = plt.subplots(len(measures), len(axes), figsize=(3.6 * len(axes), 2.4 * len(measures)), squeeze=False)
    for j, (key, values) in enumerate(axes):
        labels = [_fmt_value(v) for v in values]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
        for i, m in enumerate(measures):
            ax = grid[i, j]
            for r in rows:
                v = r.get(key)
                v = json.loads(v) if isinstance(v, str) and v.startswith("[") else v
                x = v if numeric else labels.index(_fmt_value(v))
                y = r.get(m)
                if isinstance(y, (int, float)) and np.isfinite(y):
                    ax.plot(x, y, "o", color="tab:blue", ms=4)
            if not numeric:
                ax.set_xticks(range(len(labels)), labels, fontsize=7)
            if i == len(measures) - 1:
                ax.set_xlabel(key)
            if j == 0:
                ax.set_ylabel(m, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
