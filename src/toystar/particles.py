"""The particle state: arrays and their shapes, no physics."""

from dataclasses import dataclass, field

import numpy as np

from ._numba import pjit, prange


@pjit
def _gather_state(perm, pos, vel, mass, h, ids, body, pos_o, vel_o, mass_o, h_o, ids_o, body_o, xyz):
    """new[i] = old[perm[i]] for every state array in one parallel pass, and
    the position components into the contiguous rows of ``xyz`` (3, N)."""
    for i in prange(perm.shape[0]):
        j = perm[i]
        for k in range(3):
            pos_o[i, k] = pos[j, k]
            vel_o[i, k] = vel[j, k]
            xyz[k, i] = pos[j, k]
        mass_o[i] = mass[j]
        h_o[i] = h[j]
        ids_o[i] = ids[j]
        body_o[i] = body[j]


@pjit
def _gather_rows(perm, src, dst):
    """dst[i] = src[perm[i]] for (N, k) arrays, in parallel."""
    for i in prange(perm.shape[0]):
        j = perm[i]
        for k in range(src.shape[1]):
            dst[i, k] = src[j, k]


def acc_array(n, values=None):
    """An (N, 3) acceleration array stored component by component: the
    transpose of a C-ordered (3, N) array, so that ``acc.T[k]`` is a
    contiguous array the pair-once force loop accumulates into directly (no
    work arrays, no copy; :meth:`toystar.sph.build.Traversal.force`).
    ``values`` (N, 3) are copied in; zeros without."""
    acc = np.zeros((3, n)).T
    if values is not None:
        acc[...] = values
    return acc


@dataclass
class Particles:
    """State of N SPH particles.

    Vectors always have three components; those beyond the run's dimension
    are zero. All arrays are C-contiguous float64 unless said otherwise.

    Attributes
    ----------
    pos, vel, acc : (N, 3) position, velocity, acceleration.
    mass, h : (N,) mass and smoothing length.
    rho, pressure : (N,) density and pressure from the last force evaluation.
    ids : (N,) int64 particle ids, 1..N, fixed for the run.
    body : (N,) int32 index of the body the particle started in.

    The standard scheme (viscosity, energy equation) adds, else ``None``:

    u, du : (N,) specific internal energy (evolved with the ideal gas) and
        its rate du/dt from the last force evaluation.
    alpha : (N,) artificial viscosity parameter of each particle.
    vsig : (N,) signal speed of the last force evaluation (Courant step).
    dalpha : (N,) d alpha / dt of a viscosity switch (evolved like u).
    divv : (N,) div v of the last force evaluation (viscosity switches).
    vpred, upred : velocities (N, 3) and u (N,) the forces see: the
        leapfrog's prediction to the time of the force evaluation.
    """

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    mass: np.ndarray
    h: np.ndarray
    rho: np.ndarray
    pressure: np.ndarray
    ids: np.ndarray
    body: np.ndarray
    u: np.ndarray | None = None
    du: np.ndarray | None = None
    alpha: np.ndarray | None = None
    vsig: np.ndarray | None = None
    dalpha: np.ndarray | None = None
    divv: np.ndarray | None = None
    vpred: np.ndarray | None = None
    upred: np.ndarray | None = None
    _spare: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def create(cls, pos, vel, mass, h, body):
        """Particles with the given state; ``acc`` zero (:func:`acc_array`)."""
        n = len(pos)
        return cls(
            pos=np.ascontiguousarray(pos, dtype=np.float64),
            vel=np.ascontiguousarray(vel, dtype=np.float64),
            acc=acc_array(n),
            mass=np.ascontiguousarray(mass, dtype=np.float64),
            h=np.ascontiguousarray(h, dtype=np.float64),
            rho=np.zeros(n),
            pressure=np.zeros(n),
            ids=np.arange(1, n + 1, dtype=np.int64),
            body=np.ascontiguousarray(body, dtype=np.int32),
        )

    @property
    def n(self) -> int:
        return len(self.mass)

    #: arrays that carry state from one step to the next (the others are
    #: recomputed from them by every force evaluation)
    STATE = ("pos", "vel", "mass", "h", "ids", "body")
    #: optional arrays that are reordered with the state when present
    OPTIONAL = ("u", "alpha", "divv", "vpred", "upred")

    def evolved(self):
        """(value, rate) pairs integrated alongside v: (u, du/dt) and a
        switch's (alpha, d alpha / dt), where present."""
        pairs = []
        for value, rate in (("u", "du"), ("alpha", "dalpha")):
            if getattr(self, value) is not None and getattr(self, rate) is not None:
                pairs.append((getattr(self, value), getattr(self, rate)))
        return pairs

    def reorder(self, perm, xyz):
        """Permute the state arrays (:attr:`STATE`) by ``perm`` (new[i] = old[perm[i]])
        and write the new positions' components into ``xyz`` (3, N).

        Gathers into spare buffers kept from the previous call and swaps, so
        no memory is allocated per step; one parallel pass for all arrays.
        """
        old = [getattr(self, name) for name in self.STATE]
        new = []
        for name, arr in zip(self.STATE, old, strict=True):
            spare = self._spare.get(name)
            if spare is None or spare.shape != arr.shape or spare.dtype != arr.dtype:
                spare = np.empty_like(arr)
            new.append(spare)
        _gather_state(perm, *old, *new, xyz)
        for name, arr_old, arr_new in zip(self.STATE, old, new, strict=True):
            setattr(self, name, arr_new)
            self._spare[name] = arr_old
        for name in self.OPTIONAL:
            arr = getattr(self, name)
            if arr is None:
                continue
            spare = self._spare.get(name)
            if spare is None or spare.shape != arr.shape:
                spare = np.empty_like(arr)
            _gather_rows(perm, arr.reshape(len(arr), -1), spare.reshape(len(arr), -1))
            setattr(self, name, spare)
            self._spare[name] = arr
