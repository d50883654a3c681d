"""SPH rendering (toystar.rendering): against uniform densities, mass
conservation, brute-force sums and sarracen's renders of the same particles."""

import math

import numba
import numpy as np
import pytest
from click.testing import CliRunner
from scipy import integrate

from conftest import make_config
from toystar import rendering as R
from toystar.cli import main
from toystar.config import dumps_config
from toystar.io.snapshot import Snapshot
from toystar.kernels import KERNELS, get_kernel


def snapshot(pos, mass, h, rho=None, dim=2, kernel="cubic", vel=None, body=None):
    """A Snapshot of the given particles (rho: the lattice's own, given)."""
    n = len(mass)
    p = np.zeros((n, 3))
    p[:, : pos.shape[1]] = pos
    cfg = make_config(dim=dim, kernel=kernel)
    return Snapshot(
        time=0.0, step=0, dim=dim, pos=p, vel=np.zeros((n, 3)) if vel is None else vel, mass=np.asarray(mass, float),
        ids=np.arange(1, n + 1), rho=np.ones(n) if rho is None else rho, pressure=np.ones(n), h=np.asarray(h, float),
        body=np.zeros(n, dtype=np.int64) if body is None else body, acc=None, config_toml=dumps_config(cfg),
    )  # fmt: skip


def lattice(dim, n_side, spacing=1.0):
    """A cubic lattice of n_side^dim points centred on the origin."""
    axis = (np.arange(n_side) - 0.5 * (n_side - 1)) * spacing
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    return np.column_stack([g.ravel() for g in grids])


def random_star(dim, n, rng, kernel="cubic"):
    pos = rng.normal(0.0, 0.3, (n, dim))
    h = 0.05 + 0.05 * rng.random(n)
    return snapshot(pos, np.full(n, 2.0 / n), h, rho=0.5 + rng.random(n), dim=dim, kernel=kernel)


def test_uniform_lattice_renders_to_its_density():
    """Interior pixels of a uniform square lattice, h = 1.3 spacings: the
    map equals m / spacing^2 within 0.5% (the SPH sum on a lattice), a 3D
    column density equals m / spacing^2 times the thickness within 0.5%, and a
    slice m / spacing^3."""
    dx = 0.01
    pos = lattice(2, 80, dx)
    s = snapshot(pos, np.full(len(pos), 1e-4), np.full(len(pos), 1.3 * dx))
    r = R.render(s, "rho", 200, extent=(-0.2, 0.2, -0.2, 0.2))
    assert np.allclose(r.grid, 1e-4 / dx**2, rtol=5e-3)
    pos3 = lattice(3, 30, dx)
    s3 = snapshot(pos3, np.full(len(pos3), 1e-6), np.full(len(pos3), 1.3 * dx), dim=3)
    col = R.render(s3, "rho", 100, extent=(-0.05, 0.05, -0.05, 0.05), project="z")
    assert np.allclose(col.grid, 1e-6 / dx**2 * 30, rtol=5e-3)
    sl = R.render(s3, "rho", 100, extent=(-0.05, 0.05, -0.05, 0.05), slice="z=0.0")
    assert np.allclose(sl.grid, 1e-6 / dx**3, rtol=5e-3)


@pytest.mark.parametrize("resolution", [8, 64, 400])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_density_render_integrates_to_the_total_mass(dim, resolution, rng):
    """The 2D map, the 3D column density and the 1D profile hold the particles'
    mass to round-off while supports span fewer than EXACT_BELOW pixels
    (pixels larger or smaller than h), and within 2e-6 (the midpoint rule)
    when some span more (resolution 400)."""
    s = random_star(dim, 3000, rng)
    r = R.render(s, "rho", resolution, project="z" if dim == 3 else None)
    assert r.integral() == pytest.approx(2.0, rel=1e-9 if resolution < 400 else 2e-6)


def test_unconserved_render_is_the_plain_sph_sum(rng):
    """conserve=False, pixels much smaller than h: equal to the brute-force
    sum_j m_j W(|X - r_j|, h_j) at the pixel centres (1e-6, the table)."""
    s = random_star(2, 200, rng)
    r = R.render(s, "rho", 40, extent=(-0.4, 0.4, -0.3, 0.3), conserve=False)
    ny, nx = r.grid.shape
    x0, x1, y0, y1 = r.extent
    xc = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    yc = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    X, Y = np.meshgrid(xc, yc)
    kern = get_kernel("cubic")
    d = np.hypot(X[..., None] - s.pos[:, 0], Y[..., None] - s.pos[:, 1])
    brute = (s.mass * kern.w_numpy(d, s.h, 2)).sum(axis=-1)
    assert np.abs(r.grid - brute).max() <= 1e-6 * brute.max()


@pytest.mark.parametrize("name", [k for k, v in KERNELS.items() if v.support is not None])
def test_column_kernel_is_the_line_integral_and_normalised(name):
    """F(Q) against scipy's quad of the 3D kernel along a line (1e-9), and
    int F d^2Q = 1 (1e-5)."""
    kern = get_kernel(name)
    rad = kern.support
    for big_q in (0.0, 0.3, 0.99, 1.5, 2.2):
        if big_q >= rad:
            continue
        z_max = math.sqrt(rad**2 - big_q**2)
        knots = [math.sqrt(k**2 - big_q**2) for k in (1, 2) if big_q < k < rad]
        ref = 2.0 * integrate.quad(
            lambda z, b=big_q: kern.w_numpy(math.sqrt(b**2 + z * z), 1.0, 3), 0.0, z_max, points=knots or None,
            epsabs=1e-15, epsrel=1e-13, limit=500,
        )[0]  # fmt: skip
        assert R.column_shape(kern, rad, big_q)[0] == pytest.approx(ref, rel=1e-9, abs=1e-12)
    q = np.linspace(0.0, rad, 4001)
    assert np.trapezoid(2 * math.pi * q * R.column_shape(kern, rad, q), q) == pytest.approx(1.0, abs=1e-5)


def test_shepard_normalised_constant_field_is_exact(rng):
    """normalise: a constant field renders to the constant wherever a particle reaches."""
    s = random_star(2, 2000, rng)
    s.pressure = np.full(2000, 3.5)
    r = R.render(s, "pressure", 100)
    covered = r.grid != 0.0
    assert covered.mean() > 0.3
    assert np.allclose(r.grid[covered], 3.5, rtol=1e-12)


@pytest.mark.parametrize("view", ["profile", "map", "column", "slice"])
@pytest.mark.parametrize("value", [-3.5, 3.5])
def test_a_constant_signed_field_renders_to_the_constant(view, value, rng):
    """A constant velocity renders to itself wherever a particle reaches, in
    every view, of either sign (a negative weight once read as a point
    deposit's mark: a column of vx = -0.5 gave 1e22)."""
    dim = {"profile": 1, "map": 2}.get(view, 3)
    s = random_star(dim, 2000, rng)
    s.vel[:, 0] = value
    r = R.render(s, "vx", 64, slice="z=0.0" if view == "slice" else None)
    covered = r.grid != 0.0
    assert covered.mean() > 0.2
    assert np.allclose(r.grid[covered], value, rtol=1e-12)
    # the pixels no particle covers are known, and drawn blank (NaN)
    assert np.array_equal(r.covered, covered) and np.isnan(r.shown()[~covered]).all()
    assert R.render(s, "rho", 64, slice="z=0.0" if view == "slice" else None).covered is None


def test_a_signed_field_is_the_plain_sph_sum(rng):
    """conserve=False, normalise=False, a field of both signs: equal to the
    brute-force sum_j (m_j / rho_j) v_j W(|X - r_j|, h_j) (2e-6 of the sum of
    the terms' sizes, the table)."""
    s = random_star(2, 200, rng)
    s.vel[:, 0] = s.pos[:, 0] - 0.05
    r = R.render(s, "vx", 40, extent=(-0.4, 0.4, -0.3, 0.3), conserve=False, normalise=False)
    ny, nx = r.grid.shape
    x0, x1, y0, y1 = r.extent
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx, y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny)
    d = np.hypot(X[..., None] - s.pos[:, 0], Y[..., None] - s.pos[:, 1])
    terms = s.mass / s.rho * s.vel[:, 0] * get_kernel("cubic").w_numpy(d, s.h, 2)
    brute = terms.sum(axis=-1)
    assert brute.min() < -0.1 * brute.max() < 0.0
    # (the table's error, about 1e-6 of each term: bounded by the sum of |terms|)
    assert (np.abs(r.grid - brute) <= 2e-6 * np.abs(terms).sum(axis=-1) + 1e-300).all()


def test_the_schemes_fields_render_where_the_snapshot_holds_them(rng):
    """alpha, divv, ... (a snapshot's ``extra``, written by the standard
    scheme) render as the other fields do: a signed div v is the plain SPH
    sum of its values, a constant alpha renders to itself (Shepard); the
    names of the snapshot's own fields are aliases; a snapshot without the
    field is refused, naming what its scheme wrote."""
    s = random_star(2, 200, rng)
    divv = s.pos[:, 0] - 0.05
    s.extra = {"divv": divv, "alpha": np.full(200, 0.7)}
    r = R.render(s, "divv", 40, extent=(-0.4, 0.4, -0.3, 0.3), conserve=False, normalise=False)
    ny, nx = r.grid.shape
    x0, x1, y0, y1 = r.extent
    X, Y = np.meshgrid(x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx, y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny)
    d = np.hypot(X[..., None] - s.pos[:, 0], Y[..., None] - s.pos[:, 1])
    terms = s.mass / s.rho * divv * get_kernel("cubic").w_numpy(d, s.h, 2)
    assert (np.abs(r.grid - terms.sum(axis=-1)) <= 2e-6 * np.abs(terms).sum(axis=-1) + 1e-300).all()
    assert r.units == R.units_label(0, 0, -1) and "velocity divergence" in r.label
    a = R.render(s, "alpha", 40)
    assert np.abs(a.grid[a.covered] - 0.7).max() < 1e-12 and a.units == "1"
    np.testing.assert_array_equal(R.render(s, "density", 40).grid, R.render(s, "rho", 40).grid)
    assert R.render(s, "velocity_divergence", 40).field == "divv"
    with pytest.raises(ValueError, match=r"this snapshot has no vsig \(its run's scheme wrote: alpha, divv\)"):
        R.render(s, "vsig", 40)
    s.extra = None
    with pytest.raises(ValueError, match=r"no alpha \(its run's scheme wrote: none\)"):
        R.render(s, "alpha", 40)
    with pytest.raises(ValueError, match="not renderable; allowed: rho, .* alpha, divv"):
        R.render(s, "temperature", 40)


def test_render_does_not_depend_on_the_thread_count(rng):
    s = random_star(3, 5000, rng)
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = R.render(s, "rho", 96, project="x").grid
        numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
        many = R.render(s, "rho", 96, project="x").grid
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(one, many)


def _sarracen_frame(s):
    import pandas as pd
    import sarracen

    cols = {"x": s.pos[:, 0], "y": s.pos[:, 1], "m": s.mass, "h": s.h, "rho": s.rho}
    if s.dim == 3:
        cols["z"] = s.pos[:, 2]
    return sarracen, sarracen.SarracenDataFrame(pd.DataFrame(cols), params={})


@pytest.mark.xdist_group("api-sweep")  # (tests/test_api.py's worker: sarracen compiles its renderer once a process)
@pytest.mark.parametrize("dim", [2, 3])
def test_render_agrees_with_sarracen(dim, rng):
    """sarracen (cubic spline, point sampling, no normalisation) on the same
    particles and pixels: the maximum difference below 1e-4 of the peak (its
    exact kernel against toystar's table, and toystar's mass conservation;
    pixels 4-10x smaller than h)."""
    s = random_star(dim, 4000 if dim == 2 else 1500, rng)  # (sarracen's 3D projection is slow)
    r = R.render(s, "rho", 160, project="z" if dim == 3 else None)
    sarracen, sdf = _sarracen_frame(s)
    x0, x1, y0, y1 = r.extent
    ny, nx = r.grid.shape
    kw = dict(x_pixels=nx, y_pixels=ny, xlim=(x0, x1), ylim=(y0, y1), normalize=False, backend="cpu")
    if dim == 2:
        theirs = sarracen.interpolate.interpolate_2d(sdf, "rho", **kw)
    else:
        theirs = sarracen.interpolate.interpolate_3d_proj(sdf, "rho", dens_weight=False, **kw)
    assert theirs.shape == r.grid.shape
    assert np.abs(theirs - r.grid).max() < 1e-4 * r.grid.max()


def test_cli_render_writes_png_and_grid(tmp_path, rng):
    from toystar.io.snapshot import write_snapshot
    from toystar.particles import Particles

    s = random_star(3, 500, rng)
    p = Particles.create(s.pos, s.vel, s.mass, s.h, s.body)
    p.rho, p.pressure = s.rho, s.pressure
    from toystar.kernels import get_kernel as gk

    k = gk("cubic")
    path = tmp_path / "snap.h5"
    write_snapshot(path, p, 0.0, 0, 3, s.config_toml, "cubic", k.support, k.swift_gamma[2], 2.0)
    out, grid = tmp_path / "col.png", tmp_path / "col.npz"
    res = CliRunner().invoke(
        main, ["render", str(path), "--project", "--log", "--out", str(out), "--save-grid", str(grid)]
    )
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 10_000
    data = np.load(grid)
    assert data["grid"].shape[1] == 512 and data["extent"].shape == (4,)
    area = (data["extent"][1] - data["extent"][0]) * (data["extent"][3] - data["extent"][2]) / data["grid"].size
    assert data["grid"].sum() * area == pytest.approx(s.mass.sum(), rel=2e-6)
    for args, words in (
        (["--project", "--slice", "z=0"], "not both"),
        (["--slice", "q=1"], "AXIS one of x, y, z"),
        (["--slice", "z=abc"], "not a number"),
        (["--project", "--field", "temperature"], "allowed: rho"),
        (["--project", "--resolution", "0"], "resolution 0: must be a number of pixels from 1 to 16384"),
        (["--project", "--resolution", "100000"], "resolution 100000: must be a number of pixels from 1 to 16384"),
        (["--project", "--vmin", "5", "--vmax", "1"], "--vmin 5 --vmax 1: the bottom of the colour scale"),
        (["--project", "--cmap", "nope"], "colour map"),
        (["--project", "--extent", "0", "inf", "0", "1"], "needs finite x0, x1, y0 and y1"),
        (["--project", "--extent", "1", "0", "0", "1"], "needs x0 < x1 and y0 < y1"),
    ):
        res = CliRunner().invoke(main, ["render", str(path), "--out", str(tmp_path / "x.png"), *args])
        assert res.exit_code == 2 and words in res.output, (args, res.output)
    assert not (tmp_path / "x.png").exists()
    # a view that no particle reaches is drawn, and said to be empty
    for args, words in ((["--slice", "z=100"], "meets the plane z = 100 within x in"),
                        (["--project", "--extent", "5", "6", "5", "6"], "meets x in [5, 6], y in [5, 6]")):  # fmt: skip
        res = CliRunner().invoke(main, ["render", str(path), "--out", str(tmp_path / "e.png"), *args])
        assert res.exit_code == 0 and "the render is empty" in res.output and words in res.output, res.output
    res = CliRunner().invoke(main, ["render", str(path), "--out", str(tmp_path / "e.png"), "--slice", "z=0.0"])
    assert res.exit_code == 0 and "empty" not in res.output

    # neither --project nor --slice: the column along z, as toystar animate draws a 3D run
    res = CliRunner().invoke(main, ["render", str(path), "-o", str(tmp_path / "z.png"), "--save-grid", str(grid)])
    assert res.exit_code == 0, res.output
    np.testing.assert_array_equal(np.load(grid)["grid"], data["grid"])


@pytest.mark.parametrize("view", ["profile", "map", "column", "slice"])
def test_reached_counts_the_particles_whose_support_meets_the_view(view, rng):
    """Render.reached: the particles within their support radius of the
    image's rectangle (and of a slice's plane), against a direct count."""
    dim = {"profile": 1, "map": 2}.get(view, 3)
    s = random_star(dim, 500, rng)
    r = R.render(s, "rho", 32, extent=(0.1, 0.4, -0.2, 0.3), slice="z=0.2" if view == "slice" else None)
    x0, x1, y0, y1 = r.extent
    x, y, z = s.pos.T
    gap2 = np.maximum(np.maximum(x0 - x, x - x1), 0.0) ** 2
    if dim >= 2:
        gap2 += np.maximum(np.maximum(y0 - y, y - y1), 0.0) ** 2
    if view == "slice":
        gap2 += (z - 0.2) ** 2
    expected = np.count_nonzero(gap2 < (2.0 * s.h) ** 2)  # (the cubic's support, 2 h)
    assert 0 < expected < 500 and r.reached == expected


def test_colour_scale_leaves_out_the_pixels_no_particle_covers():
    from toystar.plotting.maps import colour_norm

    norm = colour_norm([np.array([np.nan, -2.0, 3.0]), np.array([np.nan])])
    assert (norm.vmin, norm.vmax) == (-2.0, 3.0)
    norm = colour_norm([np.full(4, np.nan)])
    assert (norm.vmin, norm.vmax) == (0.0, 1.0)
