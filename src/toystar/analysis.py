"""Measurements on snapshots, shared by the study, the plots and the tests."""

import numpy as np

from .exact.polytrope import central_density, density_profile


def radii_from_centre(pos, mass):
    """|r_i - r_cm| with r_cm the centre of mass; pos (N, 3)."""
    centre = (mass[:, None] * pos).sum(0) / mass.sum()
    return np.linalg.norm(pos - centre, axis=1)


def l1_density_error(pos, mass, rho, g, R, k, n):
    """Mean over particles of |rho_i - rho_exact(r_i)| / rho_exact(0).

    rho_exact is eq. (20) as corrected; r is measured from the star's centre
    of mass.
    """
    r = radii_from_centre(pos, mass)
    exact = density_profile(r, g, R, k, n)
    return float(np.mean(np.abs(rho - exact)) / central_density(g, R, k, n))


def has_exact_profile(cfg) -> bool:
    """True for runs that should relax to eq. (20): one body, damping, eq. (22) gravity."""
    return len(cfg.body) == 1 and cfg.damping > 0 and cfg.gravity == "equilibrium"


def mean_radius(pos, mass):
    """Mass-weighted mean distance from the centre of mass."""
    return float(np.sum(mass * radii_from_centre(pos, mass)) / mass.sum())


def interpenetration(p, depth=0.3):
    """Fraction of each star's particles more than ``depth`` past the contact
    plane x = 0 of a head-on collision (body 0 came from x < 0, body 1 from
    x > 0): the larger of the two. ``p``: particles or a snapshot."""
    x0 = p.pos[p.body == 0, 0]
    x1 = p.pos[p.body == 1, 0]
    return max(float((x0 > depth).mean()), float((x1 < -depth).mean()))


def body_separations(rows):
    """From bodies.csv's rows (:func:`toystar.io.output.read_bodies`):
    the times of its steps, {(a, b): distance between the centres of mass
    of bodies a < b at each} and {b: (steps, 6) centre and bulk velocity}.
    Empty dicts for fewer than two bodies."""
    bodies = sorted({r["body"] for r in rows})
    track = {
        b: np.array([[r[c] for c in ("x", "y", "z", "vx", "vy", "vz")] for r in rows if r["body"] == b]) for b in bodies
    }
    times = np.array([r["time"] for r in rows if r["body"] == bodies[0]]) if bodies else np.zeros(0)
    pairs = {(a, b): np.linalg.norm(track[a][:, :3] - track[b][:, :3], axis=1) for a in bodies for b in bodies if a < b}
    return times, pairs, (track if len(bodies) > 1 else {})
