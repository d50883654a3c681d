"""The benchmarks' own checks: benchmarks/pair_floor.py's C pair terms do
toystar's arithmetic, over the exact pairs; each kernel's sound limit
(benchmarks/sound_limit.py) parts the stable steps from the unstable ones."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

BENCHMARKS = Path(__file__).resolve().parent.parent / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))
import pair_floor  # noqa: E402
import sound_limit  # noqa: E402


def test_pair_list_is_every_pair_within_the_larger_support():
    """pairs_of against all pairs (an N x N oracle): r < 2 max(h_i, h_j), each once, j > i."""
    rng = np.random.default_rng(3)
    n = 600
    x, y = rng.random(n), rng.random(n)
    h = 0.02 * (1.0 + rng.random(n))
    off, pj = pair_floor.pairs_of(x, y, h)
    r = np.hypot(x[:, None] - x[None, :], y[:, None] - y[None, :])
    i, j = np.nonzero(np.triu(r < 2.0 * np.maximum(h[:, None], h[None, :]), k=1))
    assert np.array_equal(off, np.concatenate([[0], np.cumsum(np.bincount(i, minlength=n))]))
    assert np.array_equal(pj, j)  # (np.nonzero's order: by i, then j)


@pytest.mark.skipif(shutil.which("gcc") is None, reason="pair_floor.c needs gcc")
def test_c_pair_terms_match_toystar(tmp_path):
    """disc2d-full at N = 3000: C's rho, a_x and du/dt, pair once, and rho
    and a_x of the gather form equal toystar's to 1e-10 of their largest
    value (round-off: about 1e-15 measured)."""
    out = tmp_path / "floor.json"
    cmd = [sys.executable, str(BENCHMARKS / "pair_floor.py"), "--n", "3000", "--repeats", "1", "--out", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    result = json.loads(out.read_text())
    assert set(result["max_relative_difference"]) == {"rho", "ax", "du", "rho_gather", "ax_gather"}
    assert max(result["max_relative_difference"].values()) < 1e-10
    assert 6.0 < result["pairs_per_particle"] < 12.0  # (8.7 at 1e6: h = 1.2 spacings, eta = 1.2)


def test_jit_against_refuses_a_folder_without_toystar(tmp_path):
    # benchmarks/jit.py --against SRC times another checkout's cold start:
    # a folder that holds no toystar package is refused before any run
    cmd = [sys.executable, str(BENCHMARKS / "jit.py"), "--against", str(tmp_path)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert res.returncode == 2 and "no toystar package there" in res.stderr and not res.stdout


@pytest.mark.parametrize("dim,n,stable_within,past", [(1, 200, 0.05, 1.5), (2, 1000, 0.02, 1.2)])
@pytest.mark.parametrize("kernel", ["cubic", "gaussian", "quintic", "wendland_c2", "wendland_c4", "wendland_c6"])
def test_each_kernels_sound_limit_parts_stable_steps_from_unstable_ones(kernel, dim, n, stable_within, past):
    """The undamped report star to t = 16: at 0.8 of the kernel's
    sound_limit the energy holds (2D: to 2%, measured 0.3-1.1%; 1D, N = 200:
    to 5%, measured 0.3-2.0%), and past it (2D: at 1.2 of it, measured
    +156% to +646%; 1D, whose limits are set low for the N and random
    starts they vary with: at 1.5 of it) it grows by more than half, so a blow-up past the limit
    is blamed on dt and one within it is not. (3D holds 0.1 further than
    2D, whose limits it keeps.)"""
    from toystar.kernels import get_kernel

    c = get_kernel(kernel).sound_limit[dim - 1]
    errors, _, _ = sound_limit.energy_errors(kernel, [0.8 * c, past * c], n=n, dim=dim)
    stable, unstable = errors[0.8 * c], errors[past * c]
    assert isinstance(stable, float) and stable < stable_within, errors
    assert isinstance(unstable, str) or unstable > 0.5, errors
