"""The simulation driver: no plotting and no file writing in here.

One force evaluation (:meth:`Simulation.accelerate`) is

    cell sort -> density (eq. 11) -> pressure (eq. 2)
    -> pressure acceleration (eq. 10) -> damping and gravity (eq. 17)

and one step is the chosen integrator around it. Outputs are handed to an
``on_output`` callback (the CLI passes the snapshot writer).
"""

import math
import time as _time

import numba
import numpy as np

from . import eos, warm
from ._numba import pjit, prange, set_threads
from .forces import add_external, add_external_kick, external_potential
from .initial_conditions import file_particles, make_bodies
from .integrators import INTEGRATORS
from .kernels import get_kernel
from .neighbours.cells import cell_side, sort_by_cell
from .particles import as_component_array, component_array
from .sph.build import Traversal, build
from .sph.schemes import SCHEMES


class NumericalError(RuntimeError):
    """The state became non-finite or unphysical; the message says where and why."""


#: particles farther than this many initial extents from the origin count as a blow-up
RUNAWAY_FACTOR = 1.0e4
#: the least memory a particle takes in a run: 141 bytes measured for the 2D
#: fixed-h disc at N = 4e6 (benchmarks/RESULTS.md, session 33); adaptive h,
#: 3D and the pair cache take more
MIN_BYTES_PER_PARTICLE = 140


def check_memory(cfg, memory=None):
    """Refuse, before anything is allocated, a run whose particles cannot fit
    in this machine's memory (``memory`` bytes; default the physical memory,
    where the system says it): N times :data:`MIN_BYTES_PER_PARTICLE` above
    it would end in a MemoryError, or in swapping for hours."""
    import os

    from .config import ConfigError

    if memory is None:
        try:
            memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (AttributeError, ValueError, OSError):  # (no sysconf: not checked)
            return
    n = cfg.n_particles
    need = n * MIN_BYTES_PER_PARTICLE
    if need > memory:
        if cfg.initial_conditions is None:
            i = max(range(len(cfg.body)), key=lambda k: cfg.body[k].n_particles)
            what = f"key 'body[{i}].n_particles' = {cfg.body[i].n_particles}"
        else:
            what = f"key 'initial_conditions' = {cfg.initial_conditions!r}"
        raise ConfigError(
            f"{what}: {n:.3g} particles in all need at least {need / 2**30:.3g} GiB "
            f"({MIN_BYTES_PER_PARTICLE} bytes a particle, the least a run takes); this machine has "
            f"{memory / 2**30:.3g} GiB"
        )


@pjit
def _courant_minima(h, vsig, acc, dim):
    """min_i h_i / v_sig,i over v_sig > 0 and min_i h_i / |a_i| over |a| > 0
    (inf where none): the two particle terms of :meth:`Simulation.courant_dt`
    in one pass, exact at any thread count (a minimum does not depend on the
    order). |a| over the components 0 .. ``dim`` - 1 (the others are zero,
    and are not read: ``acc`` is stored component by component)."""
    m_sig = np.inf
    m_acc = np.inf
    for i in prange(h.shape[0]):
        if vsig[i] > 0.0:
            m_sig = min(m_sig, h[i] / vsig[i])
        a2 = 0.0
        for k in range(3):
            if k < dim:  # (unrolled, as range(dim) would not be)
                a2 += acc[i, k] ** 2
        a = math.sqrt(a2)
        if a > 0.0:
            m_acc = min(m_acc, h[i] / a)
    return m_sig, m_acc


def _above(limits, dt):
    """The limits of :meth:`Simulation.stability_limits` below ``dt``, as
    "name = value, ..."."""
    return ", ".join(f"{name} = {lim:.3g}" for name, lim in limits.items() if dt > lim)


@pjit
def _predict(out, x, a, y):
    """out = x + a y for (N,) arrays, in one pass without temporaries."""
    for i in prange(out.shape[0]):
        out[i] = x[i] + a * y[i]


@pjit
def _predict_vectors(out, x, a, y, dim):
    """out = x + a y for (N, 3) arrays, components 0 .. ``dim`` - 1 (the
    others are zero in x and y, and are left as they are in ``out``)."""
    for i in prange(out.shape[0]):
        for k in range(3):
            if k < dim:  # (unrolled, as range(dim) would not be)
                out[i, k] = x[i, k] + a * y[i, k]


@pjit
def _predict_h(h, divv, dt, dim, h_max):
    """h_i (1 + dt div v_i / d), the factor clipped to [0.5, 2], capped at h_max
    (:meth:`Simulation._solve_h`); returns the smallest and largest new h
    (:func:`toystar.neighbours.cells.cell_side` takes them: two passes
    fewer)."""
    lo = np.inf
    hi = -np.inf
    for i in prange(h.shape[0]):
        factor = min(max(1.0 + dt * divv[i] / dim, 0.5), 2.0)
        value = min(h[i] * factor, h_max)
        h[i] = value
        lo = min(lo, value)
        hi = max(hi, value)
    return lo, hi


class Simulation:
    """A toy-star run built from a validated :class:`~toystar.config.RunConfig`.

    Parameters
    ----------
    cfg : the run configuration.
    particles : optional state to start from (a restart); default the
        initial conditions of ``cfg``.
    time, step : the time and step number of ``particles``.
    resume : if true, ``particles`` already hold density, pressure and
        acceleration of their time (a restart from a snapshot) and are used
        as they are, which makes a restarted run bit-identical to an
        uninterrupted one.
    """

    def __init__(self, cfg, particles=None, time=0.0, step=0, resume=False):
        if particles is None:  # (a restart's particles are in memory already; its file may be gone)
            check_memory(cfg)
        self.cfg = cfg
        self.dim = cfg.dim
        self.kernel = get_kernel(cfg.kernel)
        from_file = cfg.initial_conditions is not None
        self.h = float(particles.h.min()) if (particles is not None and from_file) else cfg.resolved_h()
        self.gravity = cfg.resolved_gravity()
        self.integrator, self.order = INTEGRATORS[cfg.integrator]
        # interaction radius in units of h, and the cell side
        if cfg.kernel == "gaussian":
            self.cutoff = math.inf if cfg.neighbours == "all_pairs" else cfg.gaussian_cutoff
        else:
            self.cutoff = self.kernel.support
        self.compact = self.kernel.support is not None and self.cutoff == self.kernel.support
        if particles is not None:
            self.p = particles
        elif from_file:
            self.p = file_particles(cfg.initial_particles, cfg, self.h)
        else:
            self.p = make_bodies(cfg.body, cfg.dim, cfg.seed, self.h)
            if cfg.adaptive_h:
                # start from each body's mean density: h = eta (V / N)^(1/d)
                start_h = [cfg.eta * cfg.body_spacing(b) for b in cfg.body]
                self.p.h[:] = np.asarray(start_h)[self.p.body]
        self.threads = set_threads(cfg.threads, particles=self.p.n)
        self.p.pos = as_component_array(self.p.pos)  # the loops read the rows of pos.T
        self.p.vel = as_component_array(self.p.vel)  # (the passes over it skip the zero components)
        self.p.dim = self.dim  # (the passes over vectors skip the zero components)
        self.p.bounds = None
        # h is fixed per particle for the whole run (set by the initial
        # conditions or the snapshot), so what depends on it is computed once
        self.uniform_h = bool(self.p.h.min() == self.p.h.max()) and not cfg.adaptive_h
        self._hmax = float(self.p.h.max())
        # (masses are fixed for the run; a reorder leaves equal values in place)
        equal_mass = bool(self.p.mass.min() == self.p.mass.max())
        self.p.uniform = tuple(name for name, same in (("mass", equal_mass), ("h", self.uniform_h)) if same)
        #: cap of an adaptive h (``h_max``: 10 times the largest starting h)
        self.h_max = cfg.h_max if cfg.adaptive_h else self._hmax
        # each pair once (sph.traversal.density_pairs) where it applies: a
        # compact or cut kernel, the cell list, and more than one row of cells
        # to share between threads (2D, 3D); 2x faster than the gather loops
        # there
        self.pair_once = math.isfinite(self.cutoff) and self.dim >= 2 and cfg.neighbours == "cells"
        self.reach = 1 if self.pair_once else self.REACH[self.compact]
        self._cell_size = math.inf if cfg.neighbours == "all_pairs" else cell_side(self.p.h, self.cutoff, self.reach)
        self.scheme_name = cfg.scheme
        self.scheme = SCHEMES[self.scheme_name]
        t_setup = _time.perf_counter()
        options = ()  # (the scheme's compile-time switches)
        if self.scheme_name == "standard":
            options = self.scheme.compile_options(cfg.conductivity, cfg.balsara)
        self.loops = build(self.scheme_name, cfg.kernel, self.dim, self.uniform_h, options)
        # a cold cache: a helper process compiles the force side meanwhile
        warm.start(self)
        self._work = self.scheme.work_arrays(self.p.n, self.dim)
        self._h_work = None  # (the h iteration's brackets and flags: _solve_h)
        self.evolves_u = cfg.eos == "adiabatic"
        self.scheme_description = (
            f"toystar {self.scheme_name} scheme: density summation, "
            + ("ideal gas with the energy equation" if self.evolves_u else "polytropic EOS")
            + (
                f", Monaghan (1997) viscosity alpha = {cfg.alpha:g}, beta = {cfg.beta:g}"
                if cfg.viscosity != "none"
                else ""
            )
            + (
                f", {cfg.viscosity_switch} switch alpha in [{cfg.alpha_min:g}, {cfg.alpha_max:g}]"
                if cfg.viscosity_switch != "none"
                else ""
            )
            + (", Balsara limiter" if cfg.balsara else "")
            + (", Price (2008) conductivity" if cfg.conductivity else "")
            + (", adaptive h (grad-h)" if cfg.adaptive_h else "")
        )
        if self.scheme_name == "standard":
            self._standard_arrays(fresh=not resume)
        self.time = float(time)
        self.step_number = int(step)
        self.last_dt = 0.0  # the step that led to the current state
        self.last_sweeps = 0  # density sweeps of the last adaptive-h solve
        self._scanned = None  # the state check made by the last step's closing kick
        self._first_dt = None
        self._bounded = False  # (run() bounds the steps to t_end: MAX_TIMED_STEPS)
        self._n_bodies = None  # (n_bodies, found once: a particle's body does not change)
        extent = max(
            (
                max(abs(x) for x in b.lower + b.upper)
                if b.shape == "box"
                else math.dist(b.center, [0.0] * self.dim) + b.radius
                for b in cfg.body
            ),
            default=float(np.sqrt(np.einsum("ij,ij->i", self.p.pos, self.p.pos).max())),
        )
        self.runaway_radius = RUNAWAY_FACTOR * max(extent, self.h)
        if not resume:
            self.accelerate(self.p)
            if self.evolves_u and self._isentropic.any():
                # bodies without internal_energy start on the adiabat
                # P = k rho^gamma of their initial SPH density
                u0 = eos.isentropic_internal_energy(self.p.rho, cfg.k, cfg.resolved_gamma())
                self.p.u[:] = np.where(self._isentropic[self.p.body], u0, self.p.u)
                self.accelerate(self.p)
        #: seconds of the set-up: compiling the loops (or loading them from
        #: numba's cache) and the first force evaluation
        self.setup_seconds = _time.perf_counter() - t_setup
        #: (time, :meth:`stability_limits`, Courant step) of the last good state: the
        #: start, then each output of :meth:`run` (a blown-up state's own
        #: densities and signal speeds say nothing of the dt that led there)
        self._good_limits = self._limits_now()

    def _standard_arrays(self, fresh):
        """The standard scheme's per-particle arrays (:class:`~toystar.particles.Particles`)."""
        p, n, cfg = self.p, self.p.n, self.cfg
        p.du = np.zeros(n) if p.du is None else p.du
        p.vsig = np.zeros(n) if p.vsig is None else p.vsig
        p.divv = np.zeros(n) if p.divv is None else p.divv
        if p.alpha is None:
            # a switch starts at alpha_max, so a shock present at t = 0 is captured
            start = cfg.alpha_max if cfg.viscosity_switch != "none" else cfg.alpha
            p.alpha = np.full(n, start if cfg.viscosity != "none" else 0.0)
        if cfg.viscosity_switch != "none":
            p.dalpha = np.zeros(n) if p.dalpha is None else p.dalpha
        if not self.evolves_u:
            p.u = None  # a snapshot's InternalEnergies of a polytrope are derived, not state
        elif p.u is None and not cfg.body:
            p.u = np.zeros(n)  # (initial_conditions without InternalEnergies: set isentropic below)
        elif p.u is None:
            given = np.array([b.internal_energy if b.internal_energy is not None else 0.0 for b in cfg.body])
            p.u = given[p.body].astype(np.float64)
        if not fresh:
            self._isentropic = np.zeros(1, bool)
        elif cfg.initial_conditions is not None:
            # a file without InternalEnergies starts isentropic, one with them as given
            self._isentropic = np.full(int(p.body.max()) + 1, cfg.initial_particles.u is None)
        else:
            self._isentropic = np.array([b.internal_energy is None for b in cfg.body])

    # ---- physics ------------------------------------------------------------
    #: stencil half-width in cells of the gather loops (cells are interaction
    #: radius / reach wide), by kernel kind; the pair-once loops (2D, 3D)
    #: take reach 1. Measured at N = 1e6 (2D) and 3e5 (3D): the branch-free
    #: loops of compact kernels run fastest with reach 1 (long contiguous rows
    #: vectorise best: 0.15 s against 0.17 s a step with reach 2); the cut
    #: Gaussian's gather loop (1D) with reach 2 (fewer candidates: 0.21 s
    #: against 0.25 s, measured in 2D before it went pair-once).
    REACH = {True: 1, False: 2}

    def cell_size(self, p=None, extent=None):
        """Smallest cell side (:func:`toystar.neighbours.cells.cell_side`): the
        interaction radius of a high quantile of h over the reach; inf for
        all pairs. An adaptive h takes it from ``p``'s current h (whose
        smallest and largest values are ``extent``, where known)."""
        if self.cfg.adaptive_h and p is not None and math.isfinite(self._cell_size):
            return cell_side(p.h, self.cutoff, self.reach, extent=extent)
        return self._cell_size

    def accelerate(self, p, lag=0.0, kick=None):
        """Fill ``p.rho``, ``p.pressure`` and ``p.acc`` for the current state;
        with ``kick``, then v += kick a (the leapfrog's closing kick), in the
        external forces' pass (:func:`toystar.forces.add_external_kick`).

        ``lag``: time from the last force evaluation to the velocities held
        (the leapfrog's half step); the standard scheme's forces see the
        predicted v + lag a and u + lag du/dt (second order for velocity-
        dependent forces, as in GADGET-2's kick-drift-kick).

        Reorders the particle arrays by cell first (stable counting sort), so
        neighbours are close in memory, then runs the scheme's loops
        (:mod:`toystar.sph.schemes`), pair-once where they apply
        (:attr:`pair_once`) and gather otherwise, and adds damping and
        gravity (eq. 17).
        """
        if self.scheme_name == "standard":
            if p.vpred is None or p.vpred.shape != p.vel.shape:
                p.vpred = component_array(p.n)  # (zeros: the components past dim stay so)
            _predict_vectors(p.vpred, p.vel, lag, p.acc, self.dim)
            if self.evolves_u:
                if p.upred is None or p.upred.shape != p.u.shape:
                    p.upred = np.empty_like(p.u)
                _predict(p.upred, p.u, lag, p.du)
        if self.cfg.adaptive_h:
            t = self._solve_h(p, dt=2.0 * lag)
            self.scheme.forces(t, p, self._work, self.cfg, adaptive=True, dt=2.0 * lag)
        else:
            t = self._traversal(p, self.cell_size(p))
            t.keep_partners(self._work, self.cfg.pair_cache)  # (a cut kernel's, for the force loop)
            if self.scheme_name == "standard":  # (2 lag: the time since the last evaluation)
                self.scheme.accelerate(t, p, self._work, self.cfg, dt=2.0 * lag)
            else:
                self.scheme.accelerate(t, p, self._work, self.cfg)
        if kick is None:
            add_external(p.acc, p.pos, p.vel, self.cfg.damping, self.gravity, p.dim)
        else:
            self._scanned = add_external_kick(p.acc, p.pos, p.vel, self.cfg.damping, self.gravity, kick, p.dim)

    def _traversal(self, p, cell):
        """Sort the particles into cells of side ``cell`` and return the
        :class:`~toystar.sph.build.Traversal`."""
        bounds, p.bounds = p.bounds, None  # (the drift's, consumed)
        perm, start, lo, nc, cs = sort_by_cell(p.pos, self.dim, cell, max(4 * p.n, 64), bounds)
        p.reorder(perm)
        x, y, z = p.pos.T
        return Traversal(self.loops, x, y, z, p.mass, p.h, (start, lo, nc, cs), self.reach, self.cutoff, self.pair_once)

    #: relative change of h below which the h-rho iteration has converged
    #: (Phantom's tolh) and the most sweeps it may take
    H_TOLERANCE = 1e-4
    H_ITERATIONS = 50
    #: a Newton step of at most this relative size converges the particle:
    #: its error after the step is of order (dh / h)^2 h, below 1e-5 h
    #: (:func:`toystar.sph.schemes.standard.newton_h`)
    H_ACCEPT = 1e-3

    def _solve_h(self, p, dt=0.0):
        """h_i = eta (m_i / rho_i)^(1/d) with the density, by Newton-Raphson
        sweeps of the density loop (:func:`toystar.sph.schemes.standard.newton_h`,
        then :func:`~toystar.sph.schemes.standard.newton_h_subset`).
        Returns the traversal of the converged h.

        The sweeps start from h predicted over the ``dt`` since the last
        evaluation with that evaluation's div v: dh/dt = (h / d) div v (from
        h ~ rho^(-1/d) and the continuity equation), the factor clipped to
        [0.5, 2]. The first sweep sorts the particles into cells of that h
        (:meth:`cell_size`) and sums every density. A particle whose Newton
        step is below ``H_TOLERANCE`` h keeps its h; one whose step is a
        Newton step below ``H_ACCEPT`` h takes it and has converged (its
        density carried to the new h to first order); the others, about
        0.1% of them after the first sweep in disc2d-full, are summed again
        by a later sweep, on the same cells (a density depends on its own
        h alone), and the next Newton step takes only those. ``last_sweeps``
        counts the sweeps taken."""
        n = p.n
        extent = None
        if dt > 0.0 and p.divv is not None:
            extent = _predict_h(p.h, p.divv, dt, self.dim, self.h_max)
        t = self._traversal(p, self.cell_size(p, extent))
        t.keep_partners(self._work, self.cfg.pair_cache)  # (for the force loop)
        # each particle's bracket of the root, whether it must be summed
        # again, and whether its h changed since the traversal's: set by the
        # first sweep (newton_h), kept from step to step
        if self._h_work is None or len(self._h_work[0]) != n:
            self._h_work = (np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_), np.empty(n, dtype=np.bool_))
        lo, hi, active, took = self._h_work
        self.scheme.density(t, p, self._work, self.cfg)
        sch, subset = self.loops.scheme, None
        for sweep in range(self.H_ITERATIONS):
            args = (
                p.h,
                p.mass,
                p.rho,
                self._work["drho_dh"],
                self.cfg.eta,
                self.H_TOLERANCE,
                self.H_ACCEPT,
                self.h_max,
                lo,
                hi,
                active,
                took,
            )
            unconverged = sch.newton_h(*args) if subset is None else sch.newton_h_subset(subset, *args)
            self.last_sweeps = sweep + 1
            changed = np.flatnonzero(took) if subset is None else subset[took[subset]]
            if len(changed):  # (the traversal takes the new h: 1 / h, and which particles are large)
                took[changed] = False
                t = t.with_h(p.h, changed)
            if unconverged == 0:
                return t
            if sweep + 1 < self.H_ITERATIONS:
                subset = np.flatnonzero(active) if subset is None else subset[active[subset]]
                self.scheme.density(t, p, self._work, self.cfg, subset=subset)
        ids = p.ids[active][:10].tolist()
        if np.isfinite(p.h[active]).all():
            cause = "particles on top of each other or a density far from smooth"
        else:
            cause = "a non-finite h (NaN or inf), from a non-finite density, div v or position"
        raise NumericalError(
            f"the smoothing length did not converge in {self.H_ITERATIONS} sweeps at step {self.step_number} "
            f"(t = {self.time:g}) for {int(active.sum())} particles (ids {ids}; h = {p.h[active][:3].tolist()}); "
            f"likely cause: {cause}"
        )

    def signal_speeds(self):
        """Signal speed of every particle: the standard scheme's v_sig of the
        last force evaluation, or 2 c of the polytrope (eq. 2) for the report
        scheme (non-finite densities count as 0)."""
        p = self.p
        if p.vsig is not None:
            return p.vsig
        with np.errstate(invalid="ignore", over="ignore"):
            c = eos.sound_speed(np.where(np.isfinite(p.rho) & (p.rho > 0), p.rho, 0.0), self.cfg.k, self.cfg.n)
        return 2.0 * c

    @property
    def sound_limit(self):
        """C of the sound limit dt < C h / c (c = v_sig / 2): the kernel's
        :attr:`~toystar.kernels.Kernel.sound_limit` in this dimension (in 2D
        and 3D 1.0 for the cubic spline, the Gaussian and the quintic, 0.8,
        0.7, 0.6 for Wendland C2, C4, C6; 0.1-0.4 less in 1D: measured on
        the undamped report star, toystar.kernels). ``courant`` h / v_sig,
        the accurate step of dt = "courant", is 0.15 h / c by default."""
        return self.kernel.sound_limit[self.dim - 1]

    @property
    def sound_name(self):
        """The sound limit's name in :meth:`stability_limits`."""
        return f"sound ({self.sound_limit:g} h / c)"

    def stability_limits(self):
        """The largest stable fixed step of each term, by name: sound
        (:attr:`sound_limit` h / c, with c = v_sig / 2), gravity (2 / sqrt(g):
        the leapfrog's limit for the oscillation of the linear gravity,
        omega dt < 2) and damping (2 / eps: the explicit kick of -eps v
        amplifies once eps dt > 2)."""
        p = self.p
        limits = {}
        vs = self.signal_speeds()
        ok = np.isfinite(vs) & (vs > 0)
        if ok.any():
            limits[self.sound_name] = float(np.min(self.sound_limit * p.h[ok] / (0.5 * vs[ok])))
        if self.gravity > 0:
            limits["gravity (2 / sqrt(g))"] = 2.0 / math.sqrt(self.gravity)
        if self.cfg.damping > 0:
            limits["damping (2 / eps)"] = 2.0 / self.cfg.damping
        return limits

    def unstable_step(self):
        """For a fixed dt: the terms whose stability limit of the current
        state dt exceeds, as "sound (1 h / c) = 0.0496, ..." ("" when none;
        a time-bounded run's Courant steps keep within them)."""
        return "" if self.cfg.timed else _above(self.stability_limits(), self.cfg.dt)

    def _limits_now(self):
        """(time, :meth:`stability_limits`, the Courant step ``courant``
        min h / v_sig) of the current state, for :meth:`_check`."""
        limits = self.stability_limits()
        sound = limits.get(self.sound_name, math.inf)  # (sound_limit min h / (v_sig / 2))
        return self.time, limits, self.cfg.courant * sound / (2.0 * self.sound_limit)

    def courant_dt(self):
        """The step of ``dt = "courant"``: the smallest of

        - C h_i / v_sig,i, the signal-velocity Courant condition (Monaghan
          1997, sec. 4; C = ``courant``),
        - 0.25 sqrt(h_i / |a_i|), the force condition (Monaghan 1992, eq. 2.9),
        - 0.5 / sqrt(g) for the linear gravity and 1 / eps for the damping
          (half their stability limits).
        """
        p, cfg = self.p, self.cfg
        dt = math.inf
        m_sig, m_acc = _courant_minima(p.h, np.ascontiguousarray(self.signal_speeds()), p.acc, self.dim)
        if math.isfinite(m_sig):
            dt = min(dt, cfg.courant * m_sig)
        if math.isfinite(m_acc):
            dt = min(dt, 0.25 * math.sqrt(m_acc))
        if self.gravity > 0:
            dt = min(dt, 0.5 / math.sqrt(self.gravity))
        if cfg.damping > 0:
            dt = min(dt, 1.0 / cfg.damping)
        return dt

    #: a Courant step below this fraction of the run's first step has collapsed
    COLLAPSE = 1e-6
    #: the most steps to t_end that :meth:`run`'s first Courant step may imply
    #: (a billion steps of 100 particles take about a day on one core); the
    #: benchmarks, which step a run with t_end = 1e9 a few times through
    #: :meth:`advance`, are not bounded
    MAX_TIMED_STEPS = 1e9

    def next_output_time(self):
        """The first output time (a multiple of ``output_interval``, or
        ``t_end``) after the current time."""
        cfg = self.cfg
        k = math.floor(self.time / cfg.output_interval * (1 + 1e-12)) + 1
        return min(k * cfg.output_interval, cfg.t_end)

    def _timed_step(self):
        """dt of the next step of a time-bounded run and whether it lands on
        an output time: the Courant step, shortened to land exactly on the
        next output time or t_end (two equal steps where one would leave a
        sliver)."""
        dt = self.courant_dt()
        if math.isnan(dt) or dt <= 0.0:  # (a signal speed or force that overflowed: no step is stable)
            self._collapsed(dt)
        if math.isinf(dt):  # (no signal speed, force, gravity or damping to bound it)
            dt = self.cfg.output_interval
        if self._first_dt is None:
            self._first_dt = dt
            if self._bounded and (self.cfg.t_end - self.time) / dt > self.MAX_TIMED_STEPS:
                self._too_many_steps(dt)
        if dt < self.COLLAPSE * self._first_dt:
            self._collapsed(dt)
        target = self.next_output_time()
        remaining = target - self.time
        if dt >= remaining:
            return remaining, target
        if 2.0 * dt > remaining:
            return 0.5 * remaining, None
        return dt, None

    def _too_many_steps(self, dt):
        vs = self.signal_speeds()
        raise NumericalError(
            f"the first Courant step, {dt:.3g}, would take {(self.cfg.t_end - self.time) / dt:.3g} steps to "
            f"t_end = {self.cfg.t_end:g} (at most {self.MAX_TIMED_STEPS:.0e}); likely cause: signal speeds up to "
            f"{float(np.max(vs)):.3g} for h down to {float(np.min(self.p.h)):.3g}: check "
            f"{self._inputs('internal_energy and velocity')}, k, n and the masses, or a shorter t_end"
        )

    def _inputs(self, keys):
        """Where a run's starting ``keys`` ("velocity", "internal_energy and
        velocity") come from, for a message: the bodies, or the file."""
        if self.cfg.initial_conditions is None:
            return f"the bodies' {keys}"
        names = {"velocity": "Velocities", "internal_energy and velocity": "InternalEnergies and Velocities"}
        return f"the initial_conditions file's {names[keys]}"

    def _collapsed(self, dt):
        p = self.p
        vs = self.signal_speeds()
        ratio = p.h / np.maximum(vs, 1e-300)
        worst = np.argsort(ratio)[:5]
        first = "" if self._first_dt is None else f" (first step {self._first_dt:.3g})"
        if math.isnan(dt) or dt <= 0.0:
            with np.errstate(over="ignore", invalid="ignore"):
                a = float(np.max(np.abs(p.acc)))
            cause = (
                f"signal speeds (up to {float(np.max(vs)):.3g}) or accelerations (up to {a:.3g}) so large that "
                f"the step's arithmetic overflows: check {self._inputs('internal_energy and velocity')}, and k, n "
                "and the masses"
            )
        else:
            cause = (
                "particles collapsing onto each other or a shock too strong for the resolution (raise alpha or "
                "the particle count)"
            )
        raise NumericalError(
            f"the Courant step collapsed to {dt:.3g}{first} at step {self.step_number} (t = {self.time:g}); "
            f"smallest h / v_sig at ids {p.ids[worst].tolist()} (h = {p.h[worst[0]]:.3g}, v_sig = "
            f"{vs[worst[0]]:.3g}); likely cause: {cause}"
        )

    def step(self, dt=None):
        """Advance one time step: the fixed dt, or ``dt`` (a time-bounded run),
        on this run's :attr:`threads` (numba's thread count belongs to the
        calling Python thread: another Simulation made since this one, or
        another Python thread stepping it, may have left a different one)."""
        if numba.get_num_threads() != self.threads:
            numba.set_num_threads(self.threads)
        if dt is None:
            self.integrator(self.p, self.cfg.dt, self.accelerate)
            self.time = (self.step_number + 1) * self.cfg.dt
            self.last_dt = self.cfg.dt
        else:
            self.integrator(self.p, dt, self.accelerate)
            self.time += dt
            self.last_dt = dt
        self.step_number += 1
        self._check()
        self._scanned = None

    def _check(self):
        """Raise :class:`NumericalError` on non-finite values or runaway particles."""
        p = self.p
        # the step's closing kick scanned the final positions and accelerations
        # (toystar.forces.add_external_kick)
        nbad, r2max = self._scanned
        if nbad == 0 and r2max <= self.runaway_radius**2:
            return
        r2 = np.einsum("ij,ij->i", p.pos, p.pos)
        a2 = np.einsum("ij,ij->i", p.acc, p.acc)
        if nbad:
            which = ~(np.isfinite(r2) & np.isfinite(a2))
            what = "non-finite positions or accelerations"
        else:
            which = r2 > self.runaway_radius**2
            what = f"particles beyond {self.runaway_radius:g} ({RUNAWAY_FACTOR:g} times the initial extent)"
        ids = p.ids[which][:10].tolist()
        t_good, limits, courant = self._good_limits
        terms = _above(limits, self.last_dt)
        if terms:
            cause = f"dt = {self.last_dt:g} is above the stability limit of {terms} (at t = {t_good:g})"
            cause += "; use a smaller dt"
            if not self.cfg.timed:
                cause += ' or dt = "courant"'
        else:
            within = "dt is within the stability limits"
            if self.last_dt > courant:  # (stable, though not accurate: worth saying, not blaming)
                within += f", though above the Courant step {self.cfg.courant:g} h / v_sig = {courant:.3g}"
            v = p.vel[which]
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                top = np.abs(v).max(axis=1)  # (scaled, so that |v| = 1e300 does not overflow)
                speed = top * np.sqrt(np.einsum("ij,ij->i", v / top[:, None], v / top[:, None]))
            speed = np.where(top == 0.0, 0.0, speed)
            finite = np.isfinite(speed)
            moving = (
                f"the fastest of these particles moves at |v| = {float(speed[finite].max()):.3g}"
                if finite.any()
                else "their velocities are not finite"
            )
            cause = (
                f"unknown ({within}); {moving}: check {self._inputs('velocity')}, and the run file's k, n, masses "
                "and smoothing length"
            )
        raise NumericalError(
            f"{what} at step {self.step_number} (t = {self.time:g}) for {int(which.sum())} particles "
            f"(ids {ids}); likely cause: {cause}"
        )

    # ---- driving ------------------------------------------------------------
    def finished(self):
        """Whether the run has reached its end (``steps``, or ``t_end``)."""
        if self.cfg.timed:
            return self.time >= self.cfg.t_end
        return self.step_number >= self.cfg.steps

    def advance(self):
        """One step; returns True when it ends on a regular output (every
        ``output_every`` steps, or an output time)."""
        if self.cfg.timed:
            dt, landed = self._timed_step()
            self.step(dt)
            if landed is not None:
                self.time = landed  # exactly on the output time
            return landed is not None
        self.step()
        return self.step_number % self.cfg.output_every == 0

    def run(self, on_output=None, progress=None, should_stop=None, on_diagnostics=None):
        """Step to the end, calling ``on_output(self)`` at every output.

        Outputs: every ``output_every`` steps (fixed dt) or at every multiple
        of ``output_interval`` and at ``t_end`` (dt = "courant"), and at the
        end. ``on_output`` is also called for the initial state when starting
        from step 0. ``progress(x)`` is told of each step (x = 1 step, or the
        step's dt for a time-bounded run); ``should_stop()`` is polled after
        each step (signal handling): when it returns true the run writes an
        output and returns early. ``on_diagnostics(self)`` is called after
        every ``diagnostics_every`` steps that are not outputs (a writer
        records the row of :meth:`diagnostics` there, as at each output).
        Returns True if the run reached its end.
        A time-bounded run whose first Courant step would take more than
        :attr:`MAX_TIMED_STEPS` steps to ``t_end`` stops before that step
        with a :class:`NumericalError` (a run that would never end).
        """
        if on_output and self.step_number == 0:
            on_output(self)
        self._bounded = True  # (MAX_TIMED_STEPS)
        every = self.cfg.diagnostics_every if on_diagnostics else None
        while not self.finished():
            regular = self.advance()
            if progress:
                progress(self.last_dt if self.cfg.timed else 1)
            done = self.finished()
            stop = bool(should_stop and should_stop())
            if on_output and (regular or done or stop):
                on_output(self)
                self._good_limits = self._limits_now()  # (_check passed: a good state)
            elif every and self.step_number % every == 0:
                on_diagnostics(self)
            if stop and not done:
                return False
        return True

    # ---- diagnostics ----------------------------------------------------------
    @property
    def n_bodies(self) -> int:
        """The bodies the particles came from (``body`` 0 .. n_bodies - 1)."""
        if self._n_bodies is None:
            self._n_bodies = int(self.p.body.max()) + 1 if self.p.n else 0
        return self._n_bodies

    def body_diagnostics(self) -> list:
        """One row per body of the current state (what a collision's
        analysis follows): its particles ``n_particles``, ``mass`` M_b =
        sum_b m, centre of mass (x, y, z) = sum_b m r / M_b, bulk velocity
        (vx, vy, vz) = sum_b m v / M_b, and its ``kinetic`` sum_b m v^2 / 2
        and ``thermal`` sum_b m u energies (u as in :meth:`diagnostics`),
        each sum over the particles that started in body b."""
        p = self.p
        nb, b, m = self.n_bodies, p.body, p.mass
        sums = lambda w: np.bincount(b, weights=w, minlength=nb)  # noqa: E731
        mass = sums(m)
        count = np.bincount(b, minlength=nb)
        per = np.where(mass > 0.0, mass, 1.0)  # (a body id a file left empty: its centre 0)
        u = p.u if self.evolves_u else eos.internal_energy(p.rho, self.cfg.k, self.cfg.n)
        centre = [sums(m * p.pos[:, c]) / per if c < self.dim else np.zeros(nb) for c in range(3)]
        bulk = [sums(m * p.vel[:, c]) / per if c < self.dim else np.zeros(nb) for c in range(3)]
        kin = 0.5 * sums(m * sum(p.vel[:, c] ** 2 for c in range(self.dim)))
        therm = sums(m * u)
        rows = []
        for k in range(nb):
            row = {"step": self.step_number, "time": self.time, "body": k, "n_particles": int(count[k])}
            row.update({"mass": float(mass[k]), "kinetic": float(kin[k]), "thermal": float(therm[k])})
            row.update({name: float(a[k]) for name, a in zip(("x", "y", "z"), centre, strict=True)})
            row.update({name: float(a[k]) for name, a in zip(("vx", "vy", "vz"), bulk, strict=True)})
            rows.append(row)
        return rows

    def diagnostics(self) -> dict:
        """Energies and momenta of the current state.

        kinetic = sum m v^2 / 2; thermal = sum m u with u the evolved
        internal energy (eos = "adiabatic") or the polytrope's n k rho^(1/n)
        (eos.internal_energy); potential = sum m g r^2 / 2 (the potential of
        the -g r force of eq. 17); momentum = sum m v; angular momentum =
        sum m r x v (3 components; only z is non-zero in 2D).

        By components up to ``dim`` (those past it are zero in a run's
        vectors), each a pass over (N,) columns: at N = 1e6 in 2D some 30 ms,
        against 80 for the (N, 3) products and np.cross of session 34
        (benchmarks/RESULTS.md, session 35), so that ``diagnostics_every``
        costs less than a step.
        """
        p = self.p
        m = p.mass
        d = self.dim
        x = [p.pos[:, c] for c in range(d)]
        v = [p.vel[:, c] for c in range(d)]
        mv = [m * vc for vc in v]  # (the momentum density m v, by component)
        kin = 0.5 * sum(float(np.sum(mv[c] * v[c])) for c in range(d))
        if self.evolves_u:
            therm = float(np.sum(m * p.u))
        else:
            therm = float(np.sum(m * eos.internal_energy(p.rho, self.cfg.k, self.cfg.n)))
        pot = external_potential(p.pos, m, self.gravity)
        mom = [float(np.sum(c)) for c in mv] + [0.0] * (3 - d)

        def moment(a, b):  # sum m (r_a v_b - r_b v_a), the (a, b) component of r x v
            return float(np.sum(x[a] * mv[b] - x[b] * mv[a]))

        ang = [moment(1, 2), moment(2, 0), moment(0, 1)] if d == 3 else [0.0, 0.0, moment(0, 1) if d == 2 else 0.0]
        return {
            "step": self.step_number,
            "time": self.time,
            "dt": self.last_dt,
            "kinetic": kin,
            "thermal": therm,
            "potential": pot,
            "total": kin + therm + pot,
            "px": mom[0],
            "py": mom[1],
            "pz": mom[2],
            "Lx": ang[0],
            "Ly": ang[1],
            "Lz": ang[2],
        }
