"""SPH rendering: particle fields interpolated to a pixel grid with the run's kernel.

The interpolant of a field A at a point X is the SPH sum (Price 2007, PASA
24, 159, sec. 3, SPLASH; Monaghan 1992, eq. 2.1)::

    A(X) = sum_j (m_j / rho_j) A_j W(|X - r_j|, h_j)

toystar renders it at pixel centres, in four ways (``kind``):

- ``map``: a 2D run's field on its plane (W the 2D kernel); for A = rho
  the weights m_j / rho_j rho_j = m_j make it the surface density.
- ``profile``: a 1D run's field on a line of pixels (W the 1D kernel).
- ``column``: a 3D run projected along an axis (Price 2007, sec. 3.2),
  Sigma(X) = sum_j m_j Y(R_j, h_j) with R_j the distance from X to particle
  j across the line of sight and the column kernel
  Y(R, h) = int W(sqrt(R^2 + s^2), h) ds = F(R / h) / h^2, where
  F(Q) = int sigma_3 f(sqrt(Q^2 + s^2)) ds (tabulated by quadrature,
  :func:`column_shape`). A field other than rho is shown as its mass-weighted
  mean along the line of sight, sum m_j A_j Y / sum m_j Y.
- ``slice``: a 3D run's field on the plane axis = value (Price 2007, sec.
  3.3), with W the 3D kernel at distance sqrt(R_j^2 + dz_j^2).

Every kernel shape is tabulated once in u = q^2 (:data:`TABLE_SIZE`
intervals, linear interpolation; relative error below 1e-6) from the
kernel's own numpy form, so one compiled loop serves every kernel. The
truncated Gaussian is cut at the run's ``gaussian_cutoff``.

Conservation (``conserve``, default on for maps, profiles and columns):
point sampling loses mass where h is not much larger than a pixel (the
kernel's samples do not sum to 1). Each particle's deposit is then scaled
so that its pixels sum exactly to its weight (a particle that covers no
pixel centre goes whole into the pixel that holds it), so a density map or
a column density integrates to the particles' total mass to round-off.
Where h spans several pixels the scale is 1 to the midpoint rule's accuracy
(1e-4 to 1e-6 of the sum at 4-16 pixels per support radius, depending on
the kernel) and the render equals the plain SPH sum (and sarracen's).
The sums cost a second pass over the pixels: ``conserve=False`` skips it.

``normalise``: divide by the interpolant of 1, sum (m_j / rho_j) W
(Shepard normalisation; SPLASH's "normalised interpolation"): exact for a
constant field, no fall-off at a free surface, meaningful where there are
particles. On by default for every field but rho.

The scatter is parallel over strips of :data:`STRIP_ROWS` pixel rows, each
strip taking its particles in index order: the image does not depend on the
thread count. Cost O(N + pixels covered), memory O(N + pixels).
"""

import math
from dataclasses import dataclass

import numpy as np

from ._numba import fetch_add, inline, jit, pjit, prange
from .io.output import snapshot_of

#: intervals of the tabulated kernel shapes in u = q^2
TABLE_SIZE = 4096
#: pixel rows per strip of the parallel scatter (fixed: results do not
#: depend on the thread count)
STRIP_ROWS = 4
#: conserving, a particle's samples are summed when its support radius spans
#: fewer pixels than this; a wider one takes the kernel's integral instead
EXACT_BELOW = 16.0

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class Field:
    """A renderable particle field: how to get it from a snapshot, its
    name in words, its symbol (TeX, "" for none) and its code units as
    (mass, length, time) exponents in ``dim``."""

    name: str
    symbol: str
    units: object  # callable dim -> (M, L, T) exponents
    get: object  # callable snapshot -> (N,) array
    label: str = ""


def _speed(s):
    return np.sqrt(np.einsum("ij,ij->i", s.vel, s.vel))


def _u(s):
    if s.u is None:
        raise ValueError("this snapshot has no internal energies")
    return s.u


FIELDS = {
    "rho": Field("rho", r"\rho", lambda d: (1, -d, 0), lambda s: s.rho, "density"),
    "pressure": Field("pressure", "P", lambda d: (1, 2 - d, -2), lambda s: s.pressure, "pressure"),
    "u": Field("u", "u", lambda d: (0, 2, -2), _u, "specific internal energy"),
    "speed": Field("speed", "|v|", lambda d: (0, 1, -1), _speed, "speed"),
    "vx": Field("vx", "v_x", lambda d: (0, 1, -1), lambda s: s.vel[:, 0], "velocity"),
    "vy": Field("vy", "v_y", lambda d: (0, 1, -1), lambda s: s.vel[:, 1], "velocity"),
    "vz": Field("vz", "v_z", lambda d: (0, 1, -1), lambda s: s.vel[:, 2], "velocity"),
    "h": Field("h", "h", lambda d: (0, 1, 0), lambda s: s.h, "smoothing length"),
    "body": Field("body", "", lambda d: (0, 0, 0), lambda s: s.body.astype(np.float64), "body"),
}


def _extra(name):
    """The getter of a scheme's optional field ``name`` (a snapshot's ``extra``)."""

    def get(s):
        if not s.extra or name not in s.extra:
            held = ", ".join(sorted(s.extra or {})) or "none"
            raise ValueError(f"this snapshot has no {name} (its run's scheme wrote: {held})")
        return s.extra[name]

    return get


#: the optional fields a scheme writes (toystar.io.snapshot.OPTIONAL), where
#: a snapshot holds them: the viscosity switch's alpha, div v, ...
SCHEME_FIELDS = {
    "alpha": Field("alpha", r"\alpha", lambda d: (0, 0, 0), _extra("alpha"), "viscosity parameter"),
    "divv": Field("divv", r"\nabla \cdot v", lambda d: (0, 0, -1), _extra("divv"), "velocity divergence"),
    "vsig": Field("vsig", r"v_\mathrm{sig}", lambda d: (0, 1, -1), _extra("vsig"), "signal velocity"),
    "du": Field("du", r"\mathrm{d}u / \mathrm{d}t", lambda d: (0, 2, -3), _extra("du"), "internal energy rate"),
    "dalpha": Field(
        "dalpha", r"\mathrm{d}\alpha / \mathrm{d}t", lambda d: (0, 0, -1), _extra("dalpha"), "viscosity parameter rate"
    ),
}

#: other names a field is asked for by: the words of the snapshot's fields
ALIASES = {"density": "rho", "internal_energy": "u", "smoothing_length": "h", "velocity_divergence": "divv"}


def field_of(field):
    """The :class:`Field` named ``field``: one of :data:`FIELDS`, of
    :data:`SCHEME_FIELDS` or an alias (:data:`ALIASES`); else a
    ``ValueError`` that lists them."""
    name = ALIASES.get(field, field)
    known = FIELDS.get(name) or SCHEME_FIELDS.get(name)
    if known is None:
        raise ValueError(
            f"field {field!r} is not renderable; allowed: {', '.join(FIELDS)}, and where the run's scheme wrote "
            f"them {', '.join(SCHEME_FIELDS)} (or {', '.join(ALIASES)})"
        )
    return known


def units_label(m, l, t):
    """Code units M^m L^l T^t as mathtext ("1" when dimensionless)."""
    parts = []
    for sym, e in (("M", m), ("L", l), ("T", t)):
        if e == 1:
            parts.append(sym)
        elif e != 0:
            parts.append(f"{sym}^{{{e}}}")
    return "$" + r"\,".join(parts) + "$" if parts else "1"


@dataclass
class Render:
    """A rendered field: ``grid`` (ny, nx), row 0 at the bottom (y0), and
    ``extent`` (x0, x1, y0, y1) of the pixel edges (matplotlib's imshow
    extent with ``origin="lower"``); ``axes`` the position components along
    x and y of the image (1D: (0, None)); ``reached`` the number of
    particles whose support meets the image (and the plane of a slice): 0
    for an empty render; ``covered`` (a normalised field, or a column's
    mass-weighted mean) the pixels where the normalisation is positive: the
    grid holds 0 at the others, where no particle says what the field is
    (:meth:`shown` makes them NaN, as the figures draw them)."""

    grid: np.ndarray
    extent: tuple
    field: str
    kind: str
    label: str
    units: str
    axes: tuple
    time: float = 0.0
    plane: str = ""
    reached: int = 0
    covered: np.ndarray | None = None

    def shown(self):
        """The grid with NaN where no particle covers a normalised field."""
        return self.grid if self.covered is None else np.where(self.covered, self.grid, np.nan)

    @property
    def pixel_area(self):
        x0, x1, y0, y1 = self.extent
        ny, nx = self.grid.shape
        return (x1 - x0) / nx * ((y1 - y0) / ny if self.kind != "profile" else 1.0)

    def integral(self):
        """Sum of the grid times the pixel area (length for a profile)."""
        return float(self.grid.sum() * self.pixel_area)

    def save_npz(self, path):
        """Write ``grid`` and ``extent`` (and the field, kind, label, units, and
        ``covered`` where the field is normalised) to ``path``."""
        extra = {} if self.covered is None else {"covered": self.covered}
        np.savez(
            path, grid=self.grid, extent=np.array(self.extent), field=self.field, kind=self.kind, units=self.units,
            label=self.label, time=self.time, **extra,
        )  # fmt: skip


# ---- kernel tables -------------------------------------------------------------
def _shape(kernel, dim, radius):
    """sigma_d f(q) of ``kernel`` in ``dim`` dimensions as a numpy function of q, cut at ``radius``."""

    def shape(q):
        q = np.asarray(q, dtype=float)
        return np.where(q < radius, kernel.w_numpy(q, 1.0, dim), 0.0)

    return shape


def column_shape(kernel, radius, q):
    """F(Q) = int_{-inf}^{inf} sigma_3 f(sqrt(Q^2 + s^2)) ds, the 3D kernel
    integrated along a line at distance Q (units of h) from the particle
    (Price 2007, sec. 3.2). Gauss-Legendre on the pieces between the
    kernel's knots (q = 1, 2, ...), where its pieces join."""
    shape = _shape(kernel, 3, radius)
    nodes, weights = np.polynomial.legendre.leggauss(48)
    q = np.atleast_1d(np.asarray(q, dtype=float))
    out = np.zeros_like(q)
    knots = [k for k in range(1, int(math.ceil(radius))) if k < radius] + [radius]
    for idx, big_q in enumerate(q):
        if big_q >= radius:
            continue
        s_prev = 0.0
        total = 0.0
        for k in knots:
            if k <= big_q:
                continue
            s_k = math.sqrt(k * k - big_q * big_q)
            half = 0.5 * (s_k - s_prev)
            s = s_prev + half * (nodes + 1.0)
            total += half * float(np.sum(weights * shape(np.sqrt(big_q * big_q + s * s))))
            s_prev = s_k
        out[idx] = 2.0 * total
    return out


def kernel_table(kernel, dim, radius, column=False):
    """The shape sigma_d f(sqrt(u)) (or the column shape F(sqrt(u))) at
    u = k radius^2 / TABLE_SIZE, k = 0 .. TABLE_SIZE, and two zeros after."""
    u = np.linspace(0.0, radius * radius, TABLE_SIZE + 1)
    q = np.sqrt(u)
    vals = column_shape(kernel, radius, q) if column else _shape(kernel, dim, radius)(q)
    vals[-1] = 0.0 if column else vals[-1]
    return np.concatenate([vals, [0.0, 0.0]])


# ---- the compiled scatter -----------------------------------------------------
@jit
def _lookup(table, u, inv_du):
    t = u * inv_du
    k = int(t)
    a = t - k
    return table[k] + a * (table[k + 1] - table[k])


@pjit
def _footprints(
    px,
    py,
    q2,
    w,
    inv_h,
    rad,
    power,
    table,
    u_max,
    x0,
    y0,
    dx,
    dy,
    nx,
    ny,
    area,
    conserve,
    profile,
    integral,
    box,
    scale,
    point,
):
    """Per particle: the pixel box ``box[i] = (ix0, ix1, iy0, iy1)``
    (inclusive, clipped to the image; ix0 > ix1: nothing to draw) of the
    pixel centres within its support, and ``scale[i]``, the factor of its
    table values: w_i h_i^-power, or with ``conserve`` w_i / (area x the sum
    of its samples over the whole, unclipped, footprint: the part outside the
    image is not drawn, and the part inside keeps its true share). Past
    :data:`EXACT_BELOW` pixels per support radius the sum is taken as its
    integral, ``integral`` h_i^power (the midpoint rule's error there is
    below 2e-6 for the compact kernels, 1e-4 for the cut Gaussian). A particle that covers no pixel
    centre gets the one pixel that holds it (scale w_i / area, ``point[i]``
    set: a point deposit) when conserving. ``profile``: one row of pixels
    (1D). The weights w_i may have either sign (a velocity component)."""
    inv_du = (table.shape[0] - 3) / u_max
    for i in prange(px.shape[0]):
        box[i, 0] = 1
        box[i, 1] = 0
        box[i, 2] = 1
        box[i, 3] = 0
        scale[i] = 0.0
        point[i] = False
        if w[i] == 0.0 or q2[i] >= u_max:
            continue
        r = rad[i]
        ux0 = int(math.ceil((px[i] - r - x0) / dx - 0.5))
        ux1 = int(math.floor((px[i] + r - x0) / dx - 0.5))
        uy0 = 0 if profile else int(math.ceil((py[i] - r - y0) / dy - 0.5))
        uy1 = 0 if profile else int(math.floor((py[i] + r - y0) / dy - 0.5))
        ix0, ix1, iy0, iy1 = max(ux0, 0), min(ux1, nx - 1), max(uy0, 0), min(uy1, ny - 1)
        hk = inv_h[i] ** power
        total = 1.0 / hk
        if conserve:
            if r > EXACT_BELOW * min(dx, dy):
                total = integral / hk
            else:
                ih2 = inv_h[i] * inv_h[i]
                total = 0.0
                for iy in range(uy0, uy1 + 1):
                    ddy = y0 + (iy + 0.5) * dy - py[i]
                    for ix in range(ux0, ux1 + 1):
                        ddx = x0 + (ix + 0.5) * dx - px[i]
                        u = (ddx * ddx + ddy * ddy) * ih2 + q2[i]
                        if u < u_max:
                            total += _lookup(table, u, inv_du)
                total *= area
        if total > 0.0:
            if ix0 <= ix1 and iy0 <= iy1:
                box[i, 0] = ix0
                box[i, 1] = ix1
                box[i, 2] = iy0
                box[i, 3] = iy1
                scale[i] = w[i] / total
        elif conserve:  # smaller than a pixel: the pixel that holds it, if any
            cx = int(math.floor((px[i] - x0) / dx))
            cy = 0 if profile else int(math.floor((py[i] - y0) / dy))
            if 0 <= cx < nx and 0 <= cy < ny:
                box[i, 0] = cx
                box[i, 1] = cx
                box[i, 2] = cy
                box[i, 3] = cy
                scale[i] = w[i] / area
                point[i] = True


@jit
def _strip_lists(box, nstrip, rows):
    """CSR lists of the particles whose boxes meet each strip of ``rows``
    pixel rows, in particle order."""
    count = np.zeros(nstrip + 1, dtype=np.int64)
    for i in range(box.shape[0]):
        if box[i, 0] <= box[i, 1]:
            for s in range(box[i, 2] // rows, box[i, 3] // rows + 1):
                count[s + 1] += 1
    for s in range(nstrip):
        count[s + 1] += count[s]
    fill = count[:-1].copy()
    items = np.empty(count[-1], dtype=np.int64)
    for i in range(box.shape[0]):
        if box[i, 0] <= box[i, 1]:
            for s in range(box[i, 2] // rows, box[i, 3] // rows + 1):
                items[fill[s]] = i
                fill[s] += 1
    return count, items


@pjit
def _deposit(px, py, q2, inv_h, table, u_max, x0, y0, dx, dy, box, scale, point, start, items, rows, grid):
    """Add every particle's scale x table(u) to the pixels of its box, strip by
    strip. The strips go one at a time to whichever thread is free (a shared
    counter, as the pair-once loops' rows: toystar.sph.traversal), not in
    one fixed block a thread: where the particles lie unevenly across the
    strips a block would hold most of the work. Each strip writes its own
    pixel rows, in particle order, so the image does not depend on which
    thread draws it."""
    inv_du = (table.shape[0] - 3) / u_max
    ny = grid.shape[0]
    nstrip = start.shape[0] - 1
    taken = np.empty(1, dtype=np.int64)
    taken[0] = 0  # (set by hand: see toystar.sph.traversal.density_pairs)
    for _ in prange(nstrip):
        while True:
            s = fetch_add(taken, 0)
            if s >= nstrip:
                break
            _deposit_strip(
                s, px, py, q2, inv_h, table, u_max, inv_du, x0, y0, dx, dy, box, scale, point, start, items, rows,
                ny, grid,
            )  # fmt: skip


@inline
def _deposit_strip(
    s, px, py, q2, inv_h, table, u_max, inv_du, x0, y0, dx, dy, box, scale, point, start, items, rows, ny, grid
):
    """Strip ``s`` of :func:`_deposit`: its ``rows`` pixel rows from row s rows on."""
    r0 = s * rows
    r1 = min(r0 + rows, ny) - 1
    for k in range(start[s], start[s + 1]):
        i = items[k]
        sc = scale[i]
        lo = max(box[i, 2], r0)
        hi = min(box[i, 3], r1)
        if point[i]:
            for iy in range(lo, hi + 1):
                grid[iy, box[i, 0]] += sc
            continue
        ih2 = inv_h[i] * inv_h[i]
        r2 = (u_max - q2[i]) / ih2  # squared radius of the support in the image plane
        for iy in range(lo, hi + 1):
            ddy = y0 + (iy + 0.5) * dy - py[i]
            rest = r2 - ddy * ddy
            if rest < 0.0:
                continue
            half = math.sqrt(rest)  # the row's chord of the support
            ix0 = max(box[i, 0], int(math.ceil((px[i] - half - x0) / dx - 0.5)))
            ix1 = min(box[i, 1], int(math.floor((px[i] + half - x0) / dx - 0.5)))
            for ix in range(ix0, ix1 + 1):
                ddx = x0 + (ix + 0.5) * dx - px[i]
                u = (ddx * ddx + ddy * ddy) * ih2 + q2[i]
                if u < u_max:
                    grid[iy, ix] += sc * _lookup(table, u, inv_du)


def scatter(px, py, w, h, table, radius, power, extent, shape, q2=None, conserve=True, profile=False):
    """sum_j scale_j T(|X - r_j|^2 / h_j^2 + q2_j) at the pixel centres X of
    a grid ``shape`` = (ny, nx) over ``extent``; T the table
    (:func:`kernel_table`) over u in [0, radius^2), scale_j = w_j h_j^-power
    (or conserving, see the module docstring); ``profile``: one row of
    pixels, whose "area" is their length. Returns the (ny, nx) grid."""
    n = len(px)
    px = np.ascontiguousarray(px, dtype=np.float64)
    py = np.ascontiguousarray(py, dtype=np.float64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    q2 = np.zeros(n) if q2 is None else np.ascontiguousarray(q2, dtype=np.float64)
    ny, nx = shape
    x0, x1, y0, y1 = extent
    dx = (x1 - x0) / nx
    dy = (y1 - y0) / ny
    area = dx if profile else dx * dy
    inv_h = 1.0 / h
    rad = radius * h
    u_max = radius * radius
    # the image-plane integral of the (interpolated) table: 2 int T dq (a profile), 2 pi int T q dq
    q = np.linspace(0.0, radius, 20001)
    t = np.interp(q * q, np.linspace(0.0, u_max, table.shape[0] - 2), table[:-2])
    integral = float(np.trapezoid(t, q) * 2.0 if profile else np.trapezoid(2.0 * math.pi * q * t, q))
    box = np.empty((n, 4), dtype=np.int64)
    scale = np.empty(n)
    point = np.empty(n, dtype=np.bool_)
    _footprints(
        px,
        py,
        q2,
        w,
        inv_h,
        rad,
        power,
        table,
        u_max,
        x0,
        y0,
        dx,
        dy,
        nx,
        ny,
        area,
        bool(conserve),
        bool(profile),
        integral,
        box,
        scale,
        point,
    )
    nstrip = (ny + STRIP_ROWS - 1) // STRIP_ROWS
    start, items = _strip_lists(box, nstrip, STRIP_ROWS)
    grid = np.zeros((ny, nx))
    _deposit(px, py, q2, inv_h, table, u_max, x0, y0, dx, dy, box, scale, point, start, items, STRIP_ROWS, grid)
    return grid


# ---- the user-facing render ----------------------------------------------------
#: the largest ``resolution`` of :func:`render`: a 16384^2 grid of doubles
#: and its weights take some 4 GB, the most a laptop should be asked for
MAX_RESOLUTION = 16384


def _grid_shape(extent, resolution, profile=False):
    """Square pixels: ``resolution`` along the longer side; the extent grows
    to a whole number of pixels about its centre."""
    x0, x1, y0, y1 = extent
    if profile:
        return (1, int(resolution)), extent
    w, hgt = x1 - x0, y1 - y0
    d = max(w, hgt) / int(resolution)
    nx = max(int(math.ceil(w / d - 1e-9)), 1)
    ny = max(int(math.ceil(hgt / d - 1e-9)), 1)
    cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    return (ny, nx), (cx - 0.5 * nx * d, cx + 0.5 * nx * d, cy - 0.5 * ny * d, cy + 0.5 * ny * d)


def _kernel_of(snap):
    """The snapshot's kernel and its cut radius in units of h."""
    from .config import loads_config
    from .kernels import get_kernel

    cfg = loads_config(snap.config_toml, "snapshot run configuration", read_files=False)
    kern = get_kernel(cfg.kernel)
    radius = kern.support if kern.support is not None else float(cfg.gaussian_cutoff)
    return kern, radius


def parse_plane(text):
    """``"z=0.0"`` -> ("z", 0.0); a clear ValueError otherwise."""
    axis, sep, value = str(text).partition("=")
    axis = axis.strip().lower()
    if not sep or axis not in AXES:
        raise ValueError(f"slice {text!r}: expected AXIS=VALUE with AXIS one of x, y, z (e.g. z=0.0)")
    try:
        return axis, float(value)
    except ValueError:
        raise ValueError(f"slice {text!r}: {value.strip()!r} is not a number") from None


def view_of(dim, project=None, slice=None):
    """The view of a ``dim``-D snapshot that ``project`` and ``slice`` ask
    for, checked: (kind, los, z0), kind "column", "slice", "map" (2D) or
    "profile" (1D), los the line-of-sight axis (2 below 3D), z0 a slice's
    plane (else None). A 3D view takes one of the two, and is a column
    along z with neither; below 3D they are refused."""
    if dim < 3:
        if project is not None or slice is not None:
            raise ValueError(f"project and slice apply to 3D snapshots; this one is {dim}D")
        return ("map" if dim == 2 else "profile"), 2, None
    if project is not None and slice is not None:
        raise ValueError("a 3D snapshot renders as a projection or a slice: give one of project, slice, not both")
    if slice is None:
        los = AXES.get(str("z" if project is None else project).lower())
        if los is None:
            raise ValueError(f"project {project!r}: the line of sight must be x, y or z")
        return "column", los, None
    axis, z0 = parse_plane(slice) if isinstance(slice, str) else (slice[0], float(slice[1]))
    return "slice", AXES[axis], z0


def render(
    snap, field="rho", resolution=512, extent=None, project=None, slice=None, normalise=None, conserve=None,
):  # fmt: skip
    """Interpolate a particle ``field`` of snapshot ``snap`` to pixels.

    Parameters
    ----------
    snap : a snapshot (``toystar.load``), a snapshot file's path, or a run
        folder for its last complete snapshot (:func:`toystar.io.output.snapshot_of`).
    field : one of :data:`FIELDS` (rho, pressure, u, speed, vx, vy, vz, h,
        body), of :data:`SCHEME_FIELDS` where the snapshot holds it (alpha,
        divv, vsig, du, dalpha), or an alias of one (:data:`ALIASES`: density, ...).
    resolution : pixels along the longer side of the image.
    extent : (x0, x1, y0, y1) in the image's axes; default the particles'
        bounding box grown by the largest support.
    project : 3D: the line-of-sight axis "x", "y" or "z" of a column render.
    slice : 3D: ``"z=0.0"`` (or ("z", 0.0)), the plane of a slice render.
        A 3D render takes one of the two; with neither, a column along z.
    normalise, conserve : see the module docstring (None: the defaults).

    Returns a :class:`Render`.
    """
    snap = snapshot_of(snap)  # (a toystar.Snapshot, the file-level record, a file or a run folder)
    fdef = field_of(field)
    field = fdef.name
    if not 1 <= int(resolution) <= MAX_RESOLUTION:
        raise ValueError(
            f"resolution {resolution!r}: must be a number of pixels from 1 to {MAX_RESOLUTION} (along the longer side)"
        )
    dim = snap.dim
    kern, radius = _kernel_of(snap)
    values = np.asarray(fdef.get(snap), dtype=np.float64)
    m, rho, h = snap.mass, snap.rho, snap.h
    normalise = (field != "rho") if normalise is None else bool(normalise)
    kind, los, z0 = view_of(dim, project, slice)
    plane = f"projected along {'xyz'[los]}" if kind == "column" else ""
    if kind == "slice":
        plane = f"slice {'xyz'[los]} = {z0:g}"
    ax = (0, 1) if dim == 2 else ((0, None) if dim == 1 else tuple(k for k in range(3) if k != los))
    px = snap.pos[:, ax[0]]
    py = snap.pos[:, ax[1]] if dim >= 2 else np.zeros(len(m))
    q2 = None
    if kind == "slice":
        dz = (snap.pos[:, los] - z0) / h
        q2 = dz * dz
    rmax = radius * float(h.max())
    if extent is None:
        if dim == 1:
            extent = (float(px.min()) - rmax, float(px.max()) + rmax, 0.0, 0.0)
        else:
            extent = (
                float(px.min()) - rmax, float(px.max()) + rmax, float(py.min()) - rmax, float(py.max()) + rmax,
            )  # fmt: skip
    extent = tuple(float(e) for e in extent)
    if dim == 1:
        extent = (extent[0], extent[1], 0.0, 0.0)
    if not all(math.isfinite(e) for e in extent):
        raise ValueError(f"extent {extent!r}: needs finite x0, x1, y0 and y1")
    if not (extent[1] > extent[0] and (dim == 1 or extent[3] > extent[2])):
        raise ValueError(f"extent {extent!r}: needs x0 < x1 and y0 < y1")
    shape, extent = _grid_shape(extent, resolution, profile=dim == 1)
    if dim == 1:  # one row of pixels one pixel high, centred on y = 0
        d = (extent[1] - extent[0]) / shape[1]
        extent = (extent[0], extent[1], -0.5 * d, 0.5 * d)
    conserve = (kind != "slice") if conserve is None else bool(conserve)
    gap2 = np.maximum(np.maximum(extent[0] - px, px - extent[1]), 0.0) ** 2  # (squared distance to the image)
    if dim >= 2:
        gap2 += np.maximum(np.maximum(extent[2] - py, py - extent[3]), 0.0) ** 2
    reached = np.count_nonzero(gap2 / (h * h) + (0.0 if q2 is None else q2) < radius * radius)
    if kind == "column":
        table = kernel_table(kern, 3, radius, column=True)
        power = 2
    else:
        table = kernel_table(kern, dim, radius)
        power = dim
    vol = m / rho
    covered = None
    if kind == "column":
        if field == "rho":
            grid = scatter(px, py, m, h, table, radius, power, extent, shape, conserve=conserve)
        else:  # mass-weighted mean along the line of sight
            num = scatter(px, py, m * values, h, table, radius, power, extent, shape, conserve=conserve)
            den = scatter(px, py, m, h, table, radius, power, extent, shape, conserve=conserve)
            covered = den > 0
            grid = np.divide(num, den, out=np.zeros_like(num), where=covered)
    else:
        weights = m if field == "rho" else vol * values
        prof = kind == "profile"
        grid = scatter(px, py, weights, h, table, radius, power, extent, shape, q2=q2, conserve=conserve, profile=prof)
        if normalise:
            den = scatter(px, py, vol, h, table, radius, power, extent, shape, q2=q2, conserve=conserve, profile=prof)
            covered = den > 0
            grid = np.divide(grid, den, out=np.zeros_like(grid), where=covered)
    mexp, lexp, texp = fdef.units(dim)
    if kind == "column" and field == "rho":
        symbol, units = r"\Sigma", units_label(1, -2, 0)
        label = "column density"
    else:
        symbol, units = fdef.symbol, units_label(mexp, lexp, texp)
        label = fdef.label
        if kind == "column":
            label = f"mass-weighted {label}"
    label = f"{label} ${symbol}$" if symbol else label
    return Render(
        grid=grid, extent=extent, field=field, kind=kind, label=label, units=units, axes=ax,
        time=float(snap.time), plane=plane, reached=int(reached), covered=covered,
    )  # fmt: skip
