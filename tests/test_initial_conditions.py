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


def _neighbour_shells(x, inner, k):
    from scipy.spatial import cKDTree

    d, _ = cKDTree(x).query(x[inner], k=k + 2)
    s = d[:, 1].min()
    return s, (d[:, 1:] < s * (1 + 1e-9)).sum(1), d[:, 1].max()


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_hexagonal_ball_has_the_close_packed_neighbours_and_the_mean_density(dim):
    # interior points: 2 (1D), 6 (2D triangular) or 12 (3D hexagonal close
    # packing) nearest neighbours, all at the spacing s with s^d c_d = V / n
    n = {1: 101, 2: 2000, 3: 4000}[dim]
    cfg = parse_config({"dim": dim, "body": [{"n_particles": n, "lattice": "hexagonal", "radius": 0.75}]})
    p = make_bodies(cfg.body, dim, 0, 0.1)
    x = p.pos[:, :dim]
    assert p.n == n and len(np.unique(x, axis=0)) == n
    inner = np.linalg.norm(x, axis=1) < 0.5
    s, count, farthest = _neighbour_shells(x, inner, {1: 2, 2: 6, 3: 12}[dim])
    assert np.all(count == {1: 2, 2: 6, 3: 12}[dim]) and farthest == pytest.approx(s, rel=1e-9)
    volume = {1: 1.5, 2: np.pi * 0.75**2, 3: 4 / 3 * np.pi * 0.75**3}[dim]
    cell = {1: 1.0, 2: np.sqrt(3) / 2, 3: 1 / np.sqrt(2)}[dim]
    assert s**dim * cell == pytest.approx(volume / n, rel=1e-9)


@pytest.mark.parametrize("dim", [2, 3])
def test_hexagonal_box_fills_the_box_and_is_close_packed_when_the_box_fits(dim):
    # a box whose sides are whole numbers of the lattice's row and layer steps
    steps = np.array([1.0, np.sqrt(3) / 2, np.sqrt(2 / 3)][:dim]) * 0.1
    counts = [12, 10, 8][:dim]
    upper = list(steps * counts)
    body = {"n_particles": int(np.prod(counts)), "shape": "box", "lower": [0.0] * dim, "upper": upper}
    cfg = parse_config({"dim": dim, "gravity": 0.0, "body": [{**body, "lattice": "hexagonal"}]})
    p = make_bodies(cfg.body, dim, 0, 0.1)
    x = p.pos[:, :dim]
    assert p.n == np.prod(counts) and np.all(x > 0) and np.all(x < np.array(upper))
    inner = np.all((x > 0.25 * np.array(upper)) & (x < 0.75 * np.array(upper)), axis=1)
    s, count, _ = _neighbour_shells(x, inner, {2: 6, 3: 12}[dim])
    assert s == pytest.approx(0.1, rel=1e-9) and np.all(count == {2: 6, 3: 12}[dim])
    bad = {**body, "n_particles": int(np.prod(counts)) + 7, "lattice": "hexagonal"}
    with pytest.raises(Exception, match="does not fill a hexagonal lattice"):
        parse_config({"dim": dim, "gravity": 0.0, "body": [bad]})
