"""The validation suite's machinery: cases, validation.json, the table, figures, the CLI."""

import json
import subprocess
import sys

import pytest

from toystar.validation import GROUPS, PLANS, Case, collision_cases, markdown_table, mode_tolerance, run_suite

KEYS = {"name", "measured", "exact", "error", "tolerance", "passed", "reason"}


def test_suite_writes_json_table_and_figure(tmp_path):
    # the energy group: second order in dt (measured 2.00)
    ok, cases = run_suite(quick=True, out=tmp_path, echo=lambda *a: None, groups=["energy"])
    doc = json.loads((tmp_path / "validation.json").read_text())
    assert ok and doc["passed"] and len(doc["cases"]) == len(cases) == 1
    assert KEYS <= set(doc["cases"][0])
    assert doc["cases"][0]["exact"] == 2.0 and abs(doc["cases"][0]["measured"] - 2.0) < 0.4
    assert (tmp_path / doc["cases"][0]["plot"]).stat().st_size > 1000
    table = (tmp_path / "validation.md").read_text()
    assert "| leapfrog energy error" in table and "| yes |" in table
    # the page: the case with its tolerance, and its figure, loaded by a browser
    from toystar.report import validation_report

    page = validation_report(tmp_path)
    text = page.read_text()
    assert "leapfrog energy error" in text and "1 of 1 cases pass" in text
    assert f'<td class="">dt^{doc["cases"][0]["order"]:.3g}</td>' in text  # (the order, as the power law)
    from browser import open_page

    images, videos, failed = open_page(page, tmp_path / "validation_page.png")
    assert failed == [] and images == {doc["cases"][0]["plot"]: True}


def test_table_marks_failures_and_says_orders_as_power_laws():
    cases = [
        Case("a", 1.0, 0.0, 1.0, 0.5, False, "r", "g"),
        Case("b", 0.1, 0.0, 0.1, 0.5, True, "r", "g", order=-0.912),
        Case("c", 0.1, 0.0, 0.1, 0.5, True, "r", "energy", order=2.0),
    ]
    lines = markdown_table(cases).splitlines()
    assert "| error ∝ |" in lines[0] and "**no**" in lines[2] and "|  | **no** |" in lines[2]
    assert "| N^-0.912 | yes |" in lines[3] and "| dt^2 | yes |" in lines[4]


def test_collision_cases_pass_each_with_its_error_within_its_tolerance():
    # every case reads one way: passed, error <= tolerance (the shock
    # heating's error is the inverse of its heating factor, measured 3.62)
    cases, _ = collision_cases(PLANS["quick"])
    assert len(cases) == 4 and all(c.passed for c in cases)
    for c in cases:
        assert c.error <= c.tolerance, (c.name, c.error, c.tolerance)


def test_mode_tolerances_grow_with_the_mode_and_are_tight_for_the_exact_ones():
    assert mode_tolerance(1, 0, 2) == mode_tolerance(0, 1, 3) == 0.001
    assert mode_tolerance(2, 2, 2) > mode_tolerance(2, 0, 2) > 0.001


@pytest.mark.parametrize("args,code,message", [(["--group", "nope"], 2, "allowed: equilibria")])
def test_cli_refuses_unknown_groups(args, code, message):
    r = subprocess.run([sys.executable, "-m", "toystar.cli", "validate", *args], capture_output=True, text=True)
    assert r.returncode == code and message in r.stderr


def test_cli_writes_the_folder(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "validate", "--quick", "--group", "energy", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0 and "PASS" in r.stdout
    assert (tmp_path / "validation.json").exists() and (tmp_path / "energy.png").exists()
    assert set(GROUPS) >= {"equilibria", "modes", "kernels", "sod", "collision", "energy"}


def test_convergence_series_on_the_dask_executor_equal_the_in_process_ones():
    """toystar validate --workers: the Sod series' runs as tasks of a
    LocalCluster give the same numbers, bit for bit, as in this process."""
    _, here = run_suite(quick=True, echo=lambda *a: None, groups=["sod"])
    _, there = run_suite(quick=True, echo=lambda *a: None, groups=["sod"], workers=2)
    assert [c.name for c in here] == [c.name for c in there]
    for a, b in zip(here, there, strict=True):
        assert a.measured == b.measured and a.details == b.details and b.passed
