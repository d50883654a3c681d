"""Initial conditions: balls (segments, discs) and boxes, random or on a
cubic or hexagonal lattice; rng passed in."""

import math

import numpy as np

from .particles import Particles, component_array


def uniform_ball(rng, n, radius, dim, out=None):
    """``n`` points uniform in the ``dim``-ball of ``radius`` at the origin,
    (n, 3), into ``out`` if given (the other components are set to 0).

    Radius drawn as R u^(1/d) (the d-ball's volume grows as r^d) and the
    direction uniform on the sphere (normalised Gaussian vector).
    """
    out = np.zeros((n, 3)) if out is None else out
    out[:, dim:] = 0.0
    if dim == 1:
        out[:, 0] = rng.uniform(-radius, radius, n)
        return out
    # in place, with the arithmetic of direction / |direction| * R u^(1/d)
    direction = rng.standard_normal((n, dim))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    r = rng.uniform(0.0, 1.0, n)
    r **= 1.0 / dim
    r *= radius
    direction *= r[:, None]
    out[:, :dim] = direction
    return out


def cubic_lattice(lower, upper, counts):
    """The points of a cubic lattice with ``counts`` cells per axis filling
    the box [lower, upper]: cell centres, so two boxes that touch continue
    one lattice across the face; (prod(counts), 3)."""
    dim = len(counts)
    axes = [lo + (np.arange(c) + 0.5) * (hi - lo) / c for lo, hi, c in zip(lower, upper, counts, strict=True)]
    grid = np.meshgrid(*axes, indexing="ij")
    out = np.zeros((int(np.prod(counts)), 3))
    for a in range(dim):
        out[:, a] = grid[a].ravel()
    return out


def ball_lattice(n, radius, dim):
    """About ``n`` points of a cubic lattice inside the ``dim``-ball: the
    lattice of spacing (V / n)^(1/d) around the origin, the ``n`` points
    nearest the centre (ties broken by position, so the set is fixed)."""
    volume = {1: 2.0 * radius, 2: np.pi * radius**2, 3: 4.0 / 3.0 * np.pi * radius**3}[dim]
    s = (volume / n) ** (1.0 / dim)
    m = int(np.ceil(radius / s)) + 2
    axis = (np.arange(-m, m + 1) + (0.5 if dim == 1 and n % 2 == 0 else 0.0)) * s
    grid = np.meshgrid(*([axis] * dim), indexing="ij")
    pts = np.zeros((grid[0].size, 3))
    for a in range(dim):
        pts[:, a] = grid[a].ravel()
    r2 = np.einsum("ij,ij->i", pts, pts)
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], np.round(r2 / s**2, 9)))
    return pts[order[:n]]


#: volume per point of the hexagonal lattices of spacing 1 (nearest-neighbour
#: distance): 1D evenly spaced, 2D triangular (sqrt(3)/2), 3D hexagonal
#: close packing (1 / sqrt(2))
HEX_CELL = {1: 1.0, 2: math.sqrt(3.0) / 2.0, 3: 1.0 / math.sqrt(2.0)}


def hex_steps(dim):
    """Row and layer steps of the hexagonal lattice of spacing 1 along each
    axis: x 1, y sqrt(3)/2 (rows offset by 1/2), z sqrt(2/3) (layers offset
    by (1/2, 1/(2 sqrt 3)), the ABAB stacking of hexagonal close packing)."""
    return [1.0, math.sqrt(3.0) / 2.0, math.sqrt(2.0 / 3.0)][:dim]


def hexagonal_lattice(lower, upper, counts):
    """A hexagonal lattice of ``counts`` points per axis filling the box
    [lower, upper] (counts from :func:`toystar.config.box_lattice_counts`
    with ``kind = "hexagonal"``): steps d_a = L_a / counts_a; odd rows shift
    by d_x / 2 and odd layers by (d_x / 2, d_y / 3); every point stays inside
    the box. For steps in the ratio of :func:`hex_steps` every interior point
    has 6 (2D) or 12 (3D) nearest neighbours at one distance."""
    dim = len(counts)
    d = [(hi - lo) / c for lo, hi, c in zip(lower, upper, counts, strict=True)]
    idx = np.meshgrid(*[np.arange(c) for c in counts], indexing="ij")
    idx = [a.ravel() for a in idx]
    out = np.zeros((idx[0].size, 3))
    layer = idx[2] % 2 if dim == 3 else 0
    if dim == 1:
        out[:, 0] = lower[0] + (idx[0] + 0.5) * d[0]
        return out
    row = idx[1] % 2
    out[:, 0] = lower[0] + (idx[0] + 0.25 + 0.5 * ((row + layer) % 2)) * d[0]
    out[:, 1] = lower[1] + (idx[1] + 0.5 - (1.0 / 6.0 if dim == 3 else 0.0) + layer / 3.0) * d[1]
    if dim == 3:
        out[:, 2] = lower[2] + (idx[2] + 0.5) * d[2]
    return out


def ball_hexagonal(n, radius, dim):
    """``n`` points of a hexagonal lattice inside the ``dim``-ball: spacing
    s with s^d HEX_CELL = V / n, a lattice around the origin, the ``n``
    points nearest the centre (ties broken by position)."""
    volume = {1: 2.0 * radius, 2: np.pi * radius**2, 3: 4.0 / 3.0 * np.pi * radius**3}[dim]
    s = (volume / n / HEX_CELL[dim]) ** (1.0 / dim)
    steps = [s * f for f in hex_steps(dim)]
    m = [int(np.ceil(radius / st)) + 2 for st in steps]
    lower = [-(mi + 0.5) * st for mi, st in zip(m, steps, strict=True)]
    upper = [(mi + 0.5) * st for mi, st in zip(m, steps, strict=True)]
    pts = hexagonal_lattice(lower, upper, [2 * mi + 1 for mi in m])
    if dim == 1 and n % 2 == 0:
        pts[:, 0] += 0.5 * s
    r2 = np.einsum("ij,ij->i", pts, pts)
    order = np.lexsort((pts[:, 2], pts[:, 1], pts[:, 0], np.round(r2 / s**2, 9)))
    return pts[order[:n]]


def body_points(rng, b, dim, out=None):
    """The starting positions of one body, (n_particles, 3), into ``out`` if
    given."""
    if b.shape == "box":
        if b.lattice != "random":
            from .config import box_lattice_counts

            counts = box_lattice_counts(b.lower, b.upper, b.n_particles, b.lattice)
            make = cubic_lattice if b.lattice == "cubic" else hexagonal_lattice
            p = make(b.lower, b.upper, counts)
        else:
            p = np.zeros((b.n_particles, 3))
            p[:, :dim] = rng.uniform(np.asarray(b.lower), np.asarray(b.upper), (b.n_particles, dim))
    else:
        if b.lattice == "cubic":
            p = ball_lattice(b.n_particles, b.radius, dim)
        elif b.lattice == "hexagonal":
            p = ball_hexagonal(b.n_particles, b.radius, dim)
        else:
            p = uniform_ball(rng, b.n_particles, b.radius, dim, out)
        p[:, :dim] += np.asarray(b.center, dtype=float)
    if out is None:
        return p
    if p is not out:
        out[...] = p
    return out


def make_bodies(bodies, dim, seed, h):
    """Build the particles of all bodies.

    Parameters
    ----------
    bodies : :class:`toystar.config.Body` objects (``n_particles``, ``mass``,
        ``shape``, ``radius`` and ``center`` or ``lower`` and ``upper``,
        ``lattice``, ``velocity``).
    dim : 1, 2 or 3.
    seed : seed of the ``numpy.random.default_rng`` that draws every body,
        in order.
    h : smoothing length given to every particle.

    Each body's particles carry mass ``body.mass / body.n_particles`` and the
    body's index in ``Particles.body``.
    """
    rng = np.random.default_rng(seed)
    n = sum(b.n_particles for b in bodies)
    # filled body by body in place: one copy of the state at a time
    pos, vel = component_array(n), component_array(n)
    mass, tag = np.empty(n), np.empty(n, dtype=np.int32)
    first = 0
    for b_index, b in enumerate(bodies):
        last = first + b.n_particles
        body_points(rng, b, dim, pos[first:last])
        vel[first:last, :dim] = np.asarray(b.velocity, dtype=float)
        mass[first:last] = b.mass / b.n_particles
        tag[first:last] = b_index
        first = last
    return Particles.create(pos, vel, mass, np.full(n, float(h)), tag)


def file_particles(ic, cfg, h):
    """The particles of an ``initial_conditions`` file
    (:class:`toystar.io.initial.InitialConditions`), in the file's order:
    ids, bodies and, for the ideal gas, u as given; h is the file's for
    ``smoothing_length = "file"`` (and the start of "adaptive", else eta
    times the mean nearest-neighbour distance), ``h`` otherwise."""
    n = ic.n
    if cfg.smoothing_length in ("file", "adaptive") and ic.h is not None:
        hs = ic.h.copy()
    elif cfg.smoothing_length == "adaptive":
        hs = np.full(n, cfg.eta * ic.spacing(cfg.dim))
    else:
        hs = np.full(n, float(h))
    p = Particles.create(ic.pos.copy(), ic.vel.copy(), ic.mass.copy(), hs, ic.body.copy())  # (ic stays intact)
    p.ids = ic.ids.copy()
    if cfg.eos == "adiabatic" and ic.u is not None:
        p.u = np.array(ic.u, dtype=np.float64)
    return p
