"""The report's scheme: fixed h, isentropic polytrope, no viscosity.

Implements, in the notation of the report (``../seed/report.md``) as
corrected by its NOTES:

- eq. (11), density by summation with the self term (erratum 5):
  rho_i = sum_j m_j W(r_ij, h_i) = sigma_d / h_i^d sum_j m_j f(r_ij / h_i)
- eq. (2), the polytrope P = k rho^(1 + 1/n), as each density is finished
  (:func:`toystar.eos.polytrope_terms`, giving ``pr`` = P / rho^2)
- eq. (10), the symmetric pressure acceleration
  a_i = - sum_{j != i} m_j (P_i / rho_i^2 + P_j / rho_j^2) grad_i W_ij
  with grad_i W_ij = 1/2 [grad W(r_ij, h_i) + grad W(r_ij, h_j)] for
  per-particle h (the report's for one h).

Fields: ``D = (rho, P, pr, (k, n))``, ``F = (pr,)``. Damping and gravity (eq. 17) are
added by the driver (:mod:`toystar.forces`).
"""

import numpy as np

from ... import eos
from ..build import interaction

# Bound by toystar.sph.build for each compiled copy.
K = None
DIM = 0
UNIFORM_H = False
#: with one h and a compact kernel the pair-once rows sum every candidate
#: (toystar.sph.traversal.SUM_ALL): these pair terms are a few operations
CHEAP_PAIRS = True


# ---- density loop: eq. (11) -------------------------------------------------
@interaction
def density_start(i, D):
    return ()


@interaction
def density_zero():
    return (0.0,)


@interaction
def density_gather(s, ci, j, mj, dx, dy, dz, r, fi, dfi, D):
    """j's term of i's sum in eq. (11) (kernel shape; normalised at the end)."""
    return (s[0] + mj * fi,)


@interaction
def density_both(s, ci, i, j, mi, mj, dx, dy, dz, r, fi, dfi, fj, dfj, D):
    """Both terms of the pair (i, j) in eq. (11): i's returned, j's added."""
    D[0][j] += mi * fj
    return (s[0] + mj * fi,)


@interaction
def density_clear(i, D):
    D[0][i] = 0.0


@interaction
def density_add(i, s, D):
    D[0][i] += s[0]


@interaction
def density_finish(i, hi, D):
    """rho_i = sigma_d / h_i^d sum_j m_j f(r_ij / h_i); then P_i (eq. 2) and
    P_i / rho_i^2 with (k, n) = D[3]."""
    inv_h = 1.0 / hi
    D[0][i] *= K.sigma(DIM) * inv_h**DIM
    D[1][i], D[2][i] = eos.polytrope_terms(D[0][i], D[3][0], D[3][1])


# ---- force loop: eq. (10) ---------------------------------------------------
@interaction
def force_start(i, F):
    return (F[0][i],)


@interaction
def force_zero():
    return ()


@interaction
def force_gather(s, ci, j, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """Coefficient g of eq. (10)'s pair term: a_i -= m_j g (r_i - r_j),
    g = (P_i / rho_i^2 + P_j / rho_j^2) (F_i + F_j) / 2."""
    if UNIFORM_H:
        return (ci[0] + F[0][j]) * fi, s
    return (ci[0] + F[0][j]) * (0.5 * (fi + fj)), s


@interaction
def force_both(s, ci, i, j, mi, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """As :func:`force_gather`: g is symmetric in i and j."""
    if UNIFORM_H:
        return (ci[0] + F[0][j]) * fi, s
    return (ci[0] + F[0][j]) * (0.5 * (fi + fj)), s


@interaction
def force_clear(i, F):
    pass


@interaction
def force_add(i, s, F):
    pass


@interaction
def force_finish(i, F):
    pass


# ---- driver -----------------------------------------------------------------
def work_arrays(n, dim=3):
    """Scratch of one force evaluation: ``pr`` = P / rho^2 (``dim``: unused)."""
    return {"pr": np.empty(n)}


def accelerate(t, p, work, cfg):
    """One force evaluation: density (eq. 11) and P (eq. 2) -> pair
    accelerations (eq. 10) into ``p.acc``; ``t`` a
    :class:`toystar.sph.build.Traversal` over the particles ``p``."""
    t.density((p.rho, p.pressure, work["pr"], np.array([cfg.k, cfg.n])))
    t.force((work["pr"],), p.acc)
