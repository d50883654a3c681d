"""The shipped studies (:mod:`toystar.studies`): the report's seven runs of
Table 1 ("seed") and the report-physics / full-physics pairs ("seed-plus"),
their figures and a summary."""

import json
import time
from pathlib import Path

import numpy as np

from .analysis import has_exact_profile, interpenetration, l1_density_error
from .config import load_config
from .io.output import atomic_write_text, snapshot_paths
from .io.snapshot import read_snapshot
from .plotting import figures
from .runner import prepare_folder, start_run
from .studies import study_files, study_pairs


def _thermal(snap):
    """sum m u of a snapshot (u evolved, or the polytrope's n k rho^(1/n))."""
    return float(np.sum(snap.mass * snap.u)) if snap.u is not None else None


def _one_run(run_file, folder, run_name, progress=False, make_figures=True, threads=None):
    """Run one study run into ``folder`` (a fresh run), make its figures;
    returns (its summary entry, its profile for figure 4 or None). A task of
    the executor with ``workers`` (``threads``: the loops' threads there)."""
    cfg = load_config(run_file)
    if threads is not None:
        cfg = cfg.model_copy(update={"threads": int(threads)})
    sim, result = start_run(cfg, folder, overwrite=True, progress=progress, desc=run_name)
    if not result["completed"]:
        raise KeyboardInterrupt
    entry = {
        "name": run_name,
        "description": cfg.description,
        "kernel": cfg.kernel,
        "neighbours": cfg.neighbours,
        "n_particles": cfg.n_particles,
        "steps": sim.step_number,
        "dt": cfg.dt,
        "t_end": sim.time,
        "smoothing_length": sim.h,
        "gravity": sim.gravity,
        "wall_seconds": round(result["wall_seconds"], 4),
    }
    final = read_snapshot(snapshot_paths(folder)[-1])
    first = read_snapshot(snapshot_paths(folder)[0])
    profile = None
    if run_name.startswith("headon"):
        entry["interpenetration"] = interpenetration(final)
    entry["thermal_energy"] = [_thermal(first), _thermal(final)]
    if has_exact_profile(cfg):
        R = cfg.body[0].radius
        entry["l1_density_error"] = l1_density_error(final.pos, final.mass, final.rho, sim.gravity, R, cfg.k, cfg.n)
        profile = (final, sim.gravity, R, cfg.k, cfg.n, f"{run_name}: {cfg.kernel}")
    if make_figures:
        t0 = time.perf_counter()
        figures.run_figures(folder, snapshot_paths(folder), cfg, sim.gravity, run_name)
        entry["figure_seconds"] = round(time.perf_counter() - t0, 3)
    return entry, profile


def _log_entry(entry, log):
    msg = f"{entry['name']}: N = {entry['n_particles']}, {entry['steps']} steps, {entry['wall_seconds']:.2f} s"
    if "interpenetration" in entry:
        msg += f", interpenetration {entry['interpenetration']:.1%}"
    if "l1_density_error" in entry:
        msg += f", L1 density error {entry['l1_density_error']:.4f}"
    log(msg)


def run_study(name, out, overwrite=False, progress=True, make_figures=True, log=print, workers=None):
    """Run every run file of study ``name`` into ``out/runN``; write ``out/summary.json``.

    Returns the summary dictionary: ``runs``, a list of objects with
    ``name``, ``kernel``, ``n_particles``, ``steps``, ``wall_seconds``
    (simulation only), ``figure_seconds``, and for runs that relax to the
    exact profile (one body, damping, eq. 22 gravity: runs 4 and 5)
    ``l1_density_error``. ``workers``: run the runs (and their figures) as
    tasks on a LocalCluster of that many worker processes (the executor of
    ``toystar sweep``); results are the same as one after another.
    """
    out = Path(out)
    files = [(Path(str(f)).stem, f) for f in study_files(name)]
    for run_name, f in files:
        load_config(f)  # (every run file valid before anything runs)
        prepare_folder(out / run_name, overwrite)
    t_all = time.perf_counter()
    results = []
    if workers:
        from distributed import as_completed

        from .sweep import _client, with_threads, worker_threads

        client, cluster = _client(workers, tasks=len(files), echo=log)
        try:
            threads = worker_threads(client)
            futures = {
                client.submit(
                    with_threads, threads, _one_run, str(f), out / run_name, run_name, False, make_figures, threads,
                    key=f"toystar-study-{run_name}", retries=2, pure=False,
                ): i
                for i, (run_name, f) in enumerate(files)
            }  # fmt: skip
            results = [None] * len(files)
            for fut in as_completed(futures):
                results[futures[fut]] = fut.result()
                _log_entry(results[futures[fut]][0], log)
        finally:
            client.close()
            cluster.close()
    else:
        for run_name, f in files:
            results.append(_one_run(f, out / run_name, run_name, progress, make_figures))
            _log_entry(results[-1][0], log)
    runs = [entry for entry, _ in results]
    profiles = [p for _, p in results if p is not None]
    if make_figures and profiles:
        figures.figure4(profiles, out / "figure4.png")
    if make_figures:
        for a, b in study_pairs(name):
            figures.comparison(snapshot_paths(out / a), snapshot_paths(out / b), out / f"compare_{a}.png", (a, b))
    summary = {
        "study": name,
        "runs": runs,
        "total_wall_seconds": round(time.perf_counter() - t_all, 3),
        "simulation_seconds": round(float(np.sum([r["wall_seconds"] for r in runs])), 3),
    }
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    if make_figures:
        from .report import study_report

        study_report(out)
    return summary
