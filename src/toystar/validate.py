"""``toystar validate``: the heavier physics checks, with stated tolerances.

The test suite runs a cheap version of each (tests/test_simulation.py);
this runs them at higher resolution and prints what it measured.

- equilibrium: a star relaxed with damping against eq. (20), for growing N
  in 2D and 3D; the L1 error must fall with N, with the observed order
  d log(L1) / d log(N) given.
- energy: leapfrog without damping, energy error at dt, dt/2, dt/4; the
  observed order must be close to 2.
- Sod shock tube (1D, adaptive h, viscosity, adiabatic gas): L1 errors of
  density, velocity and pressure against the exact Riemann solution at
  two or three resolutions must fall at order 0.7 or better.
- breathing mode: a relaxed star given v = alpha r oscillates with
  omega^2 = g (2 + d/n) (exact, docs/equations.md). With the Gaussian the
  measured frequency agrees within 2% in 1, 2 and 3D and for two
  polytropic indices (measured: +0.3% 1D, -0.8% to +0.1% 2D, -1.3% 3D at
  N = 4000); the cubic spline runs +1.7% fast at every N and h tried
  (N = 400 to 1600, h = 1 to 2.5 spacings), so it is held to 3%.
"""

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


def equilibrium_l1(kernel, n, dim=2, t_end=8.0):
    """L1 density error (eq. 20) of a star of n particles relaxed to ``t_end``.

    Report runs 4 and 5 (M = 2, R = 0.75, k = 0.1, n = 1, damping 1,
    eq. 22 gravity) with h = 1.3 spacings and dt = 0.25 h / 0.8 (below the
    Courant limit for the central sound speed 0.67 of the 2D star).
    """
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


def run_validation(quick=False, echo=print):
    """Run every check; returns (all passed, list of result dicts)."""
    results = []

    def report(name, passed, **measured):
        results.append({"check": name, "passed": bool(passed), **measured})
        echo(f"{'PASS' if passed else 'FAIL'}  {name}: " + ", ".join(f"{k} = {v}" for k, v in measured.items()))

    sizes2 = (100, 400, 1600) if quick else (100, 400, 1600, 6400)
    for kernel in ("cubic", "gaussian"):
        errs = [equilibrium_l1(kernel, n) for n in sizes2]
        falling = all(a > b for a, b in zip(errs, errs[1:], strict=False))
        report(
            f"2D equilibrium, {kernel}",
            falling,
            N=list(sizes2),
            L1=[round(e, 5) for e in errs],
            order=round(order(sizes2, errs), 2),
        )
    sizes3 = (500, 2000) if quick else (500, 2000, 8000)
    errs = [equilibrium_l1("cubic", n, dim=3) for n in sizes3]
    report(
        "3D equilibrium, cubic",
        all(a > b for a, b in zip(errs, errs[1:], strict=False)),
        N=list(sizes3),
        L1=[round(e, 5) for e in errs],
        order=round(order(sizes3, errs), 2),
    )
    if quick:
        cases = [("gaussian", 2, 1.0, 400, 0.02), ("cubic", 2, 1.0, 400, 0.03)]
    else:
        cases = [
            ("gaussian", 1, 1.0, 200, 0.02),
            ("gaussian", 2, 1.0, 1600, 0.02),
            ("gaussian", 2, 1.5, 1600, 0.02),
            ("gaussian", 3, 1.0, 4000, 0.02),
            ("cubic", 2, 1.0, 1600, 0.03),
        ]
    for kernel, dim, poly_n, npart, tol in cases:
        w, w0 = breathing_mode(npart, dim, poly_n, kernel=kernel)
        report(
            f"breathing mode, {kernel}, {dim}D, n = {poly_n}",
            abs(w / w0 - 1) < tol,
            N=npart,
            omega=round(w, 4),
            exact=round(w0, 4),
            error=f"{w / w0 - 1:+.2%}",
            tolerance=f"{tol:.0%}",
        )
    dts = (0.02, 0.01) if quick else (0.02, 0.01, 0.005)
    drifts = [energy_drift(dt) for dt in dts]
    p = order(dts, drifts)
    report("leapfrog energy error", 1.6 < p < 2.6, dt=list(dts), drift=[f"{d:.2e}" for d in drifts], order=round(p, 2))
    sod_sizes = (200, 400) if quick else (200, 400, 800)
    sod_errs = [sod(n)[0] for n in sod_sizes]
    for q in ("rho", "v", "P"):
        errs = [e[q] for e in sod_errs]
        p = order(sod_sizes, errs)
        report(
            f"Sod shock tube, L1 {q}",
            -p > 0.7,  # errors fall at least as N^-0.7 (measured 0.9: shocks are first order)
            N_left=list(sod_sizes),
            L1=[round(e, 5) for e in errs],
            order=round(-p, 2),
        )
    return all(r["passed"] for r in results), results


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
