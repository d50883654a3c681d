"""HDF5 snapshots in a SWIFT-style layout with the GADGET spellings.

The layout follows FORMAT.md so swiftsimio, yt, pynbody (and through
conversion sarracen and SPLASH) open the files:

- ``/Header``: BoxSize (3), Dimension, Time, NumPart_*, MassTable, ...
- ``/Units`` and ``/InternalCodeUnits``: the five SWIFT unit names (all 1:
  toystar is dimensionless).
- ``/Cosmology``, ``/Policy``, ``/Parameters``, ``/HydroScheme``,
  ``/SubgridScheme``, ``/Code``: the groups readers open.
- ``/PartType0``: Coordinates (N, 3) shifted into [0, BoxSize), Velocities,
  Masses, ParticleIDs, Densities + Density, InternalEnergies +
  InternalEnergy, Pressures, SmoothingLengths (SWIFT: support / gamma_K) +
  SmoothingLength (GADGET: the support radius), and toystar's own
  BodyIDs, ScaleLengths (toystar's h) and CodeCoordinates (unshifted, bit-exact,
  used for restarts).
- ``/Toystar``: Step, Shift, and the resolved run file as TOML text.

Files are written to a temporary name in the same folder, flushed, fsynced
and renamed, so a snapshot on disk is always complete.
"""

import os
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from .atomic import replacing

UNIT_NAMES = (
    "Unit mass in cgs (U_M)",
    "Unit length in cgs (U_L)",
    "Unit time in cgs (U_t)",
    "Unit current in cgs (U_I)",
    "Unit temperature in cgs (U_T)",
)

# name -> (U_M, U_L, U_t exponents, description)
FIELDS = {
    "Coordinates": (0, 1, 0, "Positions, shifted by /Toystar Shift into [0, BoxSize); unused components 0"),
    "Velocities": (0, 1, -1, "Velocities; unused components 0"),
    "Masses": (1, 0, 0, "Particle masses"),
    "ParticleIDs": (0, 0, 0, "Unique particle ids, 1..N"),
    "Densities": (1, -3, 0, "SPH density by summation (eq. 11), self term included"),
    "Density": (1, -3, 0, "Copy of Densities (GADGET spelling)"),
    "InternalEnergies": (0, 2, -2, "Specific internal energy n k rho^(1/n) of the polytrope"),
    "InternalEnergy": (0, 2, -2, "Copy of InternalEnergies (GADGET spelling)"),
    "Pressures": (1, -1, -2, "Pressure k rho^(1+1/n) (eq. 2)"),
    "SmoothingLengths": (0, 1, 0, "SWIFT convention: kernel support radius / gamma_K"),
    "SmoothingLength": (0, 1, 0, "GADGET convention: kernel support radius"),
    "ScaleLengths": (0, 1, 0, "toystar's h (eq. 4 and eq. 5 argument r/h)"),
    "BodyIDs": (0, 0, 0, "Index of the body (star) the particle started in"),
    "CodeCoordinates": (0, 1, 0, "Unshifted positions in the code frame (bit-exact, for restarts)"),
    "Accelerations": (0, 1, -2, "Acceleration of eq. (17) at the snapshot (for restarts)"),
    "InternalEnergyRates": (0, 2, -3, "du/dt of the energy equation at the snapshot (for restarts)"),
    "ViscosityParameters": (0, 0, 0, "Artificial viscosity parameter alpha of each particle"),
    "SignalVelocities": (0, 1, -1, "Signal speed v_sig of the last force evaluation (Monaghan 1997)"),
    "VelocityDivergences": (0, 0, -1, "SPH div v of the last force evaluation (Monaghan 1992, eq. 3.2)"),
    "ViscosityParameterRates": (0, 0, -1, "d alpha / dt of the viscosity switch (for restarts)"),
}
#: optional fields: snapshot name -> Particles attribute
OPTIONAL = {
    "InternalEnergyRates": "du",
    "ViscosityParameters": "alpha",
    "SignalVelocities": "vsig",
    "VelocityDivergences": "divv",
    "ViscosityParameterRates": "dalpha",
}

REQUIRED = ("Coordinates", "Velocities", "Masses", "ParticleIDs", "Densities", "Pressures", "BodyIDs")


class SnapshotError(ValueError):
    """A file that is not a readable toystar snapshot."""


_H5_TYPES = {}


def _set_attrs(obj, items):
    """Write attributes; numeric arrays go through h5py's low-level API with
    the HDF5 type and space made once per (dtype, shape), several times faster
    than ``obj.attrs[name] = value`` (a snapshot has ~180 attributes).
    Strings (numpy.bytes_) and scalars take the ordinary path."""
    for name, value in items:
        if isinstance(value, np.ndarray) and value.dtype.kind in "iuf":
            key = (value.dtype.str, value.shape)
            if key not in _H5_TYPES:
                _H5_TYPES[key] = (h5py.h5t.py_create(value.dtype), h5py.h5s.create_simple(value.shape))
            tid, space = _H5_TYPES[key]
            h5py.h5a.create(obj.id, name.encode(), tid, space).write(np.ascontiguousarray(value))
        else:
            obj.attrs[name] = value


def _b(s: str):
    return np.bytes_(s.encode())


def _a(x, dtype=np.float64):
    return np.array([x], dtype=dtype)


@dataclass
class Snapshot:
    """What a snapshot holds, in the code frame (unshifted), ordered as stored."""

    time: float
    step: int
    dim: int
    pos: np.ndarray
    vel: np.ndarray
    mass: np.ndarray
    ids: np.ndarray
    rho: np.ndarray
    pressure: np.ndarray
    h: np.ndarray
    body: np.ndarray
    acc: np.ndarray | None
    config_toml: str
    path: Path | None = None
    u: np.ndarray | None = None
    extra: dict | None = None  # optional fields by Particles attribute (du, alpha, vsig)


def write_snapshot(
    path, p, time, step, dim, config_toml, kernel_name, support, gamma_k, adiabatic_index, scheme="report"
):
    """Write particles ``p`` to ``path`` atomically.

    Parameters
    ----------
    p : :class:`~toystar.particles.Particles`.
    time, step : simulation time and step number.
    dim : dimension of the run.
    config_toml : resolved run file text.
    kernel_name, support : kernel and support radius in units of h (for the
        Gaussian: its truncation radius, 3 for the exact mode).
    gamma_k : support radius / SWIFT's h for this dimension.
    adiabatic_index : gamma (1 + 1/n for the polytrope).
    scheme : the SPH scheme's description for ``/HydroScheme``.
    """
    n = p.n
    lo = np.zeros(3)
    box = np.ones(3)
    lo[:dim] = p.pos[:, :dim].min(0)
    hi = p.pos[:, :dim].max(0)
    pad = 0.05 * max(float((hi - lo[:dim]).max()), float(p.h.max()))
    lo[:dim] -= pad
    box[:dim] = hi - lo[:dim] + pad
    coords = p.pos - lo
    coords[:, dim:] = 0.0
    u = p.u if p.u is not None else p.pressure / ((adiabatic_index - 1.0) * p.rho)
    data = {
        "Coordinates": coords,
        "Velocities": p.vel,
        "Masses": p.mass,
        "ParticleIDs": p.ids.astype(np.int64),
        "Densities": p.rho,
        "Density": p.rho,
        "InternalEnergies": u,
        "InternalEnergy": u,
        "Pressures": p.pressure,
        "SmoothingLengths": support * p.h / gamma_k,
        "SmoothingLength": support * p.h,
        "ScaleLengths": p.h,
        "BodyIDs": p.body.astype(np.int32),
        "CodeCoordinates": p.pos,
        "Accelerations": p.acc,
    }
    for name, attr in OPTIONAL.items():
        if getattr(p, attr) is not None:
            data[name] = getattr(p, attr)
    with replacing(path, "cannot write snapshot") as tmp:  # (a full disk leaves no partial file behind)
        _write(tmp, data, n, dim, box, lo, time, step, config_toml, kernel_name, adiabatic_index, scheme)


def _write(tmp, data, n, dim, box, lo, time, step, config_toml, kernel_name, adiabatic_index, scheme):
    """The HDF5 layout of FORMAT.md, written to ``tmp``, flushed and fsynced:
    the run's layout (:func:`_layout`) copied in, then the particles' data
    and the attributes that change from snapshot to snapshot."""
    key = (n, dim, tuple((k, v.dtype.str, v.shape) for k, v in data.items()), config_toml, kernel_name,
           adiabatic_index, scheme)  # fmt: skip
    layout = _layout(key, lambda f: _skeleton(f, data, n, dim, config_toml, kernel_name, adiabatic_index, scheme))
    with h5py.File(tmp, "w") as f:
        for name in layout:
            layout.copy(layout[name], f, name)
        pt = f["PartType0"]
        for name, arr in data.items():
            pt[name][...] = arr
        header = f["Header"].attrs
        header.modify("BoxSize", np.asarray(box, dtype=np.float64))
        header.modify("Time", _a(time))
        ts = f["Toystar"].attrs
        ts.modify("Step", _a(step, np.int64))
        ts.modify("Shift", np.asarray(lo, dtype=np.float64))
        f.flush()
        os.fsync(f.id.get_vfd_handle())


#: the last layout written: its key and an in-memory HDF5 file holding every
#: group and attribute of a snapshot of the run, the datasets created but not
#: written. A snapshot copies its objects (HDF5's object copy, in C) instead
#: of making ~200 attributes one by one: 6-8 ms a snapshot of 100 particles
#: instead of 26 (benchmarks/RESULTS.md, session 31); a run writes one
#: layout for all its snapshots
_LAYOUT = {"key": None, "file": None, "count": 0}


def _layout(key, build):
    """The in-memory layout file for ``key``, made by ``build(file)`` if it is new."""
    if _LAYOUT["key"] != key:
        if _LAYOUT["file"] is not None:
            _LAYOUT["file"].close()
            _LAYOUT["key"] = _LAYOUT["file"] = None
        _LAYOUT["count"] += 1
        f = h5py.File(f"toystar-layout-{os.getpid()}-{_LAYOUT['count']}", "w", driver="core", backing_store=False)
        build(f)
        _LAYOUT["key"], _LAYOUT["file"] = key, f
    return _LAYOUT["file"]


def _skeleton(f, data, n, dim, config_toml, kernel_name, adiabatic_index, scheme):
    """Every group and attribute of the layout into ``f``, the datasets of
    ``data`` empty (their shapes and types); BoxSize, Time, Step and Shift
    zero, as :func:`_write` sets them for each snapshot."""
    npart = np.array([n, 0, 0, 0, 0, 0], dtype=np.int64)
    _set_attrs(
        f.create_group("Header"),
        [
            ("BoxSize", np.zeros(3)),
            ("Dimension", _a(dim, np.int32)),
            ("Time", _a(0.0)),
            ("Redshift", _a(0.0)),
            ("Scale-factor", _a(1.0)),
            ("NumPart_ThisFile", npart),
            ("NumPart_Total", npart.astype(np.uint32)),
            ("NumPart_Total_HighWord", np.zeros(6, dtype=np.uint32)),
            ("MassTable", np.zeros(6)),
            ("NumFilesPerSnapshot", _a(1, np.int32)),
            ("Flag_DoublePrecision", _a(1, np.int32)),
            ("Code", _b("SWIFT")),
        ],
    )
    for group in ("Units", "InternalCodeUnits"):
        _set_attrs(f.create_group(group), [(name, _a(1.0)) for name in UNIT_NAMES])
    f.create_group("Cosmology").attrs["Cosmological run"] = _a(0, np.int32)
    pol = f.create_group("Policy").attrs
    pol["cosmological integration"] = 0
    pol["hydro"] = 1
    pol["self gravity"] = 0
    f.create_group("Parameters").attrs["InitialConditions:periodic"] = _b("0")
    hs = f.create_group("HydroScheme").attrs
    hs["Adiabatic index"] = _a(adiabatic_index)
    hs["Kernel function"] = _b(kernel_name)
    hs["Dimension"] = _a(dim, np.int32)
    hs["Scheme"] = _b(scheme)
    f.create_group("SubgridScheme")
    f.create_group("Code").attrs["Code"] = _b("SWIFT")
    ts = f.create_group("Toystar").attrs
    ts["Version"] = _b(__version__)
    ts["Step"] = _a(0, np.int64)
    ts["Shift"] = np.zeros(3)
    ts["RunConfig"] = _b(config_toml)
    pt = f.create_group("PartType0")
    for name, arr in data.items():
        e_m, e_l, e_t, desc = FIELDS[name]
        _set_attrs(
            pt.create_dataset(name, shape=arr.shape, dtype=arr.dtype),
            [
                ("U_M exponent", _a(float(e_m))),
                ("U_L exponent", _a(float(e_l))),
                ("U_t exponent", _a(float(e_t))),
                ("U_I exponent", _a(0.0)),
                ("U_T exponent", _a(0.0)),
                ("a-scale exponent", _a(0.0)),
                ("h-scale exponent", _a(0.0)),
                ("Value stored as physical", _a(1, np.int32)),
                ("Property can be converted to comoving", _a(0, np.int32)),
                ("Description", _b(desc)),
            ],
        )


def open_hdf5(path, error=None):
    """Open an HDF5 file for reading; a missing or unreadable file raises
    ``error`` (an exception class, default :class:`SnapshotError`) naming it."""
    error = error or SnapshotError
    path = Path(path)
    if path.is_dir():  # (a run folder for one of its snapshots: name the last)
        snaps = sorted(Path(path, "snapshots").glob("snap_*.h5"))
        hint = f"; its last snapshot is {snaps[-1]}" if snaps else ""
        raise error(f"{path}: a folder, not a snapshot file{hint}")
    if not path.is_file():
        raise error(f"{path}: no such file")
    try:
        return h5py.File(path, "r")
    except OSError as err:
        raise error(f"{path}: not a readable HDF5 file ({err})") from None


def read_snapshot(path) -> Snapshot:
    """Read a toystar snapshot; raise :class:`SnapshotError` with the reason if it is not one."""
    path = Path(path)
    with open_hdf5(path) as f:
        for group in ("Header", "PartType0", "Toystar"):
            if group not in f:
                raise SnapshotError(f"{path}: not a toystar snapshot (no /{group} group)")
        pt = f["PartType0"]
        missing = [k for k in REQUIRED if k not in pt]
        if missing:
            raise SnapshotError(f"{path}: /PartType0 lacks {', '.join(missing)}")
        try:
            hd = f["Header"].attrs
            ts = f["Toystar"].attrs
            dim = int(hd["Dimension"][0])
            pos = pt["CodeCoordinates"][...] if "CodeCoordinates" in pt else pt["Coordinates"][...] + ts["Shift"]
            snap = Snapshot(
                time=float(hd["Time"][0]),
                step=int(ts["Step"][0]),
                dim=dim,
                pos=pos,
                vel=pt["Velocities"][...],
                mass=pt["Masses"][...],
                ids=pt["ParticleIDs"][...],
                rho=pt["Densities"][...],
                pressure=pt["Pressures"][...],
                h=pt["ScaleLengths"][...] if "ScaleLengths" in pt else pt["SmoothingLength"][...] / 2.0,
                body=pt["BodyIDs"][...],
                acc=pt["Accelerations"][...] if "Accelerations" in pt else None,
                config_toml=bytes(ts["RunConfig"]).decode(),
                path=path,
                u=pt["InternalEnergies"][...] if "InternalEnergies" in pt else None,
                extra={attr: pt[name][...] for name, attr in OPTIONAL.items() if name in pt},
            )
        except (KeyError, OSError, ValueError, TypeError) as err:
            raise SnapshotError(f"{path}: damaged or incomplete snapshot ({err})") from None
    n = len(snap.mass)
    shapes = {"Coordinates": snap.pos.shape, "Velocities": snap.vel.shape}
    for name, shape in shapes.items():
        if shape != (n, 3):
            raise SnapshotError(f"{path}: /PartType0/{name} has shape {shape}, expected ({n}, 3)")
    for name, arr in (("ParticleIDs", snap.ids), ("Densities", snap.rho), ("BodyIDs", snap.body)):
        if arr.shape != (n,):
            raise SnapshotError(f"{path}: /PartType0/{name} has shape {arr.shape}, expected ({n},)")
    return snap


def particles_from_snapshot(snap):
    """Rebuild a :class:`~toystar.particles.Particles` from a snapshot, order kept."""
    from ..particles import Particles, component_array

    p = Particles.create(snap.pos, snap.vel, snap.mass, snap.h, snap.body)
    p.ids = np.ascontiguousarray(snap.ids, dtype=np.int64)
    p.rho = np.ascontiguousarray(snap.rho, dtype=np.float64)
    p.pressure = np.ascontiguousarray(snap.pressure, dtype=np.float64)
    if snap.acc is not None:
        p.acc = component_array(p.n, np.asarray(snap.acc, dtype=np.float64))
    if snap.extra and "du" in snap.extra:  # the energy equation ran: u is evolved state
        p.u = np.ascontiguousarray(snap.u, dtype=np.float64)
    for attr, arr in (snap.extra or {}).items():
        setattr(p, attr, np.ascontiguousarray(arr, dtype=np.float64))
    return p
