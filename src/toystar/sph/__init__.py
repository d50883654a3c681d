"""SPH sums: the traversals (``traversal``, compiled per scheme and kernel by
``build``), the schemes (``schemes``), the all-pairs oracle (``oracle``) and
:func:`evaluate`, a checked entry point to the compiled loops."""

import math
from types import SimpleNamespace

import numpy as np

from ..kernels import get_kernel
from ..neighbours.cells import cell_side, sort_by_cell
from ..particles import component_array
from .build import Traversal, build
from .schemes import SCHEMES


def evaluate(
    pos,
    mass,
    h,
    kernel,
    dim,
    cutoff=None,
    all_pairs=False,
    reach=1,
    k=0.1,
    n=1.0,
    pair_once=False,
    scheme="report",
    standard=None,
    cell_quantile=None,
):
    """Density (eq. 11), pressure (eq. 2) and pressure acceleration (eq. 10).

    Parameters
    ----------
    pos : (N, 3) positions, components beyond ``dim`` zero.
    mass, h : (N,) masses and smoothing lengths.
    kernel : a kernel name of :data:`toystar.kernels.KERNELS`.
    dim : 1, 2 or 3.
    cutoff : interaction radius in units of h; default the kernel's support
        (3 for the Gaussian, inf with ``all_pairs``).
    all_pairs : one cell holding every particle (all pairs visited).
    reach : stencil half-width in cells (cells of side cutoff * h_q / reach,
        h_q the ``cell_quantile`` of h; see
        :func:`toystar.neighbours.cells.cell_side`).
    k, n : polytrope of eq. (2).
    pair_once : use the pair-once loops (a compact kernel at its support or
        the cut Gaussian, reach 1 and the cell list only; see
        :mod:`toystar.sph.traversal`).
    scheme : a name of :data:`toystar.sph.schemes.SCHEMES`.
    standard : for ``scheme = "standard"``: a dict with ``vel`` (N, 3),
        ``alpha_i`` (N,) the particles' viscosity parameters, and ``eos``,
        ``gamma``, ``alpha``, ``beta`` as in the run file (``u`` (N,) with
        ``eos = "adiabatic"``); optional ``balsara``, ``conductivity``
        (default false) and ``gravity`` (0; picks the conductivity's signal
        speed).
    cell_quantile : the quantile of h the cells follow (default
        :data:`toystar.neighbours.cells.CELL_QUANTILE`; tests lower it to make
        many particles large).

    Returns
    -------
    perm : (N,) the cell order; the other outputs are in that order
        (``pos[perm]``).
    rho, pressure : (N,).
    acc : (N, 3).
    With ``scheme = "standard"``: ``(perm, p)``, p holding ``rho``,
    ``pressure``, ``acc``, ``du``, ``vsig``, ``divv``, ``curl`` (N, 3) and
    ``balsara`` in the cell order.
    """
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    mass = np.ascontiguousarray(mass, dtype=np.float64)
    h = np.ascontiguousarray(h, dtype=np.float64)
    npart = len(pos)
    if pos.shape != (npart, 3) or mass.shape != (npart,) or h.shape != (npart,):
        raise ValueError(f"pos must be (N, 3) and mass, h (N,); got {pos.shape}, {mass.shape}, {h.shape}")
    kern = get_kernel(kernel)
    if cutoff is None:
        cutoff = kern.support if kern.support is not None else (math.inf if all_pairs else 3.0)
    if all_pairs:
        cell = math.inf
    else:
        cell = cell_side(h, cutoff, reach, cell_quantile)
    perm, start, lo, nc, cs = sort_by_cell(pos, dim, cell, 4 * npart + 64)
    pos, mass, h = pos[perm], mass[perm], h[perm]
    x, y, z = (np.ascontiguousarray(pos[:, c]) for c in range(3))
    compact = kern.support is not None and cutoff == kern.support
    uniform = bool(h.min() == h.max())
    options = ()
    if scheme == "standard":
        std = standard or {}
        options = SCHEMES[scheme].compile_options(std.get("conductivity", False), std.get("balsara", False))
    loops = build(scheme, kernel, dim, uniform, options)
    cut = compact or (kern.support is None and math.isfinite(cutoff))
    if pair_once and not (cut and reach == 1 and not all_pairs):
        raise ValueError("pair_once needs a finite cutoff (a compact or cut kernel), reach 1 and the cell list")
    t = Traversal(loops, x, y, z, mass, h, (start, lo, nc, cs), reach, cutoff, pair_once)
    p = SimpleNamespace(rho=np.empty(npart), pressure=np.empty(npart), acc=component_array(npart))
    params = SimpleNamespace(k=k, n=n, **(standard or {}))
    if scheme == "standard":
        # vel, u, alpha in the cell order; outputs du and vsig
        for name, key in (("vel", "vel"), ("u", "u"), ("alpha", "alpha_i")):
            value = getattr(params, key, None)
            setattr(p, name, None if value is None else np.ascontiguousarray(value, dtype=np.float64)[perm])
        if p.vel is not None:  # (stored as a run stores it: the loops compiled once)
            p.vel = component_array(npart, p.vel)
        p.vpred, p.upred = p.vel, p.u
        p.du, p.vsig, p.divv = np.empty(npart), np.empty(npart), np.empty(npart)
        params.resolved_gamma = lambda: params.gamma
        params.resolved_gravity = lambda: getattr(params, "gravity", 0.0)
        for key, default in (("viscosity_switch", "none"), ("balsara", False), ("conductivity", False)):
            setattr(params, key, getattr(params, key, default))
    work = SCHEMES[scheme].work_arrays(npart, dim)
    t.keep_partners(work)  # (as a run does: the cut kernel's masks, :meth:`Traversal.keep_partners`)
    SCHEMES[scheme].accelerate(t, p, work, params)
    if scheme == "standard":
        p.curl, p.balsara = work["curl"], work["balsara"]
        return perm, p
    return perm, p.rho, p.pressure, p.acc
