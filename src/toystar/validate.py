"""The physics runs behind ``toystar validate`` (:mod:`toystar.validation`
assembles them into cases, tolerances and figures) and behind the tests,
which run each at a cheap resolution.

- equilibrium: a star relaxed with damping against eq. (20)
  (:func:`equilibrium_l1`, fixed or adaptive h; :func:`relaxed_star`).
- linear modes: a relaxed star given the velocity field of an exact mode
  (:mod:`toystar.exact.modes`), frequency measured (:func:`linear_mode`).
- breathing mode at fixed h (the report's physics, :func:`breathing_mode`):
  with the Gaussian within 2% in 1, 2 and 3D; the cubic spline runs +1.7%
  fast at every N (at h = 1.3 spacings; +1.4% to +2.0% for 1 to 2
  spacings): a fixed h breaks the scale invariance of the SPH sums that
  makes the homologous mode exact with an adaptive h (+0.01% there;
  docs/equations.md), so the error is the kernel's, not the resolution's.
- energy: leapfrog without damping, energy error at dt, dt/2, dt/4.
- Sod shock tube (:func:`sod`) and the head-on collision (:func:`collision`).
"""

import copy
import math

import numpy as np

from .analysis import l1_density_error, radii_from_centre
from .config import parse_config
from .exact.polytrope import breathing_omega
from .simulation import Simulation


def spaced_h(n, dim, radius=0.75, factor=1.3):
    """h as ``factor`` mean spacings of n particles in a d-ball of ``radius``."""
    vol = {1: 2 * radius, 2: math.pi * radius**2, 3: 4.0 / 3.0 * math.pi * radius**3}[dim]
    return factor * (vol / n) ** (1.0 / dim)


def equilibrium_l1(kernel, n, dim=2, t_end=8.0, smoothing="fixed"):
    """L1 density error (eq. 20) of a star of n particles relaxed to ``t_end``.

    Report runs 4 and 5 (M = 2, R = 0.75, k = 0.1, n = 1, damping 1,
    eq. 22 gravity) with h = 1.3 spacings and dt = 0.25 h / 0.8 (below the
    Courant limit for the central sound speed 0.67 of the 2D star), or
    with ``smoothing = "adaptive"`` (:func:`relaxed_star`).
    """
    if smoothing == "adaptive":
        sim = relaxed_star(dim, n, kernel, "adaptive", 1.0, t_end)
        p = sim.p
        return l1_density_error(p.pos, p.mass, p.rho, sim.gravity, 0.75, sim.cfg.k, sim.cfg.n)
    h = spaced_h(n, dim)
    dt = min(0.04, 0.25 * h / 0.8)
    cfg = parse_config(
        {
            "dim": dim,
            "kernel": kernel,
            "smoothing_length": h,
            "dt": dt,
            "steps": int(round(t_end / dt)),
            "output_every": 1,
            "body": [{"n_particles": n, "radius": 0.75}],
        }
    )
    sim = Simulation(cfg)
    sim.run()
    p = sim.p
    return l1_density_error(p.pos, p.mass, p.rho, sim.gravity, 0.75, cfg.k, cfg.n)


#: radius of the validation stars (report runs 4 and 5)
STAR_RADIUS = 0.75


def _star_keys(dim, n_particles, kernel, smoothing, poly_n):
    """Run-file keys of a validation star: M = 2, R = 0.75, k = 0.1, eq. (22)
    gravity; in 1D an evenly spaced start (random close pairs need a far
    smaller step), in 2D and 3D random points (they relax to a glass; a
    lattice start keeps a crystal whose shear rigidity makes the bar mode 2%
    fast); h = 1.3 spacings ("fixed") or adaptive with the kernel's eta;
    dt = 0.2 h / 0.8 (h of the mean spacing)."""
    from .kernels import KERNELS

    keys = {
        "dim": dim,
        "kernel": kernel,
        "n": poly_n,
        "output_every": 1,
        "body": [{"n_particles": n_particles, "radius": STAR_RADIUS, "lattice": "hexagonal" if dim == 1 else "random"}],
    }
    if smoothing == "adaptive":
        keys["smoothing_length"] = "adaptive"
        h = spaced_h(n_particles, dim, factor=KERNELS[kernel].eta)
    else:
        h = spaced_h(n_particles, dim)
        keys["smoothing_length"] = h
    keys["dt"] = min(0.02, 0.2 * h / 0.8)
    return keys


_RELAXED = {}


#: damping of the relaxations of :func:`relaxed_star`: near critical for the
#: sloshing and breathing modes (omega = 1.3 and 2.5 in 2D), so after t = 8
#: the residual motion is ~1e-4 of the sound speed (eps = 1, the report's,
#: leaves ~2% of the initial breathing)
RELAX_DAMPING = 2.5


def relaxed_star(dim, n_particles, kernel="cubic", smoothing="adaptive", poly_n=1.0, t_relax=8.0):
    """A star relaxed with damping (:data:`RELAX_DAMPING`) to ``t_relax``
    with Courant steps (a random start has close pairs that a fixed step
    would not survive): the Simulation at its end (cached; callers copy the
    particles)."""
    key = (dim, n_particles, kernel, smoothing, poly_n, t_relax)
    if key not in _RELAXED:
        keys = _star_keys(dim, n_particles, kernel, smoothing, poly_n)
        del keys["dt"], keys["output_every"]
        timed = {"dt": "courant", "t_end": t_relax, "output_interval": t_relax, "damping": RELAX_DAMPING}
        if smoothing != "adaptive":
            keys["smoothing_length"] = float(keys["smoothing_length"])
        sim = Simulation(parse_config({**keys, **timed}))
        sim.run()
        _RELAXED[key] = sim
    return _RELAXED[key]


def linear_mode(dim, l, k, n_particles, kernel="cubic", smoothing="adaptive", poly_n=1.0, periods=2.0, amplitude=0.01):
    """Measured and exact angular frequency of the linear mode (l, k)
    (:mod:`toystar.exact.modes`) of a relaxed star.

    The relaxed star (:func:`relaxed_star`) gets v = eps grad psi, with
    max |v| = ``amplitude`` times the central sound speed, and runs without
    damping for ``periods`` periods of the exact mode. The mode's amplitude
    q(t) = sum m v . grad psi / sum m |grad psi|^2 (the velocity projected
    on the mode's field, psi centred on the centre of mass) is fitted with
    a cos(omega t) + b sin(omega t) + c. Returns (omega, omega_exact, t, q).
    """
    from scipy.optimize import curve_fit

    from .exact.modes import mode_omega, mode_shape

    relaxed = relaxed_star(dim, n_particles, kernel, smoothing, poly_n)
    g = relaxed.gravity
    omega = mode_omega(l, k, poly_n, dim, g)
    keys = _star_keys(dim, n_particles, kernel, smoothing, poly_n)
    steps = int(round(periods * 2 * math.pi / omega / keys["dt"]))
    p = copy.deepcopy(relaxed.p)
    p.vel[:] = 0.0

    def projection(q):
        centre = (q.mass[:, None] * q.pos).sum(0) / q.mass.sum() if l != 1 else np.zeros(3)
        _, grad = mode_shape(q.pos - centre, l, k, poly_n, dim, STAR_RADIUS)
        weight = q.mass * np.einsum("ij,ij->i", grad, grad)
        return grad, float(np.sum(q.mass * np.einsum("ij,ij->i", q.vel, grad)) / np.sum(weight))

    grad, _ = projection(p)
    c0 = math.sqrt(g * STAR_RADIUS**2 / (2.0 * poly_n))
    p.vel[:] = amplitude * c0 / np.abs(grad).max() * grad
    free = Simulation(parse_config({**keys, "steps": steps, "damping": 0.0}), particles=p)
    t, q = [], []
    free.run(on_output=lambda s: (t.append(s.time), q.append(projection(s.p)[1])))
    t, q = np.array(t), np.array(q)

    def model(t, a, b, c, w):
        return a * np.cos(w * t) + b * np.sin(w * t) + c

    (_, _, _, w), _ = curve_fit(model, t, q, p0=[q[0], 0.0, 0.0, omega])
    return abs(float(w)), omega, t, q


def energy_drift(dt, n=200, t_end=2.0):
    """Largest relative change of the total energy over a run without damping."""
    cfg = parse_config(
        {
            "damping": 0.0,
            "dt": dt,
            "steps": int(round(t_end / dt)),
            "output_every": 1,
            "smoothing_length": spaced_h(n, 2),
            "body": [{"n_particles": n}],
        }
    )
    sim = Simulation(cfg)
    e = []
    sim.run(on_output=lambda s: e.append(s.diagnostics()["total"]))
    return float(np.max(np.abs(np.array(e) - e[0])) / abs(e[0]))


def breathing_mode(n_particles, dim=2, poly_n=1.0, kernel="cubic", alpha=0.05, periods=3.0):
    """Measured and exact angular frequency of the breathing mode.

    A star is relaxed with damping (t = 8), then damping is switched off and
    every particle gets v = alpha r. The mass-weighted rms radius, which for
    homologous motion is proportional to R(t), is fitted with
    c + A sin(omega t + phi) over ``periods`` periods.

    Returns (omega_measured, omega_exact).
    """
    from scipy.optimize import curve_fit

    h = spaced_h(n_particles, dim)
    base = {
        "dim": dim,
        "kernel": kernel,
        "n": poly_n,
        "smoothing_length": h,
        "dt": min(0.02, 0.2 * h / 0.8),
        "output_every": 1,
        "body": [{"n_particles": n_particles, "radius": 0.75}],
    }
    relax = parse_config({**base, "steps": int(round(8.0 / base["dt"])), "damping": 1.0})
    sim = Simulation(relax)
    sim.run()
    omega = breathing_omega(sim.gravity, poly_n, dim)
    t_end = periods * 2 * math.pi / omega
    free = parse_config({**base, "steps": int(round(t_end / base["dt"])), "damping": 0.0})
    p = sim.p
    p.vel[:] = alpha * p.pos
    osc = Simulation(free, particles=p)
    t, rms = [], []

    def record(s):
        r = radii_from_centre(s.p.pos, s.p.mass)
        t.append(s.time)
        rms.append(math.sqrt(float(np.sum(s.p.mass * r * r) / s.p.mass.sum())))

    osc.run(on_output=record)
    t, rms = np.array(t), np.array(rms)
    guess = [rms.mean(), (rms.max() - rms.min()) / 2, omega, 0.0]
    (c, a, w, phi), _ = curve_fit(lambda t, c, a, w, phi: c + a * np.sin(w * t + phi), t, rms, p0=guess)
    return abs(float(w)), omega


def order(xs, ys):
    """Least-squares slope of log(y) against log(x)."""
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


#: Sod (1978): left and right states (rho, u, P), gamma = 1.4, t = 0.2
SOD_LEFT, SOD_RIGHT, SOD_GAMMA, SOD_TIME = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.4, 0.2


def sod_config(n_left, kernel="cubic", **keys):
    """The Sod shock tube in 1D: two touching boxes [-1, 0] and [0, 1] on
    lattices of equal particle mass (n_left and n_left / 8 particles),
    u = P / ((gamma - 1) rho), adaptive h, Monaghan viscosity (alpha = 1,
    beta = 2), Courant steps, no gravity or damping; ``keys`` override
    run-file keys (a viscosity switch, conductivity)."""
    (rl, _, pl), (rr, _, pr), g = SOD_LEFT, SOD_RIGHT, SOD_GAMMA
    n_right = max(1, round(n_left * rr / rl))
    return parse_config(
        {
            "dim": 1,
            "kernel": kernel,
            "smoothing_length": "adaptive",
            "eos": "adiabatic",
            "gamma": g,
            "viscosity": "monaghan",
            "dt": "courant",
            "t_end": SOD_TIME,
            "output_interval": SOD_TIME,
            "gravity": 0.0,
            "damping": 0.0,
            **keys,
            "body": [
                {
                    "n_particles": n_left,
                    "shape": "box",
                    "lower": [-1.0],
                    "upper": [0.0],
                    "lattice": "cubic",
                    "mass": rl,
                    "internal_energy": pl / ((g - 1.0) * rl),
                },
                {
                    "n_particles": n_right,
                    "shape": "box",
                    "lower": [0.0],
                    "upper": [1.0],
                    "lattice": "cubic",
                    "mass": rr,
                    "internal_energy": pr / ((g - 1.0) * rr),
                },
            ],
        }  # fmt: skip
    )


def sod(n_left, kernel="cubic", window=0.4, **keys):
    """L1 errors of density, velocity and pressure of the Sod tube at t = 0.2
    against the exact Riemann solution (:mod:`toystar.exact.riemann`): the
    mean over the particles with |x| < ``window`` (away from the tube's open
    ends) of |q - q_exact|. Returns (errors dict, x, rho, v, P)."""
    from .exact.riemann import sample

    sim = Simulation(sod_config(n_left, kernel, **keys))
    sim.run()
    p = sim.p
    x = p.pos[:, 0]
    inside = np.abs(x) < window
    rho_e, v_e, p_e = sample(x[inside], sim.time, SOD_LEFT, SOD_RIGHT, SOD_GAMMA)
    errors = {
        "rho": float(np.mean(np.abs(p.rho[inside] - rho_e))),
        "v": float(np.mean(np.abs(p.vel[inside, 0] - v_e))),
        "P": float(np.mean(np.abs(p.pressure[inside] - p_e))),
    }
    return errors, x, p.rho, p.vel[:, 0], p.pressure


def collision(dt, steps, n=600, viscosity="monaghan", eos="adiabatic", h=0.07, **keys):
    """The head-on collision of the physics issue, smaller: two equal discs
    of radius 0.75 at x = -1 and +1 meeting at 4 (relative), no gravity, no
    damping, cubic spline, fixed h. ``keys`` override run-file keys.
    Returns (simulation at the end, diagnostics at the start, at the end)."""
    cfg = parse_config(
        {
            "dim": 2,
            "kernel": "cubic",
            "smoothing_length": h,
            "dt": dt,
            "steps": steps,
            "output_every": steps,
            "damping": 0.0,
            "gravity": 0.0,
            "viscosity": viscosity,
            "eos": eos,
            **keys,
            "body": [
                {"n_particles": n, "center": [-1.0, 0.0], "velocity": [2.0, 0.0]},
                {"n_particles": n, "center": [1.0, 0.0], "velocity": [-2.0, 0.0]},
            ],
        }
    )
    sim = Simulation(cfg)
    d0 = sim.diagnostics()
    sim.run()
    return sim, d0, sim.diagnostics()
