"""Initial conditions from an HDF5 file (``initial_conditions = "FILE.h5"``).

The file follows the snapshot layout of :mod:`toystar.io.snapshot`
(SWIFT / GADGET names), so a toystar snapshot or a file written by a
user's script both work. In ``/PartType0``:

- required: ``Coordinates`` (N, 3), ``Velocities`` (N, 3), ``Masses`` (N,);
- optional: ``ParticleIDs`` (unique, default 1..N), ``InternalEnergies``
  (u >= 0), ``SmoothingLengths`` (SWIFT convention, kernel support / gamma_K;
  toystar's own ``ScaleLengths`` is used first when present), ``BodyIDs``
  (integers >= 0, default 0);
- optional ``/Header`` attribute ``Dimension`` (must equal the run's dim).

Positions are used as given; a toystar snapshot's shift into the box
(``/Toystar`` ``Shift``) is undone (its ``CodeCoordinates`` are the
bit-exact unshifted positions and are used when present).
"""

import math
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .atomic import replacing


class InitialConditionsError(ValueError):
    """A file that cannot serve as initial conditions; the message says why."""


@dataclass
class InitialConditions:
    """Particles read from a file, in the file's order."""

    path: Path
    pos: np.ndarray  # (N, 3)
    vel: np.ndarray  # (N, 3)
    mass: np.ndarray  # (N,)
    ids: np.ndarray  # (N,) int64
    body: np.ndarray  # (N,) int32
    u: np.ndarray | None  # (N,) or None
    h: np.ndarray | None  # (N,) toystar's h, or None

    @property
    def n(self) -> int:
        return len(self.mass)

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    @property
    def radius(self) -> float:
        """Distance of the farthest particle from the centre of mass."""
        com = (self.mass[:, None] * self.pos).sum(0) / self.mass.sum()
        return float(np.sqrt(((self.pos - com) ** 2).sum(1).max()))

    def spacing(self, dim) -> float:
        """Mean distance to the nearest neighbour (a k-d tree query)."""
        from scipy.spatial import cKDTree

        x = self.pos[:, :dim]
        if self.n < 2:
            return 1.0
        d, _ = cKDTree(x).query(x, k=2)
        return float(d[:, 1].mean())


def _first_repeat(pos):
    """Two equal rows (i, j), i < j, of ``pos`` (N, 3), the first in
    lexicographic order of the rows, or None when every row differs."""
    order = np.lexsort(pos.T[::-1])  # (stable: equal rows stay in index order)
    rows = pos[order]
    same = np.nonzero(np.all(rows[1:] == rows[:-1], axis=1))[0]
    if len(same) == 0:
        return None
    k = int(same[0])
    return int(order[k]), int(order[k + 1])


def read_initial_conditions(path, dim, support, gamma_k) -> InitialConditions:
    """Read and check an initial-conditions file for a ``dim``-dimensional run.

    ``support`` and ``gamma_k`` convert SWIFT's ``SmoothingLengths`` to
    toystar's h = SmoothingLengths gamma_K / support (the inverse of what
    the snapshot writer stores). Raises :class:`InitialConditionsError`
    naming the file, the dataset and the problem.
    """
    from .snapshot import open_hdf5

    path = Path(path)
    where = str(path)
    with open_hdf5(path, InitialConditionsError) as f:
        if "PartType0" not in f:
            raise InitialConditionsError(f"{where}: no /PartType0 group (the gas particles)")
        pt = f["PartType0"]
        missing = [k for k in ("Coordinates", "Velocities", "Masses") if k not in pt]
        if missing:
            raise InitialConditionsError(f"{where}: /PartType0 lacks {', '.join(missing)} (required)")
        if "Header" in f and "Dimension" in f["Header"].attrs:
            file_dim = int(np.ravel(f["Header"].attrs["Dimension"])[0])
            if file_dim != dim:
                raise InitialConditionsError(f"{where}: /Header Dimension is {file_dim}, the run has dim = {dim}")
        if "CodeCoordinates" in pt:
            pos = pt["CodeCoordinates"][...]
        else:
            pos = pt["Coordinates"][...]
            if "Toystar" in f and "Shift" in f["Toystar"].attrs:
                pos = pos + np.asarray(f["Toystar"].attrs["Shift"], dtype=float)
        data = {"Coordinates": pos, "Velocities": pt["Velocities"][...], "Masses": pt["Masses"][...]}
        for name in ("ParticleIDs", "InternalEnergies", "ScaleLengths", "SmoothingLengths", "BodyIDs"):
            data[name] = pt[name][...] if name in pt else None
    n = len(data["Masses"])
    if n == 0:
        raise InitialConditionsError(f"{where}: /PartType0/Masses is empty")
    for name, arr in data.items():
        if arr is not None and not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
            raise InitialConditionsError(f"{where}: /PartType0/{name} must hold numbers (got {arr.dtype})")
    for name in ("Coordinates", "Velocities"):
        arr = np.asarray(data[name], dtype=float)
        if arr.shape != (n, 3):
            raise InitialConditionsError(f"{where}: /PartType0/{name} has shape {arr.shape}, expected ({n}, 3)")
        if not np.all(np.isfinite(arr)):
            raise InitialConditionsError(f"{where}: /PartType0/{name} holds non-finite values")
        if np.any(arr[:, dim:] != 0.0):
            raise InitialConditionsError(
                f"{where}: /PartType0/{name} has non-zero components beyond dim = {dim}; "
                "set dim to the file's dimension"
            )
        data[name] = np.ascontiguousarray(arr)
    same = _first_repeat(data["Coordinates"])
    if same is not None:
        i, j = same
        raise InitialConditionsError(
            f"{where}: /PartType0/Coordinates rows {i} and {j} are the same point {data['Coordinates'][i].tolist()}; "
            "particles at one point feel no force from each other and the same from all others: move one or merge them"
        )
    for name in ("Masses", "ParticleIDs", "InternalEnergies", "ScaleLengths", "SmoothingLengths", "BodyIDs"):
        arr = data[name]
        if arr is None:
            continue
        if np.shape(arr) != (n,):
            raise InitialConditionsError(f"{where}: /PartType0/{name} has shape {np.shape(arr)}, expected ({n},)")
        if name in ("ParticleIDs", "BodyIDs"):
            if not np.issubdtype(arr.dtype, np.integer):
                raise InitialConditionsError(f"{where}: /PartType0/{name} must hold integers (got {arr.dtype})")
            continue
        arr = np.asarray(arr, dtype=float)
        low_ok = arr > 0 if name != "InternalEnergies" else arr >= 0
        if not np.all(np.isfinite(arr) & low_ok):
            bad = arr[~(np.isfinite(arr) & low_ok)][0]
            rule = ">= 0" if name == "InternalEnergies" else "> 0"
            raise InitialConditionsError(
                f"{where}: /PartType0/{name} holds {float(bad):g}; every value must be finite and {rule}"
            )
        data[name] = arr
    ids = data["ParticleIDs"]
    if ids is None:
        ids = np.arange(1, n + 1, dtype=np.int64)
    elif len(np.unique(ids)) != n:
        raise InitialConditionsError(f"{where}: /PartType0/ParticleIDs are not unique")
    body = data["BodyIDs"]
    if body is None:
        body = np.zeros(n, dtype=np.int32)
    elif body.min() < 0:
        raise InitialConditionsError(f"{where}: /PartType0/BodyIDs holds {int(body.min())}; ids must be >= 0")
    h = data["ScaleLengths"]
    if h is None and data["SmoothingLengths"] is not None and support is not None and math.isfinite(support):
        h = data["SmoothingLengths"] * gamma_k / support
    return InitialConditions(
        path=path,
        pos=data["Coordinates"],
        vel=data["Velocities"],
        mass=data["Masses"],
        ids=np.ascontiguousarray(ids, dtype=np.int64),
        body=np.ascontiguousarray(body, dtype=np.int32),
        u=data["InternalEnergies"],
        h=h,
    )


def write_initial_conditions(path, pos, vel, mass, u=None, h=None, ids=None, body=None, dim=None):
    """Write a minimal initial-conditions file (the layout above) from
    arrays; ``pos`` and ``vel`` (N, d) with d = 1, 2 or 3 (the components
    past d zero; (N,) for d = 1); ``mass`` and the optional ``u``, ``h``
    (toystar's h, stored as ScaleLengths), ``ids`` and ``body`` (N,). A
    helper for scripts and tests. Shapes that do not fit raise
    ``ValueError`` naming the array; the file is written to a temporary
    name and renamed, so an existing file is replaced whole or not at all.
    (Values are checked when a run reads the file: :func:`read_initial_conditions`.)"""
    mass = np.asarray(mass, dtype=float)
    if mass.ndim != 1 or len(mass) == 0:
        raise ValueError(f"mass has shape {mass.shape}: must be (N,), N >= 1")
    n = len(mass)
    if dim is not None and dim not in (1, 2, 3):
        raise ValueError(f"dim = {dim!r}: must be 1, 2 or 3")

    def three(name, a):
        a = np.asarray(a, dtype=float)
        if a.ndim == 1 and len(a) == n:  # (a line's coordinates)
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] != n or not 1 <= a.shape[1] <= 3:
            raise ValueError(f"{name} has shape {a.shape}: must be ({n}, d), d = 1, 2 or 3, as mass has {n} rows")
        out = np.zeros((n, 3))
        out[:, : a.shape[1]] = a
        return out

    data = {"Coordinates": three("pos", pos), "Velocities": three("vel", vel), "Masses": mass}
    for name, key, arr in (("u", "InternalEnergies", u), ("h", "ScaleLengths", h), ("ids", "ParticleIDs", ids),
                           ("body", "BodyIDs", body)):  # fmt: skip
        if arr is not None:
            arr = np.asarray(arr)
            if arr.shape != (n,):
                raise ValueError(f"{name} has shape {arr.shape}: must be ({n},), as mass")
            data[key] = arr
    with replacing(path, "cannot write initial conditions") as tmp, h5py.File(tmp, "w") as f:
        if dim is not None:
            f.create_group("Header").attrs["Dimension"] = np.array([dim], dtype=np.int32)
        pt = f.create_group("PartType0")
        for key, arr in data.items():
            pt[key] = arr
