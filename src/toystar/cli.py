"""The ``toystar`` command: thin, it parses, calls and reports."""

import json
import sys
from pathlib import Path

import click

from . import __version__
from .bench import CASES
from .config import ConfigError, load_config
from .io.snapshot import SnapshotError
from .kernels import KERNELS
from .runner import OutputError
from .simulation import NumericalError

EXIT_BAD_INPUT = 2
EXIT_NUMERICAL = 3


def _fail(message, code=EXIT_BAD_INPUT):
    click.echo(f"toystar: error: {message}", err=True)
    sys.exit(code)


def _guarded(fn):
    """Turn toystar's own errors into one clear line and a non-zero exit."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ConfigError, SnapshotError, OutputError) as err:
            _fail(str(err))
        except NumericalError as err:
            _fail(str(err) + ". The last good snapshot on disk is intact.", EXIT_NUMERICAL)
        except OSError as err:
            _fail(f"{err.filename or ''}: {err.strerror}", EXIT_BAD_INPUT)

    return wrapper


def _settings(settings, option="--set", once=False):
    """The ``--set KEY=VALUE`` (or ``--axis``) options as a dict (a key given
    twice: the last; refused with ``once``, as for --axis, whose first
    values would be lost). A file given on the command line
    (initial_conditions) is relative to the working directory, not to the
    run file."""
    from .config import parse_setting

    pairs = [parse_setting(text, option) for text in settings]
    keys = [k for k, _ in pairs]
    if once and len(set(keys)) < len(keys):
        key = next(k for k in keys if keys.count(k) > 1)
        _fail(f"{option} {key}=... is given {keys.count(key)} times: give each key once, with all its values")
    out = dict(pairs)
    if "initial_conditions" in out:
        ic = out["initial_conditions"]
        out["initial_conditions"] = [_cwd_path(v) for v in ic] if isinstance(ic, list) else _cwd_path(ic)
    return out


def _cwd_path(value):
    return str(Path(value).expanduser().resolve()) if isinstance(value, str) else value


def _count(n, noun):
    """``n noun``, the noun plural unless n is 1."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def _read_snapshot(path):
    """A SNAPSHOT argument: a snapshot file, or a run folder standing for its
    last complete snapshot (named on stderr, so that ``info``'s JSON stays clean)."""
    from .io.output import snapshot_of

    s = snapshot_of(path)
    if Path(path).is_dir():
        click.echo(f"toystar: {path}: its last complete snapshot, {s.path}", err=True)
    return s


def _figure_path(out):
    """A figure's ``--out``: a file type matplotlib writes (no suffix: a PNG)."""
    if out is None or not out.suffix:
        return out
    from matplotlib.figure import Figure

    kinds = Figure().canvas.get_supported_filetypes()
    if out.suffix[1:].lower() not in kinds:
        others = ", ".join(sorted(kinds))
        _fail(f"--out {out}: matplotlib writes no '{out.suffix}' files; use .png, .pdf or .svg (or {others})")
    return out


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="toystar")
def main():
    """SPH simulations of polytropic toy stars in 1, 2 and 3 dimensions."""


@main.command()
@click.argument("run_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "-o", "out", type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
@click.option(
    "--restart", "restart", type=click.Path(file_okay=False, path_type=Path), help="Continue the run in this folder."
)
@click.option("--overwrite", is_flag=True, help="Replace another run's outputs in --out.")
@click.option("--steps", "steps", type=int, default=None, help="With --restart: run to this step instead (a fixed dt).")
@click.option(
    "--t-end", "t_end", type=float, default=None, help='With --restart: run to this time instead (dt = "courant").'
)
@click.option(
    "--set", "settings", multiple=True, metavar="KEY=VALUE",
    help="Replace a key of RUN_FILE (repeatable): n=1.5, kernel=quintic, body[1].velocity=[-1, 0].",
)  # fmt: skip
@click.option("--no-figures", is_flag=True, help="Skip the figures and animation.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@_guarded
def run(run_file, out, restart, overwrite, steps, t_end, settings, no_figures, quiet):
    """Run RUN_FILE (TOML) into --out, or continue a run with --restart DIR
    (to a later end, a finished run too, with --steps or --t-end).

    --set KEY=VALUE replaces a key of RUN_FILE (a TOML value; a bare word is
    a string); DIR/run.toml records the run as it ran."""
    from .runner import report_stop, restart_run, start_run

    if (steps is not None or t_end is not None) and restart is None:
        _fail(
            "--steps and --t-end move the end of a run continued with --restart DIR; a new run takes them from RUN_FILE"
        )
    if restart is not None:
        if run_file is not None or out is not None or settings:
            _fail("--restart DIR takes no RUN_FILE, --out or --set (the run file is kept in DIR)")
        sim, result = restart_run(restart, progress=not quiet, steps=steps, t_end=t_end)
        folder = restart
    else:
        if run_file is None or out is None:
            _fail("give RUN_FILE and --out DIR (or --restart DIR)")
        cfg = load_config(run_file, _settings(settings))
        sim, result = start_run(cfg, out, overwrite=overwrite, progress=not quiet)
        folder = out
    report_stop(result, folder)
    if not result["completed"]:
        sys.exit(130)
    if not no_figures:
        from .io.output import snapshot_paths
        from .plotting.figures import run_figures
        from .report import run_report

        run_figures(folder, snapshot_paths(folder), sim.cfg, sim.gravity, Path(folder).name)
        run_report(folder)
    took = f"{_count(result['steps'], 'step')} in {result['wall_seconds']:.2f} s"
    if restart is not None:  # (the steps of this call; the run's own count and time after them)
        took = f"{took}, now at step {sim.step_number}, t = {sim.time:.6g}"
        if result["steps"] == 0:
            took = f"the run was complete already (step {sim.step_number}, t = {sim.time:.6g}); no steps taken"
    click.echo(f"toystar: {_count(sim.p.n, 'particle')}, {took}{_energy_note(folder)} -> {folder}")


def _energy_note(folder):
    """ "; total energy E0 to E1 (d relative)": the run's diagnostics, first and last rows."""
    from .io.output import read_diagnostics

    rows = read_diagnostics(folder)
    if len(rows) < 2:
        return ""
    e0, e1 = rows[0]["total"], rows[-1]["total"]
    change = f" ({(e1 - e0) / abs(e0):+.2e} relative)" if e0 else ""
    return f"; total energy {e0:.7g} to {e1:.7g}{change}"


@main.command()
@click.argument("name", type=click.Choice(["seed", "seed-plus"]))
@click.option(
    "--out", "-o", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder."
)
@click.option("--overwrite", is_flag=True, help="Replace earlier outputs of the study.")
@click.option("--no-figures", is_flag=True, help="Skip figures and animations.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bars.")
@click.option("--workers", type=int, default=None, help="Run the runs on a local dask cluster of N processes.")
@_guarded
def study(name, out, overwrite, no_figures, quiet, workers):
    """Run a shipped study: "seed" is the report's Table 1 (runs 1-7); "seed-plus" redoes runs 6, 7 and a
    fast head-on collision with adaptive h, viscosity with a switch, the adiabatic gas and Courant steps."""
    from .study import run_study

    if workers is not None and workers < 1:
        _fail(f"--workers {workers}: must be at least 1")
    summary = run_study(
        name, out, overwrite=overwrite, progress=not quiet, make_figures=not no_figures, log=click.echo,
        workers=workers,
    )  # fmt: skip
    click.echo(
        f"toystar: study {name}: {len(summary['runs'])} runs, simulations {summary['simulation_seconds']:.2f} s, "
        f"total {summary['total_wall_seconds']:.2f} s -> {out}/summary.json"
    )


@main.command()
@click.argument("snapshot", type=click.Path(path_type=Path))
@_guarded
def info(snapshot):
    """Print what a snapshot holds.

    SNAPSHOT may be a run folder: its last complete snapshot."""
    import tomllib

    import numpy as np

    s = _read_snapshot(snapshot)
    d, m = s.dim, s.mass
    run = tomllib.loads(s.config_toml) if s.config_toml else {}
    fields = sorted(s.extra or {})  # (what a scheme adds: du, alpha, vsig, ...)
    click.echo(
        json.dumps(
            {
                "path": str(s.path),
                "dim": d,
                "time": s.time,
                "step": s.step,
                "n_particles": int(len(m)),
                "bodies": int(s.body.max()) + 1,
                "kernel": run.get("kernel"),
                "eos": run.get("eos"),
                "total_mass": float(m.sum()),
                "center_of_mass": (m @ s.pos[:, :d] / m.sum()).tolist(),
                "momentum": (m @ s.vel[:, :d]).tolist(),
                "kinetic_energy": float(0.5 * m @ np.einsum("ij,ij->i", s.vel[:, :d], s.vel[:, :d])),
                "density_range": [float(s.rho.min()), float(s.rho.max())],
                "h_range": [float(s.h.min()), float(s.h.max())],
                "optional_fields": fields,
            },
            indent=2,
        )
    )


@main.command()
@click.argument("snapshot", type=click.Path(path_type=Path))
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False, path_type=Path), help="PNG to write.")
@_guarded
def plot(snapshot, out):
    """Plot the particles of one snapshot to a PNG.

    SNAPSHOT may be a run folder: its last complete snapshot."""
    from .plotting.figures import particle_panels

    out = _figure_path(out)
    s = _read_snapshot(snapshot)
    out = out or s.path.with_suffix(".png")
    particle_panels([s], out, str(s.path))
    click.echo(f"toystar: wrote {out}")


@main.command()
@click.argument("snapshot", type=click.Path(path_type=Path))
@click.option(
    "--field",
    default="rho",
    show_default=True,
    help="rho, pressure, u, speed, vx, vy, vz, h or body; alpha, divv, vsig, du or dalpha where the run's scheme "
    "wrote them.",
)
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False, path_type=Path), help="PNG to write.")
@click.option(
    "--project", "project", is_flag=False, flag_value="z", default=None, metavar="[x|y|z]",
    help="3D: column (projected) render along this axis (the default for 3D, along z).",
)  # fmt: skip
@click.option("--slice", "plane", default=None, metavar="AXIS=VALUE", help="3D: slice through a plane, e.g. z=0.0.")
@click.option("--resolution", type=int, default=512, show_default=True, help="Pixels along the longer side.")
@click.option("--extent", type=float, nargs=4, default=None, metavar="X0 X1 Y0 Y1", help="Region shown.")
@click.option("--log/--linear", "log", default=False, help="Colour scale (default linear).")
@click.option("--vmin", type=float, default=None, help="Bottom of the colour scale.")
@click.option("--vmax", type=float, default=None, help="Top of the colour scale.")
@click.option("--cmap", default="magma", show_default=True, help="A matplotlib colour map.")
@click.option("--normalise/--no-normalise", default=None, help="Shepard-normalise (default: on for all but rho).")
@click.option("--save-grid", type=click.Path(dir_okay=False, path_type=Path), help="Also write the grid (npz).")
@_guarded
def render(snapshot, field, out, project, plane, resolution, extent, log, vmin, vmax, cmap, normalise, save_grid):
    """Render a snapshot's field with the run's kernel: a 2D map, a 3D column
    density (--project, the default: along z) or slice (--slice), a 1D profile.

    SNAPSHOT may be a run folder: its last complete snapshot."""
    import matplotlib.pyplot as plt

    from .plotting.maps import render_figure
    from .rendering import render as render_field

    if cmap not in plt.colormaps():
        _fail(f"--cmap {cmap!r} is not a matplotlib colour map (e.g. magma, viridis, inferno)")
    if vmin is not None and vmax is not None and not vmin < vmax:
        _fail(f"--vmin {vmin:g} --vmax {vmax:g}: the bottom of the colour scale must be below its top")
    out = _figure_path(out)
    s = _read_snapshot(snapshot)
    try:
        r = render_field(s, field, resolution, extent, project=project, slice=plane, normalise=normalise)
    except ValueError as err:
        _fail(str(err))
    out = out or s.path.with_name(f"{s.path.stem}_{field}.png")
    render_figure(r, out, str(s.path), log=log, vmin=vmin, vmax=vmax, cmap=cmap)
    click.echo(f"toystar: wrote {out}")
    if r.reached == 0:
        click.echo(f"toystar: note: the render is empty: no particle's support meets {_view_of(r, s)}", err=True)
    if save_grid:
        r.save_npz(save_grid)
        click.echo(f"toystar: wrote {save_grid}")


def _view_of(r, s):
    """Where an empty render looked, against where the particles are."""
    span = ", ".join(f"{'xyz'[a]} from {s.pos[:, a].min():.3g} to {s.pos[:, a].max():.3g}" for a in range(s.dim))
    x0, x1, y0, y1 = r.extent
    a, b = r.axes
    where = f"{'xyz'[a]} in [{x0:.3g}, {x1:.3g}]" + (f", {'xyz'[b]} in [{y0:.3g}, {y1:.3g}]" if b is not None else "")
    plane = f"the plane {r.plane[len('slice ') :]} within " if r.kind == "slice" else ""
    return f"{plane}{where} (the particles: {span})"


@main.command()
@click.argument("snapshot", type=click.Path(path_type=Path))
@click.option("--to", "to", required=True, type=click.Choice(["csv", "splash"]), help="Format.")
@click.option("--out", "-o", "out", type=click.Path(dir_okay=False, path_type=Path), help="File to write.")
@_guarded
def export(snapshot, to, out):
    """Write a snapshot as CSV or in SPLASH's ascii format (splash -f ascii FILE).

    SNAPSHOT may be a run folder: its last complete snapshot."""
    from .exports import export as export_snapshot

    path = export_snapshot(_read_snapshot(snapshot), to, out)
    click.echo(f"toystar: wrote {path}")


@main.command("show-config")
@click.argument("run_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--set", "settings", multiple=True, metavar="KEY=VALUE", help="Replace a key, as toystar run --set.")
@_guarded
def show_config(run_file, settings):
    """Print RUN_FILE's resolved configuration (every key, defaults filled in)."""
    from .config import dumps_config

    cfg = load_config(run_file, _settings(settings))
    derived = {
        "scheme": cfg.scheme,
        "particles": cfg.n_particles,
        "total mass": cfg.total_mass,
        "h (starting, smallest)": cfg.resolved_h(),
        "gravity g": cfg.resolved_gravity(),
        "gamma": cfg.resolved_gamma(),
    }
    click.echo(f"# {run_file}, resolved by toystar {__version__}")
    for key, value in derived.items():
        click.echo(f"# {key}: {value:.10g}" if isinstance(value, float) else f"# {key}: {value}")
    click.echo(dumps_config(cfg), nl=False)


@main.command()
@click.option(
    "--out", "-o", "out", type=click.Path(dir_okay=False, path_type=Path), help="File to write (default: print)."
)
def reference(out):
    """The run-file reference (every key, default and allowed values) as Markdown."""
    from .io.output import atomic_write_text
    from .reference import markdown

    text = markdown()
    if out is None:
        click.echo(text, nl=False)
    else:
        atomic_write_text(out, text)
        click.echo(f"toystar: wrote {out}")


@main.command()
@click.argument("run_dir", type=click.Path(file_okay=False, path_type=Path))
@click.option(
    "--out", "-o", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
    help=".mp4 or .gif (a .png: one frame, see --frame)",
)  # fmt: skip
@click.option(
    "--render",
    "--field",
    "field",
    default=None,
    help="Render this field (rho, pressure, u, speed, ...; --field as in toystar render); default particles.",
)
@click.option(
    "--project", "project", is_flag=False, flag_value="z", default=None, metavar="[x|y|z]",
    help="3D: column render along this axis (the default for 3D renders, along z).",
)  # fmt: skip
@click.option("--slice", "plane", default=None, metavar="AXIS=VALUE", help="3D: slice through a plane, e.g. z=0.0.")
@click.option("--log/--linear", "log", default=False, help="Colour scale of a render (default linear).")
@click.option(
    "--fps", type=int, default=None,
    help="Frames per second, at most 120 (MP4) or 50 (GIF); default: about 6 s of movie, 5-30 fps.",
)  # fmt: skip
@click.option("--size", default="1280x720", show_default=True, help="Frame size WIDTHxHEIGHT in pixels (even).")
@click.option(
    "--frame", type=int, default=None,
    help="With --out FILE.png: this frame only (default the middle; negative: from the end).",
)  # fmt: skip
@_guarded
def animate(run_dir, out, field, project, plane, log, fps, size, frame):
    """A movie of a run, one frame per snapshot: MP4 (H.264) or GIF."""
    from .io.output import snapshot_paths
    from .plotting.movie import write_movie

    try:
        w, h = (int(v) for v in size.lower().split("x"))
    except ValueError:
        _fail(f"--size {size!r}: expected WIDTHxHEIGHT, e.g. 1280x720")
    if not Path(run_dir).is_dir():
        _fail(f"{run_dir}: no such run folder")
    try:
        path, frames, rate = write_movie(
            snapshot_paths(run_dir), out, field=field, project=project, plane=plane, log=log, fps=fps, size=(w, h),
            title=Path(run_dir).name, frame=frame, skipped=lambda err: click.echo(f"toystar: left out {err}", err=True),
            note=lambda text: click.echo(f"toystar: note: {text}", err=True),
        )  # fmt: skip
    except ValueError as err:
        _fail(str(err))
    click.echo(f"toystar: wrote {path} ({frames} frames at {rate} fps, {w}x{h})")


@main.command()
@click.argument("folder", type=click.Path(file_okay=False, path_type=Path))
@_guarded
def report(folder):
    """Write FOLDER/index.html: the page of a run, a study, a sweep or a validation folder."""
    from .report import report as write_report

    if not Path(folder).is_dir():
        _fail(f"{folder}: no such folder")
    click.echo(f"toystar: wrote {write_report(folder)}")


@main.command()
@click.argument("sweep_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "--out", "-o", "out", required=True, type=click.Path(file_okay=False, path_type=Path), help="Output folder."
)
@click.option(
    "--workers",
    type=int,
    default=None,
    help="Worker processes of a local cluster (default: the cores; at most the cores and the runs).",
)
@click.option("--scheduler", default=None, metavar="tcp://HOST:PORT", help="Run on this dask scheduler instead.")
@click.option("--overwrite", is_flag=True, help="Start afresh (default: skip finished runs, continue the others).")
@click.option(
    "--axis", "axes", multiple=True, metavar="KEY=[V1, V2, ...]",
    help="With a run file for SWEEP_FILE: sweep this key over these values (repeatable).",
)  # fmt: skip
@click.option("--zip", "zipped", is_flag=True, help="With --axis: pair the axes' values (default: every combination).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@_guarded
def sweep(sweep_file, out, workers, scheduler, overwrite, axes, zipped, quiet):
    """Run every combination of a sweep file's axes on dask.distributed.

    With --axis KEY=[V1, V2, ...], SWEEP_FILE is instead the base run file and
    the axes are given here: toystar sweep star.toml --axis n=[1.0, 1.5] --out DIR."""
    from .sweep import finished, load_sweep, run_sweep, sweep_of

    if workers is not None and scheduler is not None:
        _fail("give --workers (a local cluster) or --scheduler ADDRESS (an existing one), not both")
    if workers is not None and workers < 1:
        _fail(f"--workers {workers}: must be at least 1")
    if zipped and not axes:
        _fail('--zip pairs the values of --axis options; a sweep file says combine = "zip" itself')
    # every combination validated before a cluster starts
    plan = (
        sweep_of(sweep_file, _settings(axes, "--axis", once=True), "zip" if zipped else "product")
        if axes
        else load_sweep(sweep_file)
    )
    try:
        rows, _ = run_sweep(plan, out, workers, scheduler, overwrite, progress=not quiet, echo=click.echo)
    except KeyboardInterrupt:
        sys.exit(130)
    failed = [r["name"] for r in rows if not finished(r)]
    if failed:
        _fail(f"{len(failed)} of {len(rows)} runs did not finish: {', '.join(failed[:5])} (see {out / 'sweep.csv'})", 1)


@main.command()
@click.option("--quick", is_flag=True, help="Fewer and smaller runs (a few minutes).")
@click.option("--json", "as_json", is_flag=True, help="Print the cases as JSON.")
@click.option(
    "--out", "-o", "out", type=click.Path(file_okay=False, path_type=Path), default=None,
    help="Folder for validation.json, validation.md (the table) and one figure per group.",
)  # fmt: skip
@click.option("--group", "groups", multiple=True, help="Run only this group (repeatable): equilibria, modes, ...")
@click.option("--workers", type=int, default=None, help="Run the convergence series on a local dask cluster.")
@_guarded
def validate(quick, as_json, out, groups, workers):
    """Check toystar against exact solutions: equilibria, linear modes, Sod, collisions, energy order."""
    from .validation import GROUPS, run_suite

    unknown = [g for g in groups if g not in GROUPS]
    if unknown:
        raise click.BadParameter(f"{unknown[0]!r}; allowed: {', '.join(GROUPS)}", param_hint="--group")
    if workers is not None and workers < 1:
        _fail(f"--workers {workers}: must be at least 1")
    ok, cases = run_suite(
        quick=quick, out=out, echo=(lambda *a: None) if as_json else click.echo, groups=groups or None,
        workers=workers,
    )  # fmt: skip
    if as_json:
        from .validation import _json_default

        click.echo(json.dumps([c.as_dict() for c in cases], default=_json_default))
    elif out is not None:
        from .report import validation_report

        validation_report(out)
        click.echo(f"toystar: wrote {out / 'validation.json'}, {out / 'validation.md'} and {out / 'index.html'}")
    sys.exit(0 if ok else 1)


@main.command()
@click.option("--case", default=None, type=click.Choice(sorted(CASES)), help="One case (default: the standard table).")
@click.option("--n", "n", type=click.IntRange(min=1), default=None, help="Particles of that case.")
@click.option("--threads", type=click.IntRange(min=1), default=None, help="Threads of that case.")
@click.option("--kernel", default=None, type=click.Choice(list(KERNELS)), help="Kernel of that case (default cubic).")
@click.option("--repeats", type=click.IntRange(min=1), default=5, help="Timed steps after the warm-up.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON line per case.")
@click.option("--large", is_flag=True, help="Add N = 4e6 to the standard table.")
@_guarded
def bench(case, n, threads, kernel, repeats, as_json, large):
    """Time full SPH steps; prints a table, or JSON lines with --json."""
    from .bench import bench_case, print_table, run_in_subprocess, standard_cases

    if case is not None:
        if large:
            _fail("--large adds N = 4e6 to the standard table; with --case give --n")
        cases, timer = [(case, n or 100_000, threads or 1, kernel or "cubic")], bench_case
    else:
        given = [f"--{k} {v}" for k, v in (("n", n), ("threads", threads), ("kernel", kernel)) if v is not None]
        if given:
            verb = "applies" if len(given) == 1 else "apply"
            _fail(f"{', '.join(given)}: {verb} to one case; give --case too (the standard table has its own)")
        cases, timer = standard_cases(large), run_in_subprocess
    results = []
    for c in cases:
        r = timer(*c, repeats=repeats)
        results.append(r)
        if as_json:
            click.echo(json.dumps(r))
    if not as_json:
        print_table(results, click.echo)


if __name__ == "__main__":
    main()
