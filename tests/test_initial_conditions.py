"""Initial conditions: boxes and balls, random and on a cubic lattice."""

import numpy as np
import pytest

from toystar.config import parse_config
from toystar.initial_conditions import make_bodies


@pytest.mark.parametrize("dim,n", [(1, 50), (2, 200), (3, 144)])
def test_box_lattice_fills_the_box_with_equal_spacing(dim, n):
    lower, upper = [-1.0, 0.0, 0.0][:dim], [0.0, 0.5, 0.25][:dim]
    if dim == 3:
        upper = [1.0, 0.5, 0.5]
        n = 16 * 4 * 4  # a full lattice of this box (spacing 0.125)
    body = {"n_particles": n, "shape": "box", "lower": lower, "upper": upper, "lattice": "cubic"}
    cfg = parse_config({"dim": dim, "gravity": 0.0, "body": [body]})
    p = make_bodies(cfg.body, dim, 0, 0.1)
    assert p.n == n
    x = p.pos[:, :dim]
    assert np.all(x > np.array(lower)) and np.all(x < np.array(upper))
    for a in range(dim):  # cell centres: spacing L / count, half a spacing from each face
        values = np.unique(np.round(x[:, a], 12))
        steps = np.diff(values)
        assert np.allclose(steps, steps[0], rtol=1e-9)
        assert values[0] - lower[a] == pytest.approx(0.5 * steps[0]) if len(values) > 1 else True


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_ball_lattice_holds_n_points_inside_the_ball(dim):
    n = {1: 41, 2: 300, 3: 500}[dim]
    cfg = parse_config({"dim": dim, "body": [{"n_particles": n, "lattice": "cubic", "radius": 0.75}]})
    p = make_bodies(cfg.body, dim, 0, 0.1)
    r = np.linalg.norm(p.pos, axis=1)
    assert p.n == n and len(np.unique(p.pos, axis=0)) == n
    # the lattice has the body's mean spacing, so n points reach about R
    assert 0.85 * 0.75 < r.max() < 1.1 * 0.75
