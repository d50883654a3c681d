"""The particle state: arrays and their shapes, no physics."""

from dataclasses import dataclass, field

import numpy as np

from ._numba import pjit, prange


@pjit
def _gather_first(perm, dim, pos, mass, h, body, pos_o, mass_o, h_o, body_o, move_mass, move_h):
    """new[i] = old[perm[i]] for positions, bodies and (``move_mass``,
    ``move_h``) masses and h in one parallel pass (:meth:`Particles.reorder`);
    the position components beyond ``dim`` are neither read nor written:
    they are zero in every vector the reorder hands memory between
    (:meth:`Particles.reorder`)."""
    for i in prange(perm.shape[0]):
        j = perm[i]
        for k in range(3):
            if k < dim:  # (unrolled, as range(dim) would not be)
                pos_o[i, k] = pos[j, k]
        if move_mass:
            mass_o[i] = mass[j]
        if move_h:
            h_o[i] = h[j]
        body_o[i] = body[j]


@pjit
def _gather_second(perm, dim, vel, ids, vel_o, ids_o):
    """new[i] = old[perm[i]] for velocities and ids in one parallel pass;
    the velocity components beyond ``dim`` (zero) are left alone, as in
    :func:`_gather_first`."""
    for i in prange(perm.shape[0]):
        j = perm[i]
        for k in range(3):
            if k < dim:
                vel_o[i, k] = vel[j, k]
        ids_o[i] = ids[j]


def _recast(buf, like):
    """An array shaped, typed and ordered as ``like`` on the memory of the
    contiguous array ``buf``; a new array where the sizes differ (zeros for
    a vector: its components beyond the run's dimension must be zero, and
    the reorder does not write them)."""
    if buf is None or buf.nbytes != like.nbytes or not (buf.flags.c_contiguous or buf.flags.f_contiguous):
        return np.zeros_like(like) if like.ndim == 2 else np.empty_like(like)
    flat = buf.ravel(order="K").view(np.uint8).view(like.dtype)
    if like.ndim == 2 and not like.flags.c_contiguous:
        return flat.reshape(like.shape[::-1]).T
    return flat.reshape(like.shape)


@pjit
def _gather(perm, src, dst):
    """dst[i] = src[perm[i]] for (N,) arrays, in parallel (one component of
    a vector too: 1.7x faster than a loop over the components within)."""
    for i in prange(perm.shape[0]):
        dst[i] = src[perm[i]]


def component_array(n, values=None):
    """An (N, 3) array stored component by component: the transpose of a
    C-ordered (3, N) array, so that ``a.T[k]`` is a contiguous array. The
    loops read positions as ``pos.T`` (no copy per step) and the pair-once
    force loop accumulates into ``acc.T`` directly (no work arrays, no copy;
    :meth:`toystar.sph.build.Traversal.force`). ``values`` (N, 3) are copied
    in; zeros without."""
    a = np.zeros((3, n)).T
    if values is not None:
        a[...] = values
    return a


def as_component_array(a):
    """``a`` itself if it is already a float64 :func:`component_array`, else
    a copy that is one."""
    if a.dtype == np.float64 and a.ndim == 2 and a.shape[1] == 3 and a.flags.f_contiguous:
        return a
    return component_array(len(a), np.asarray(a, dtype=np.float64))


@dataclass
class Particles:
    """State of N SPH particles.

    Vectors always have three components; those beyond the run's dimension
    are zero. All arrays are C-contiguous float64 unless said otherwise.

    Attributes
    ----------
    pos, vel, acc : (N, 3) position, velocity, acceleration, stored component
        by component (:func:`component_array`), so that a pass over them
        below 3D touches the components of the run's dimension only.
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
    vpred, upred : velocities (N, 3), stored as ``vel``, and u (N,) the
        forces see: the leapfrog's prediction to the time of the force
        evaluation.

    uniform : names among ``mass`` and ``h`` whose values are all equal
        for the whole run (the run says so): a reorder leaves them in place.
    dim : the run's dimension: the passes over the vectors (drift, kicks,
        bounds, sort, reorder) touch components 0 .. dim - 1 only (3, every
        component, unless the run sets it; :class:`toystar.simulation.Simulation`
        does).
    bounds : the positions' bounds (lo0, lo1, lo2, hi0, hi1, hi2) as the
        drift that made them found them (:func:`toystar.integrators.kick_drift`),
        for the next sort (:func:`toystar.neighbours.cells.sort_by_cell`),
        which consumes them; ``None``: not known.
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
    uniform: tuple = ()
    dim: int = 3
    bounds: tuple | None = field(default=None, repr=False, compare=False)
    _spare: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def create(cls, pos, vel, mass, h, body):
        """Particles with the given state; ``acc`` zero (:func:`component_array`)."""
        n = len(pos)
        return cls(
            pos=as_component_array(pos),
            vel=as_component_array(vel),
            acc=component_array(n),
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
    #: arrays every force evaluation overwrites before it reads them: a
    #: reorder lends their memory to the state (:meth:`reorder`)
    SCRATCH = ("acc", "rho", "pressure")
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

    def reorder(self, perm):
        """Permute the state arrays (:attr:`STATE`) and :attr:`OPTIONAL` by
        ``perm`` (new[i] = old[perm[i]]); :attr:`SCRATCH` are left undefined.

        No memory is allocated per step, and the state needs no second copy:
        the scratch arrays' memory takes the first pass's new arrays
        (positions into ``acc``'s, masses and h into ``rho``'s and
        ``pressure``'s), the second pass's go into the memory the first
        freed, and the last freed memory becomes the scratch arrays (only the
        bodies keep a spare buffer). Two parallel passes in all. The arrays
        of :attr:`uniform` stay where they are (a permutation of equal
        values is the same array); the ids then take ``rho``'s memory.
        """
        pos, vel, mass, h, ids, body = (getattr(self, name) for name in self.STATE)
        move_mass, move_h = "mass" not in self.uniform, "h" not in self.uniform
        body_o = _recast(self._spare.get("body"), body)
        pos_o = _recast(self.acc, pos)
        mass_o = _recast(self.rho, mass) if move_mass else mass
        h_o = _recast(self.pressure, h) if move_h else h
        _gather_first(perm, self.dim, pos, mass, h, body, pos_o, mass_o, h_o, body_o, move_mass, move_h)
        vel_o, ids_o = _recast(pos, vel), _recast(mass if move_mass else self.rho, ids)
        _gather_second(perm, self.dim, vel, ids, vel_o, ids_o)
        acc, rho = _recast(vel, self.acc), _recast(ids, self.rho)
        pressure = _recast(h, self.pressure) if move_h else self.pressure
        self.pos, self.vel, self.mass, self.h, self.ids, self.body = pos_o, vel_o, mass_o, h_o, ids_o, body_o
        self.acc, self.rho, self.pressure = acc, rho, pressure
        self._spare["body"] = body
        for name in self.OPTIONAL:
            arr = getattr(self, name)
            if arr is None:
                continue
            spare = self._spare.get(name)
            if spare is None or spare.shape != arr.shape:
                # (a vector's components past dim are zero: the spare's too, never written)
                spare = np.empty_like(arr) if arr.ndim == 1 else component_array(len(arr))
            if arr.ndim == 1:
                _gather(perm, arr, spare)
            else:  # (a vector, vpred: component by component, as vel is stored)
                for k in range(self.dim):
                    _gather(perm, arr[:, k], spare[:, k])
            setattr(self, name, spare)
            self._spare[name] = arr
