"""The report's study end to end, the README's pointer to the key reference, swiftsimio interop."""

import json
from pathlib import Path

import numpy as np
import pytest

from toystar.config import Body, RunConfig
from toystar.io.output import snapshot_paths
from toystar.io.snapshot import read_snapshot
from toystar.study import run_study

# one worker under pytest-xdist for the module's shared fixture (Makefile: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("study")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed")
    run_study("seed", out, progress=False, log=lambda *a: None)
    return out


def test_summary_lists_the_seven_runs(study):
    summary = json.loads((study / "summary.json").read_text())
    runs = summary["runs"]
    assert [r["name"] for r in runs] == [f"run{i}" for i in range(1, 8)]
    assert [r["n_particles"] for r in runs] == [100] * 5 + [800, 500]
    assert [r["kernel"] for r in runs] == ["gaussian"] * 4 + ["cubic"] + ["gaussian"] * 2
    for r in runs:
        assert r["wall_seconds"] > 0 and r["steps"] > 0
    with_l1 = [r["name"] for r in runs if "l1_density_error" in r]
    assert with_l1 == ["run4", "run5"]
    # tolerance justified in tests/test_simulation.py (L1_TOLERANCE_N100)
    assert all(r["l1_density_error"] < 0.025 for r in runs if "l1_density_error" in r)


def test_each_run_has_its_figures(study):
    for i in range(1, 8):
        figs = study / f"run{i}" / "figures"
        assert (figs / "particles.png").stat().st_size > 5000
        assert (figs / "animation.gif").stat().st_size > 5000
        assert (figs / "movie.mp4").stat().st_size > 5000
    for i in (4, 5):
        assert (study / f"run{i}" / "figures" / "density_profile.png").exists()
    assert (study / "figure4.png").stat().st_size > 5000


def test_collision_keeps_bodies_apart_in_run7(study):
    # the report's point: no mixing; the small star stays on the +x side
    s = read_snapshot(snapshot_paths(study / "run7")[-1])
    small = s.body == 1
    assert s.pos[small, 0].mean() > s.pos[~small, 0].mean() + 0.3


def test_readme_points_to_the_generated_key_reference():
    text = (ROOT / "README.md").read_text()
    assert "[docs/run-file.md](docs/run-file.md)" in text
    reference = (ROOT / "docs" / "run-file.md").read_text()
    for key in set(RunConfig.model_fields) | set(Body.model_fields):
        assert f"| `{key}` |" in reference


def test_swiftsimio_reads_a_2d_snapshot(study):
    sw = pytest.importorskip("swiftsimio")
    path = snapshot_paths(study / "run7")[-1]
    s = read_snapshot(path)
    data = sw.load(str(path))
    assert data.metadata.dimension == 2
    assert data.metadata.n_gas == 500
    np.testing.assert_allclose(np.asarray(data.gas.densities), s.rho)
    np.testing.assert_allclose(np.asarray(data.gas.masses), s.mass)
    np.testing.assert_array_equal(np.asarray(data.gas.body_ids), s.body)


def test_run6_collision_merges_and_settles(study):
    # with the stability change (dt = 0.04 / 1.5) the merged star comes to rest:
    # measured kinetic energy 2.5e-7 at t = 24 (with the report's dt = 0.04: 22)
    from toystar.io.output import read_diagnostics

    rows = read_diagnostics(study / "run6")
    assert rows[-1]["time"] == pytest.approx(24.0)
    assert rows[-1]["kinetic"] < 1e-5 * max(r["kinetic"] for r in rows)
    s = read_snapshot(snapshot_paths(study / "run6")[-1])
    centres = [(s.mass[s.body == b, None] * s.pos[s.body == b]).sum(0) / s.mass[s.body == b].sum() for b in (0, 1)]
    assert np.linalg.norm(centres[0] - centres[1]) < 0.02  # one star, both bodies mixed through it


def test_seed_plus_pairs_report_physics_with_full_physics(tmp_path):
    # every seed-plus file parses; each "_plus" run differs from its partner
    # by the physics keys only, and a few steps of each run (smoke test)
    from toystar.config import load_config
    from toystar.plotting.figures import comparison
    from toystar.runner import start_run
    from toystar.studies import study_files, study_pairs

    configs = {Path(str(f)).stem: load_config(f) for f in study_files("seed-plus")}
    assert sorted(configs) == sorted(n for pair in study_pairs("seed-plus") for n in pair)
    for a, b in study_pairs("seed-plus"):
        report, full = configs[a], configs[b]
        assert report.scheme == "report" and full.scheme == "standard"
        assert full.adaptive_h and full.viscosity_switch == "cullen_dehnen" and full.eos == "adiabatic" and full.timed
        assert [x.model_dump() for x in report.body] == [x.model_dump() for x in full.body]
        assert (report.damping, report.resolved_gravity()) == (full.damping, full.resolved_gravity())
        short_a = report.model_copy(update={"steps": 4, "output_every": 2})
        short_b = full.model_copy(update={"t_end": 4 * short_a.dt, "output_interval": 2 * short_a.dt})
        start_run(short_a, tmp_path / a, progress=False)
        start_run(short_b, tmp_path / b, progress=False)
        comparison(snapshot_paths(tmp_path / a), snapshot_paths(tmp_path / b), tmp_path / f"{a}.png", (a, b))
        assert (tmp_path / f"{a}.png").stat().st_size > 5000


def test_study_page_loads_in_a_browser(study, tmp_path):
    """toystar study writes index.html; headless Chromium loads every image
    and every movie of it with no failed request, and nothing leaves the folder."""
    from browser import open_page

    page = study / "index.html"
    text = page.read_text()
    assert "http://" not in text and "https://" not in text  # self-contained
    images, videos, failed = open_page(page, tmp_path / "study.png")
    assert failed == []
    assert len(images) >= 15 and all(images.values()), images
    assert len(videos) == 7 and all(v["duration"] > 3.0 and v["width"] >= 1280 for v in videos), videos
    assert (tmp_path / "study.png").stat().st_size > 10_000
    for r in json.loads((study / "summary.json").read_text())["runs"]:
        assert f'id="{r["name"]}"' in text and f"{r['name']}/figures/movie.mp4" in text


def test_study_on_the_dask_executor_equals_the_study_run_in_turn(study, tmp_path):
    """toystar study --workers 2: the same runs as tasks of a LocalCluster
    (1 thread each): the same steps and end times, and the summary's
    thermal energies and L1 errors within 1% of the sequential study's
    (2 threads). Not bit for bit, yet: fresh-clone CI runs found worker and
    pytest-process results apart (1 ulp in run 1, 2e-5 in a final thermal
    energy), which a local run does not reproduce (issue 10)."""
    summary = run_study("seed", tmp_path, progress=False, make_figures=False, log=lambda *a: None, workers=2)
    before = {r["name"]: r for r in json.loads((study / "summary.json").read_text())["runs"]}
    assert [r["name"] for r in summary["runs"]] == [f"run{i}" for i in range(1, 8)]
    for r in summary["runs"]:
        ref = before[r["name"]]
        assert r["steps"] == ref["steps"] and r["t_end"] == ref["t_end"]
        assert np.allclose(r["thermal_energy"], ref["thermal_energy"], rtol=1e-2)
        if "l1_density_error" in ref:
            assert r["l1_density_error"] == pytest.approx(ref["l1_density_error"], rel=1e-2)
        final = read_snapshot(snapshot_paths(tmp_path / r["name"])[-1])
        assert final.step == ref["steps"] and np.all(np.isfinite(final.pos))
