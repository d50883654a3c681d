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


def velocity_derivatives(pos, vel, m, h, rho, kernel, dim, cutoff=np.inf):
    """div v_i = -1/rho_i sum_j m_j v_ij . grad_i W(r_ij, h_i) and
    curl v_i = 1/rho_i sum_j m_j v_ij x grad_i W(r_ij, h_i): (N,) and (N, 3)."""
    dx, r = _pairs(pos, dim)
    fi = np.where(r < cutoff * h[:, None], kernel.dwdr_numpy(r, h[:, None], dim), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        fi = np.where(r > 0, fi / r, 0.0)
    d3 = np.zeros(dx.shape[:2] + (3,))
    d3[:, :, :dim] = dx
    v = np.asarray(vel, dtype=float)
    dv = v[:, None, :] - v[None, :, :]
    grad = fi[:, :, None] * d3
    divv = -(m[None, :] * (dv * grad).sum(-1)).sum(1) / rho
    curl = (m[None, :, None] * np.cross(dv, grad)).sum(1) / rho[:, None]
    return divv, curl


def standard_force(
    pos, vel, m, h, pressure, rho, cs, alpha, beta_over_alpha, kernel, dim, cutoff=np.inf, balsara=None, u=None,
    cond_mode=0,
):  # fmt: skip
    """The standard scheme's force loop (:mod:`toystar.sph.schemes.standard`)
    over all pairs: acceleration (N, dim), du/dt (N,) and v_sig (N,); with
    ``balsara`` (N,) the limiter factors, with ``u`` (N,) the conductivity
    (alpha_u = 1; ``cond_mode`` 0 pressure, 1 velocity signal speed)."""
    dx, r = _pairs(pos, dim)
    fi = np.where(r < cutoff * h[:, None], kernel.dwdr_numpy(r, h[:, None], dim), 0.0)
    fj = np.where(r < cutoff * h[None, :], kernel.dwdr_numpy(r, h[None, :], dim), 0.0)
    near = (r < cutoff * h[:, None]) | (r < cutoff * h[None, :])
    with np.errstate(divide="ignore", invalid="ignore"):
        fi = np.where(r > 0, fi / r, 0.0)
        fj = np.where(r > 0, fj / r, 0.0)
        v = np.asarray(vel, dtype=float)[:, :dim]
        dv = v[:, None, :] - v[None, :, :]
        vr = (dv * dx).sum(-1)
        w = np.where(r > 0, np.minimum(vr / r, 0.0), 0.0)
    pr = pressure / rho**2
    a_ij = 0.5 * (alpha[:, None] + alpha[None, :])
    if balsara is not None:
        a_ij = a_ij * 0.5 * (balsara[:, None] + balsara[None, :])
    v_sig = a_ij * (0.5 * (cs[:, None] + cs[None, :]) - beta_over_alpha * w)
    pi = -v_sig * w / (0.5 * (rho[:, None] + rho[None, :]))
    fbar = 0.5 * (fi + fj)
    g = pr[:, None] * fi + pr[None, :] * fj + pi * fbar
    acc = -((m[None, :] * g)[:, :, None] * dx).sum(1)
    du = (m[None, :] * (pr[:, None] * fi + 0.5 * pi * fbar) * vr).sum(1)
    if u is not None:
        rho_bar = 0.5 * (rho[:, None] + rho[None, :])
        if cond_mode == 0:
            v_u = np.sqrt(np.abs(pressure[:, None] - pressure[None, :]) / rho_bar)
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                v_u = np.where(r > 0, np.abs(vr) / r, 0.0)
        du = du + (m[None, :] * v_u * (u[:, None] - u[None, :]) / rho_bar * fbar * r).sum(1)
    vs = np.where(near & (r > 0), cs[:, None] + cs[None, :] - 3.0 * w, 0.0)
    return acc, du, np.maximum(2.0 * cs, vs.max(1))
