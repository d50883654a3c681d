"""All-pairs numpy density and acceleration: the test oracle (N x N arrays).

Never used by the simulation; tests assert that the compiled loops in
:mod:`toystar.sph.traversal` agree with these to round-off.
"""

import numpy as np


def _pairs(pos, dim):
    x = np.asarray(pos, dtype=float)[:, :dim]
    dx = x[:, None, :] - x[None, :, :]
    return dx, np.sqrt((dx**2).sum(-1))


def density(pos, m, h, kernel, dim, cutoff=np.inf):
    """Eq. (11) as corrected: rho_i = sum_j m_j W(r_ij, h_i), self term included."""
    _, r = _pairs(pos, dim)
    wij = kernel.w_numpy(r, h[:, None], dim)
    wij = np.where(r < cutoff * h[:, None], wij, 0.0)
    return (m[None, :] * wij).sum(1)


def pressure_acceleration(pos, m, h, pressure, rho, kernel, dim, cutoff=np.inf):
    """Eq. (10) as corrected, with the symmetrised kernel gradient; (N, dim)."""
    dx, r = _pairs(pos, dim)
    fi = np.where(r < cutoff * h[:, None], kernel.dwdr_numpy(r, h[:, None], dim), 0.0)
    fj = np.where(r < cutoff * h[None, :], kernel.dwdr_numpy(r, h[None, :], dim), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        grad = (0.5 * (fi + fj) / r)[:, :, None] * dx
    grad[r == 0.0] = 0.0
    pr = pressure / rho**2
    coef = m[None, :] * (pr[:, None] + pr[None, :])
    return -(coef[:, :, None] * grad).sum(1)
