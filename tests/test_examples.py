"""Every script in examples/ runs (--quick) and does what it says."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name, out):
    res = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--out", str(out), "--quick"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout


def test_every_example_is_tested():
    assert {p.name for p in EXAMPLES.glob("*.py")} == {
        "toy_star_profile.py",
        "own_initial_conditions.py",
        "collision_movie.py",
    }


def test_toy_star_profile(tmp_path):
    out = run_example("toy_star_profile.py", tmp_path)
    error = float(re.search(r"L1 density error ([\d.]+)", out).group(1))
    assert error < 0.03  # 400 particles, relaxed for t = 2 (0.0166 measured; 0.0161 with the quintic)
    assert Image.open(tmp_path / "profile.png").size[0] >= 600


def test_own_initial_conditions(tmp_path):
    out = run_example("own_initial_conditions.py", tmp_path)
    drift = float(re.search(r"energy drift ([\d.e+-]+)", out).group(1))
    assert drift < 1e-3
    lz0, lz1 = (float(v) for v in re.search(r"Lz ([\d.-]+) -> ([\d.-]+)", out).groups())
    assert lz1 == pytest.approx(lz0, rel=1e-9)  # pair forces conserve angular momentum; no gravity torque
    assert (tmp_path / "sunflower.h5").exists() and (tmp_path / "run" / "run.toml").exists()


def test_collision_movie(tmp_path):
    out = run_example("collision_movie.py", tmp_path)
    frames = int(re.search(r"(\d+) frames", out).group(1))
    gif = Image.open(tmp_path / "collision.gif")
    assert gif.n_frames == frames >= 6
