"""The generated run-file reference and toystar show-config."""

import tomllib
from pathlib import Path

from click.testing import CliRunner

from toystar.cli import main
from toystar.config import Body, RunConfig, loads_config
from toystar.reference import markdown

DOC = Path(__file__).resolve().parent.parent / "docs" / "run-file.md"


def test_reference_is_up_to_date():
    assert DOC.read_text() == markdown(), "docs/run-file.md is stale: run `toystar reference --out docs/run-file.md`"


def test_every_key_is_documented_with_allowed_values():
    text = markdown()
    for model in (RunConfig, Body):
        for name, field in model.model_fields.items():
            assert field.description, f"{model.__name__}.{name} has no description"
            row = next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))
            assert row.split("|")[4].strip() not in ("", "any"), f"{name}: no allowed values in {row}"


def test_show_config_prints_the_resolved_configuration(tmp_path):
    run = tmp_path / "r.toml"
    run.write_text('dim = 3\nsmoothing_length = "adaptive"\n[[body]]\nn_particles = 100\n')
    res = CliRunner().invoke(main, ["show-config", str(run)])
    assert res.exit_code == 0, res.output
    cfg = loads_config(run.read_text())
    shown = loads_config(res.output)
    assert shown.model_dump() == cfg.model_dump()
    data = tomllib.loads(res.output)
    assert data["kernel"] == "cubic" and data["eta"] == 1.2 and data["body"][0]["radius"] == 0.75  # defaults filled
    assert "# scheme: standard" in res.output and "# particles: 100" in res.output
    bad = tmp_path / "bad.toml"
    bad.write_text("dim = 4\n")
    res = CliRunner().invoke(main, ["show-config", str(bad)])
    assert res.exit_code == 2 and "dim" in res.output
