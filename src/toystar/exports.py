"""Snapshots to other formats: CSV, SPLASH's ascii format, sarracen.

Columns (``dim`` components of vectors): id, body, x, y, z, vx, vy, vz, m,
h, density, u, pressure, in the snapshot's stored order, positions in the
run's coordinates. ``h`` is toystar's h (the kernel's support is 2h for the
cubic spline, 3h for the quintic, as in SPLASH and sarracen).

SPLASH's ascii reader (``splash -f ascii``) takes the header lines starting
with ``#``: the first number with a decimal point is the time, a following
number between 1 and 2 the adiabatic index, and a line holding one label per
column the column labels, from which it finds the coordinates (x, y, z),
velocities (vx, ...), m, h, density, u and pressure and so can render. The
file written here has those three header lines.
"""

import io
from pathlib import Path

import numpy as np

from .io.output import snapshot_of

AXES = "xyz"


def columns(snap):
    """(labels, (N, k) array) of a snapshot (a :class:`toystar.Snapshot` or the
    file-level record)."""
    raw = snapshot_of(snap)
    d = raw.dim
    gamma = _gamma(raw)
    u = raw.u if raw.u is not None else raw.pressure / ((gamma - 1.0) * raw.rho)
    labels = ["id", "body", *AXES[:d], *(f"v{a}" for a in AXES[:d]), "m", "h", "density", "u", "pressure"]
    data = np.column_stack(
        [raw.ids, raw.body, raw.pos[:, :d], raw.vel[:, :d], raw.mass, raw.h, raw.rho, u, raw.pressure]
    )
    return labels, data


def _gamma(raw):
    import tomllib

    cfg = tomllib.loads(raw.config_toml)
    if cfg.get("gamma") is not None:
        return float(cfg["gamma"])
    return 1.0 + 1.0 / float(cfg.get("n", 1.0))


def _atomic_write(path, write):
    """Write the text that ``write(file)`` produces to ``path`` atomically."""
    from .io.output import atomic_write_text

    buf = io.StringIO()
    write(buf)
    atomic_write_text(path, buf.getvalue())


def _rows(f, data, sep):
    ints = 2  # id, body
    fmt = sep.join(["%d"] * ints + ["%.17g"] * (data.shape[1] - ints))
    np.savetxt(f, data, fmt=fmt)


def write_csv(snap, path):
    """Comma-separated values with one header row of labels, after one
    ``#`` comment line with the time and dimension (pandas:
    ``read_csv(path, comment="#")``)."""
    raw = snapshot_of(snap)
    labels, data = columns(raw)

    def write(f):
        f.write(f"# toystar snapshot: time {raw.time!r}, step {raw.step}, dim {raw.dim}\n")
        f.write(",".join(labels) + "\n")
        _rows(f, data, ",")

    _atomic_write(path, write)


def write_splash(snap, path):
    """SPLASH's ascii format (see the module docstring)."""
    raw = snapshot_of(snap)
    labels, data = columns(raw)
    gamma = _gamma(raw)

    def write(f):
        f.write(f"# {float(raw.time):.17e}  time (toystar snapshot, step {raw.step}, dim {raw.dim})\n")
        f.write(f"# {gamma:.17f}  gamma\n")
        f.write("# " + " ".join(f"{lab:>24}" for lab in labels) + "\n")
        _rows(f, data, " ")

    _atomic_write(path, write)


def read_splash(path):
    """Read a file of :func:`write_splash` (or any ascii file laid out as
    SPLASH reads it) the way SPLASH does: returns (time, gamma, labels, data).
    The time is the first header number with a decimal point, gamma a later
    one in (1, 2], the labels the header line with one word per column."""
    header = []
    with open(path) as f:
        for line in f:
            if not line.startswith("#"):
                break
            header.append(line[1:].strip())
    data = np.loadtxt(path, comments="#", ndmin=2)
    time = gamma = None
    labels = None
    for line in header:
        words = line.split()
        if not words:
            continue
        try:
            value = float(words[0])
        except ValueError:
            value = None
        if value is not None and time is None and "." in words[0]:
            time = value
        elif value is not None and time is not None and gamma is None and 1.0 < value <= 2.000001:
            gamma = value
        if len(words) == data.shape[1] and value is None:
            labels = words
    return time, gamma, labels, data


#: toystar kernels with a sarracen twin of the same h convention
SARRACEN_KERNELS = {"cubic": "CubicSplineKernel", "quintic": "QuinticSplineKernel"}


def to_sarracen(snap):
    """A ``sarracen.SarracenDataFrame`` of the snapshot: columns x, y, (z),
    vx, vy, (vz), m, h, rho, P, u, id, body; params time, gamma, dim; the
    kernel set to sarracen's cubic or quintic spline when the run used that
    kernel (sarracen has none of toystar's other kernels: it then keeps its
    default, the cubic spline, and ``params["toystar_kernel"]`` says which
    kernel the run used)."""
    import tomllib

    import pandas as pd
    import sarracen

    raw = snapshot_of(snap)
    d = raw.dim
    gamma = _gamma(raw)
    u = raw.u if raw.u is not None else raw.pressure / ((gamma - 1.0) * raw.rho)
    cols = {a: raw.pos[:, k] for k, a in enumerate(AXES[:d])}
    cols.update({f"v{a}": raw.vel[:, k] for k, a in enumerate(AXES[:d])})
    cols.update({"m": raw.mass, "h": raw.h, "rho": raw.rho, "P": raw.pressure, "u": u, "id": raw.ids, "body": raw.body})
    kernel = tomllib.loads(raw.config_toml).get("kernel", "cubic")
    sdf = sarracen.SarracenDataFrame(
        pd.DataFrame(cols), params={"time": float(raw.time), "gamma": gamma, "dim": d, "toystar_kernel": kernel}
    )
    if kernel in SARRACEN_KERNELS:
        sdf.kernel = getattr(sarracen.kernels, SARRACEN_KERNELS[kernel])()
    return sdf


FORMATS = {"csv": (write_csv, ".csv"), "splash": (write_splash, ".ascii")}


def export(snap, to, out=None):
    """Write ``snap`` in format ``to`` (csv or splash) to ``out`` (default:
    the snapshot's path with the format's suffix). Returns the path."""
    if to not in FORMATS:
        raise ValueError(f"format {to!r}: allowed: {', '.join(FORMATS)}")
    raw = snapshot_of(snap)
    write, suffix = FORMATS[to]
    if out is None:
        if raw.path is None:
            raise ValueError("an in-memory snapshot needs an output path")
        out = Path(raw.path).with_suffix(suffix)
    write(raw, out)
    return Path(out)


#: toystar kernel -> (yt's kernel name, yt's smoothing length / toystar's h):
#: yt's kernels are written on q = r / H with H the support radius
YT_KERNELS = {
    "cubic": ("cubic", 2.0),
    "quintic": ("quintic", 3.0),
    "wendland_c2": ("wendland2", 2.0),
    "wendland_c4": ("wendland4", 2.0),
    "wendland_c6": ("wendland6", 2.0),
}


def to_yt(snap):
    """A yt dataset of a 3D snapshot (``yt.load_particles``), with SPH gas
    fields (positions, velocities, mass, density, pressure, u, smoothing
    length as yt's support radius) and yt's twin of the run's kernel, in
    toystar's code units (length, mass and time units 1), not periodic, the
    domain the particles' extent grown by two supports. yt's projections and
    slices of ``("gas", "density")`` then interpolate with the run's kernel.

    This is the route from toystar to yt: ``yt.load(snapshot)`` goes to yt's
    SWIFT frontend, which fails under numpy >= 2.4 on any SWIFT file (it
    calls ``int()`` on the length-1 Header attribute ``Dimension``, which
    swiftsimio needs as a length-1 array). A cut Gaussian run uses yt's cubic
    spline (yt has no Gaussian), which ``ds.parameters["toystar_kernel"]`` notes."""
    import tomllib

    import yt

    raw = snapshot_of(snap)
    if raw.dim != 3:
        raise ValueError(f"yt's particle datasets are 3D; this snapshot is {raw.dim}D (use toystar.render)")
    kernel = tomllib.loads(raw.config_toml).get("kernel", "cubic")
    yt_kernel, factor = YT_KERNELS.get(kernel, ("cubic", 2.0))
    gamma = _gamma(raw)
    u = raw.u if raw.u is not None else raw.pressure / ((gamma - 1.0) * raw.rho)
    support = factor * raw.h
    data = {("gas", f"particle_position_{a}"): raw.pos[:, k] for k, a in enumerate(AXES)}
    data.update({("gas", f"particle_velocity_{a}"): raw.vel[:, k] for k, a in enumerate(AXES)})
    data.update(
        {
            ("gas", "particle_mass"): raw.mass,
            ("gas", "density"): raw.rho,
            ("gas", "pressure"): raw.pressure,
            ("gas", "specific_thermal_energy"): u,
            ("gas", "smoothing_length"): support,
            ("gas", "particle_index"): raw.ids.astype(np.float64),
            ("gas", "body"): raw.body.astype(np.float64),
        }
    )
    pad = 2.0 * float(support.max())
    bbox = np.column_stack([raw.pos.min(axis=0) - pad, raw.pos.max(axis=0) + pad])
    ds = yt.load_particles(
        data, length_unit=1.0, mass_unit=1.0, time_unit=1.0, velocity_unit=1.0, bbox=bbox, sim_time=float(raw.time),
        periodicity=(False, False, False),
    )  # fmt: skip
    ds.kernel_name = yt_kernel
    ds.parameters["toystar_kernel"] = kernel
    ds.parameters["gamma"] = gamma
    return ds
