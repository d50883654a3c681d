"""The standard scheme: artificial viscosity and the energy equation.

Density: eq. (11) of the report, and its derivative d rho_i / d h_i for
the grad-h term Omega_i = 1 + h_i / (d rho_i) d rho_i / d h_i of an
adaptive h (Springel & Hernquist 2002, eq. 8; Price 2012, eq. 29). Between
the loops, the equation of state gives P,
pr = P / rho^2 and the sound speed c: the polytrope P = k rho^gamma, or the
ideal gas P = (gamma - 1) rho u of the evolved specific internal energy u
(:mod:`toystar.eos`). Force loop, with F_i = dW/dr(r_ij, h_i) / r_ij and
F_bar = (F_i + F_j) / 2 (so grad_i W = F (r_i - r_j)):

momentum (Price 2012, J. Comput. Phys. 231, 759, eqs. 34 and 101), with
pr = P / (Omega rho^2) (Omega = 1 for a fixed h)::

    a_i = - sum_j m_j [pr_i F_i + pr_j F_j + Pi_ij F_bar] (r_i - r_j)

energy (Price 2012, eqs. 35 and 102)::

    du_i/dt = sum_j m_j [pr_i F_i + Pi_ij F_bar / 2] v_ij . r_ij

with v_ij = v_i - v_j and r_ij = r_i - r_j, so that
d/dt [sum m v^2 / 2 + sum m u] = 0 pair by pair (docs/equations.md).

Artificial viscosity, Monaghan (1997, J. Comput. Phys. 136, 298, eq. 4.10)
in its signal-velocity form, for approaching pairs (w_ij = v_ij . r_ij / r_ij
< 0; zero otherwise)::

    Pi_ij = - v_sig,ij w_ij / rho_bar,   v_sig,ij = alpha_ij c_bar - beta_ij w_ij

c_bar = (c_i + c_j) / 2, rho_bar = (rho_i + rho_j) / 2,
alpha_ij = (alpha_i + alpha_j) / 2 and beta_ij = (beta / alpha) alpha_ij, so
that alpha and beta are the linear and quadratic coefficients of Monaghan &
Gingold (1983) (beta = 2 alpha by default) and a viscosity switch scales
both. This is Monaghan's Pi = -alpha v_sig w / (2 rho_bar) with
v_sig = c_i + c_j - (2 beta / alpha) w. Pi_ij >= 0, so the viscous term only
heats.

A viscosity switch (``viscosity_switch``) evolves alpha_i per particle
between ``alpha_min`` and ``alpha_max`` (:func:`morris_monaghan`,
:func:`cullen_dehnen`); with ``balsara`` Pi_ij is multiplied by
(f_i + f_j) / 2, the Balsara (1995) factor of :func:`balsara_factor`. Both
read div v and curl v of the density loop.

Artificial conductivity (``conductivity``, Price 2008, eq. 28) adds to du_i/dt::

    sum_j m_j alpha_u v_u (u_i - u_j) / rho_bar F_bar r_ij

(F_bar r_ij = r_hat . grad_i W_ij; alpha_u = 1), antisymmetric in i, j so
energy stays conserved pair by pair, with v_u = sqrt(|P_i - P_j| / rho_bar)
(Price 2008) or, with the external gravity, v_u = |v_ij . r_hat_ij|
(Wadsley et al. 2008; Price et al. 2018, eq. 43): the pressure form would
conduct heat across the pressure gradient of a star in equilibrium.

Signal speed for the Courant step (Monaghan 1997, sec. 4):
v_sig,i = max(2 c_i, max_j [c_i + c_j - 3 min(w_ij, 0)]).

Fields: ``D = (rho, drho_dh, inv_h, vel, divv, curl)`` (``curl`` (N, 3));
``F = (vel, pr, rho, cs, alpha, du, vsig, beta_over_alpha, balsara, u,
pressure, alpha_u, cond_mode)`` with ``vel`` (N, 3) the velocities the
forces see (the leapfrog's prediction), ``du``, ``vsig`` (N,) outputs,
``alpha_u`` 0 without conductivity and ``cond_mode`` 0 (pressure) or 1
(velocity) its signal speed.
"""

import math

import numpy as np

from ... import eos
from ..._numba import prange
from ...particles import component_array
from ..build import interaction, particle_loop

# Bound by toystar.sph.build for each compiled copy.
K = None
DIM = 0
UNIFORM_H = False
#: the pair terms are cheap enough to sum for every candidate with one h
#: (toystar.sph.traversal.SUM_ALL): no, the viscosity, energy and div v
#: terms make the partner search pay (disc2d-full with a fixed h: see
#: benchmarks/RESULTS.md, session 11)
CHEAP_PAIRS = False
#: compile-time switches (toystar.sph.build.build's ``options``)
OPTIONS = ("CONDUCTIVITY", "BALSARA")
#: the artificial conductivity's terms are compiled in
CONDUCTIVITY = False
#: the Balsara factor's term is compiled in (without it the factor is 1 and
#: its array is not read a pair: the same result to the bit, as
#: 0.5 (1 + 1) = 1 multiplies exactly)
BALSARA = False


def compile_options(conductivity, balsara):
    """The compile-time switches (``OPTIONS``) of a run with these keys, as
    :func:`toystar.sph.build.build` takes them."""
    return (("CONDUCTIVITY", bool(conductivity)), ("BALSARA", bool(balsara)))


# ---- density loop: eq. (11), d rho / d h, div v and curl v -------------------
# The pair functions read and write an array of D or F only as one
# expression (``D[3][j, 0]``), never through a name: numba counts a reference
# for each array taken from the tuple, and only when the count goes up and
# down within one block does its reference-count pass remove both; a name
# that lives across a branch leaves two atomic calls per array per pair in
# the inner loop (measured: 10x slower force loops).
@interaction
def density_start(i, D):
    vy = D[3][i, 1] if DIM >= 2 else 0.0
    vz = D[3][i, 2] if DIM == 3 else 0.0
    return (D[2][i], D[3][i, 0], vy, vz)


@interaction
def density_zero():
    return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@interaction
def _velocity_terms(ci, j, dx, dy, dz, D):
    """v_ij . r_ij and the components of v_ij x r_ij (v_ij = v_i - v_j).
    Components past DIM are zero, and so are the terms they multiply: they
    are left out (the loads of v_j's unused components too; LLVM may not
    drop a product with 0.0 itself, as it would be NaN for an infinite factor):
    in 2D only the z component of the curl remains, in 1D neither."""
    vx = ci[1] - D[3][j, 0]
    if DIM == 1:
        return vx * dx, 0.0, 0.0, 0.0
    vy = ci[2] - D[3][j, 1]
    if DIM == 2:
        return vx * dx + vy * dy, 0.0, 0.0, vx * dy - vy * dx
    vz = ci[3] - D[3][j, 2]
    return vx * dx + vy * dy + vz * dz, vy * dz - vz * dy, vz * dx - vx * dz, vx * dy - vy * dx


@interaction
def density_gather(s, ci, j, mj, dx, dy, dz, r, fi, dfi, D):
    """j's terms of rho_i, d rho_i / d h_i, div v_i and curl v_i (kernel
    shapes, normalised at the end): sum m_j f(q), sum m_j q f'(q),
    sum m_j f'(q) / r v_ij . r_ij and sum m_j f'(q) / r v_ij x r_ij, q = r / h_i.
    (r = 0, the self term, adds f'(0) = 0 times dx = 0 to the last two.)"""
    q = r * ci[0]
    vr, cx, cy, cz = _velocity_terms(ci, j, dx, dy, dz, D)
    w = mj * dfi / max(r, 1e-300)
    return (
        s[0] + mj * fi, s[1] + mj * q * dfi, s[2] + w * vr,
        s[3] + w * cx if DIM == 3 else s[3], s[4] + w * cy if DIM == 3 else s[4], s[5] + w * cz if DIM >= 2 else s[5],
    )  # fmt: skip


@interaction
def density_both(s, ci, i, j, mi, mj, dx, dy, dz, r, fi, dfi, fj, dfj, D):
    """Both sides of a pair; v_ji . r_ji = v_ij . r_ij and v_ji x r_ji = v_ij x r_ij."""
    vr, cx, cy, cz = _velocity_terms(ci, j, dx, dy, dz, D)
    inv_r = 1.0 / max(r, 1e-300)
    qj = r * D[2][j]
    wj = mi * dfj * inv_r
    D[0][j] += mi * fj
    D[1][j] += mi * qj * dfj
    D[4][j] += wj * vr
    if DIM == 3:
        D[5][j, 0] += wj * cx
        D[5][j, 1] += wj * cy
    if DIM >= 2:
        D[5][j, 2] += wj * cz
    q = r * ci[0]
    w = mj * dfi * inv_r
    return (
        s[0] + mj * fi, s[1] + mj * q * dfi, s[2] + w * vr,
        s[3] + w * cx if DIM == 3 else s[3], s[4] + w * cy if DIM == 3 else s[4], s[5] + w * cz if DIM >= 2 else s[5],
    )  # fmt: skip


@interaction
def density_clear(i, D):
    """Particle i's density sums set to 0; below 3D the curl's x and y are
    left alone: nothing writes them, and they hold the zeros of
    :func:`work_arrays`."""
    D[0][i] = 0.0
    D[1][i] = 0.0
    D[4][i] = 0.0
    if DIM == 3:
        D[5][i, 0] = 0.0
        D[5][i, 1] = 0.0
    D[5][i, 2] = 0.0


@interaction
def density_add(i, s, D):
    D[0][i] += s[0]
    D[1][i] += s[1]
    D[4][i] += s[2]
    if DIM == 3:  # (below 3D the curl's x and y stay 0: density_clear)
        D[5][i, 0] += s[3]
        D[5][i, 1] += s[4]
    D[5][i, 2] += s[5]


@interaction
def density_finish(i, hi, D):
    """rho_i = sigma_d / h_i^d sum_j m_j f(q_ij) (eq. 11),
    d rho_i / d h_i = - sigma_d / h_i^(d+1) sum_j m_j (d f + q f')
    (the derivative of W = sigma_d h^-d f(r / h) at fixed r; the pair loops
    sum m_j q f' alone, and d sum_j m_j f, which the density's sum holds
    already, is added here: two operations fewer a side of a pair), and
    (Monaghan 1992, eqs. 3.2 and 3.3, with grad_i W_ij = dW/dr r_ij / r and
    dW/dr = sigma_d h^-(d+1) f'(q))::

        div v_i  = - 1 / rho_i sum_j m_j v_ij . grad_i W_ij
        curl v_i =   1 / rho_i sum_j m_j v_ij x grad_i W_ij

    (for an adaptive h both are divided by Omega_i afterwards,
    :func:`grad_h_omega`)."""
    norm = K.sigma(DIM) * D[2][i] ** DIM
    D[1][i] = -norm * D[2][i] * (DIM * D[0][i] + D[1][i])
    D[0][i] *= norm
    gnorm = norm * D[2][i] / D[0][i]
    D[4][i] *= -gnorm
    D[5][i, 0] *= gnorm
    D[5][i, 1] *= gnorm
    D[5][i, 2] *= gnorm


# ---- force loop -------------------------------------------------------------
@interaction
def force_start(i, F):
    vy = F[0][i, 1] if DIM >= 2 else 0.0
    vz = F[0][i, 2] if DIM == 3 else 0.0
    return (F[0][i, 0], vy, vz, F[1][i], F[2][i], F[3][i], F[4][i], F[8][i], F[9][i], F[10][i])


@interaction
def force_zero():
    return (0.0, 0.0)


@interaction
def _pair(ci, j, dx, dy, dz, r, inv_r, fi, fj, F):
    """The pair's g (momentum), its terms of du_i/dt and du_j/dt per unit
    partner mass, and v_sig,ij."""
    vr = (ci[0] - F[0][j, 0]) * dx  # v_ij . r_ij, components up to DIM (see _velocity_terms)
    if DIM >= 2:
        vr += (ci[1] - F[0][j, 1]) * dy
    if DIM == 3:
        vr += (ci[2] - F[0][j, 2]) * dz
    pr_j = F[1][j]
    rho_bar = 0.5 * (ci[4] + F[2][j])
    c_j = F[3][j]
    alpha_ij = 0.5 * (ci[6] + F[4][j])  # the switch's, times the Balsara factor's
    if BALSARA:
        alpha_ij = alpha_ij * 0.5 * (ci[7] + F[8][j])
    du_ = ci[8] - F[9][j] if CONDUCTIVITY else 0.0
    dp_ = ci[9] - F[10][j] if CONDUCTIVITY else 0.0
    w = min(vr * inv_r, 0.0)  # approaching pairs only
    v_sig = alpha_ij * (0.5 * (ci[5] + c_j) - F[7] * w)
    fbar = 0.5 * (fi + fj)
    # Pi_ij F_bar = (-v_sig w / rho_bar) (fi + fj) / 2, whose halves cancel
    # against rho_bar's: two products fewer
    visc = -v_sig * w * (fi + fj) / (ci[4] + F[2][j])
    g = ci[3] * fi + pr_j * fj + visc
    du_i = (ci[3] * fi + 0.5 * visc) * vr
    du_j = (pr_j * fj + 0.5 * visc) * vr
    if CONDUCTIVITY:  # artificial conductivity (Price 2008), alpha_u = F[11]
        # F[12] picks the signal speed, without a branch: one here would keep
        # numba's reference counts of F's arrays in the inner loop (see above)
        mode = float(F[12])
        v_u = (1.0 - mode) * math.sqrt(abs(dp_) / rho_bar) + mode * abs(vr) * inv_r
        cond = F[11] * v_u * du_ / rho_bar * fbar * r
        du_i += cond
        du_j -= cond
    # neighbours only: a compact kernel's traversal also hands over the
    # candidates past the support, whose F_i = F_j = 0
    v_sig_pair = ci[5] + c_j - 3.0 * w
    v_sig_pair = v_sig_pair if (fi != 0.0 or fj != 0.0) else 0.0
    return g, du_i, du_j, v_sig_pair


@interaction
def force_gather(s, ci, j, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """j's terms of i's acceleration (returned g), du_i/dt and v_sig,i."""
    g, du_i, du_j, vs = _pair(ci, j, dx, dy, dz, r, inv_r, fi, fj, F)
    return g, (s[0] + mj * du_i, max(s[1], vs))


@interaction
def force_both(s, ci, i, j, mi, mj, dx, dy, dz, r, inv_r, fi, fj, F):
    """Both sides of the pair: i's returned, j's du and v_sig added to F."""
    g, du_i, du_j, vs = _pair(ci, j, dx, dy, dz, r, inv_r, fi, fj, F)
    F[5][j] += mi * du_j
    F[6][j] = max(F[6][j], vs)
    return g, (s[0] + mj * du_i, max(s[1], vs))


@interaction
def force_clear(i, F):
    F[5][i] = 0.0
    F[6][i] = 2.0 * F[3][i]


@interaction
def force_add(i, s, F):
    F[5][i] += s[0]
    F[6][i] = max(F[6][i], s[1])


@interaction
def force_finish(i, F):
    pass


# ---- adaptive h: h_i = eta (m_i / rho_i)^(1/d) --------------------------------
@particle_loop
def newton_h(h, m, rho, drho_dh, eta, tol, accept, h_max, lo, hi, active, took):
    """One Newton-Raphson step of h_i = eta (m_i / rho_i)^(1/d) for every
    particle (Price 2012, sec. 3.2.2), with a bisection fallback.

    Solves f(h) = rho_sum(h) - rho_h(h) = 0, rho_h = m (eta / h)^d, with
    f'(h) = d rho / d h + d rho_h / h. f < 0 means h is too small (the
    kernel holds too little mass): the bracket [lo, hi] (0 and inf to start)
    shrinks around the root at every step, and a Newton step that leaves it
    is replaced by bisection (or a doubling / halving while a side is
    open). h is capped at ``h_max`` (a particle that has left the gas keeps
    h_max and counts as converged).

    A particle whose step |dh| = |h_new - h| exceeds ``tol`` h takes it
    (``h`` is updated in place, ``took`` set). If the step is a Newton step
    of at most ``accept`` h, the particle has converged with it: Newton's
    error after a step is of order dh^2 / h (below 1e-5 h for ``accept`` =
    1e-3), so its density is not summed again but carried to the new h to
    first order, rho_i += d rho_i / d h_i dh (then rho_i = rho_h(h_new) to
    O(dh^2)); its d rho / d h, div v and curl v keep the values of the
    sum, a relative O(dh / h) from those at h_new. The other steps set
    ``active``: those particles are summed again. Returns their number (0:
    converged). (A particle that did not step would not step again with
    the same rho: its bracket moved to its h, on the side its step lies;
    so a later sweep takes only the active particles: :func:`newton_h_subset`.)

    This is the first sweep: it opens every bracket (lo = 0, hi = inf) and
    sets ``took`` and ``active`` of every particle, so the four arrays need
    no setting beforehand; ``lo`` and ``hi`` are stored for the active
    particles only, the only ones a later sweep reads (16 bytes a particle
    fewer written: disc2d-full at 1e6 leaves about 1 in 1000 active).
    """
    count = 0
    for i in prange(h.shape[0]):
        again, lo_i, hi_i = _newton_step(i, h, m, rho, drho_dh, eta, tol, accept, h_max, 0.0, math.inf, active, took)
        if again:
            lo[i] = lo_i
            hi[i] = hi_i
        count += 1 if again else 0
    return count


@particle_loop
def newton_h_subset(idx, h, m, rho, drho_dh, eta, tol, accept, h_max, lo, hi, active, took):
    """:func:`newton_h` for the particles ``idx`` only."""
    count = 0
    for k in prange(idx.shape[0]):
        i = idx[k]
        again, lo_i, hi_i = _newton_step(i, h, m, rho, drho_dh, eta, tol, accept, h_max, lo[i], hi[i], active, took)
        lo[i] = lo_i
        hi[i] = hi_i
        if again:
            count += 1
    return count


@interaction
def _newton_step(i, h, m, rho, drho_dh, eta, tol, accept, h_max, lo, hi, active, took):
    """Particle i's step of :func:`newton_h` from its bracket [``lo``,
    ``hi``]; sets ``active[i]`` and ``took[i]`` and returns whether it must
    be summed again (``active``) and the bracket after the step.

    Written with selects, not branches (the sign of f is a coin toss), and
    h_i and rho_i stored whether they changed or not (the same value when
    not): the same results to the bit, and the first sweep in disc2d-full at
    1e6 takes a median 4.35 ms against 5.7 (benchmarks/RESULTS.md, session
    23)."""
    hi_ = h[i]
    rho_i = rho[i]
    drho_i = drho_dh[i]
    rho_h = m[i] * (eta / hi_) ** DIM
    f = rho_i - rho_h
    df = drho_i + DIM * rho_h / hi_
    light = f < 0.0  # (too little mass in the kernel: the root lies above h)
    lo = max(lo, hi_) if light else lo
    hi = hi if light else min(hi, hi_)
    step = hi_ - f / df if df > 0.0 else -1.0
    newton = lo <= step and step <= hi
    # outside the bracket: a doubling or halving while a side is open, else
    # bisection (step = h at the root is inside: kept, not bisected)
    other = 2.0 * hi_ if hi == math.inf else (0.5 * hi_ if lo == 0.0 else 0.5 * (lo + hi))
    step = step if newton else other
    newton = newton and step <= h_max
    step = min(step, h_max)
    dh = step - hi_
    moved = abs(dh) > tol * hi_
    # (a non-finite h takes no step, yet has not converged: summed again
    # until the sweeps run out, and the run stops naming it)
    again = (moved and not (newton and abs(dh) <= accept * hi_)) or not math.isfinite(hi_)
    active[i] = again
    took[i] = moved
    h[i] = step if moved else hi_
    # converged with this step: rho carried to h_new
    rho[i] = rho_i + drho_i * dh if (moved and not again) else rho_i
    return again, lo, hi


@particle_loop
def grad_h_omega(h, rho, drho_dh, pr, divv, curl, h_max):
    """pr_i, div v_i and curl v_i divided by Omega_i = 1 + h_i / (d rho_i)
    d rho_i / d h_i (Price 2012, eqs. 29, 34 and 65 with h = eta (m / rho)^(1/d)).
    Only the curl's components that can be nonzero: z in 2D, none in 1D
    (the others stay 0; one pass over the (N, 3) array fewer in 2D).

    A particle held at the cap ``h_max`` (:func:`newton_h`) has Omega_i = 1:
    its h no longer follows its density (d h_i / d rho_i = 0, so the
    Lagrangian's constraint, and with it Omega, drops out; the pair terms
    stay antisymmetric). The formula would give it less, and 0 once it has
    lost every neighbour (its self term alone, rho_i = m_i W(0, h_i) ~ h_i^-d,
    so h_i / (d rho_i) d rho_i / d h_i = -1): div v 0 / 0, then a NaN h."""
    for i in prange(h.shape[0]):
        omega = 1.0 + h[i] / (DIM * rho[i]) * drho_dh[i] if h[i] < h_max else 1.0
        pr[i] /= omega
        divv[i] /= omega
        if DIM == 3:
            curl[i, 0] /= omega
            curl[i, 1] /= omega
        if DIM >= 2:
            curl[i, 2] /= omega


# ---- viscosity switches and limiters -----------------------------------------
#: decay rate of alpha to its floor: tau_i = h_i / (DECAY c_i) (Morris &
#: Monaghan 1997 use 0.1 to 0.2; Price et al. 2018, Phantom, 0.1)
DECAY = 0.1


@particle_loop
def balsara_factor(divv, curl, cs, h, out):
    """f_i = |div v_i| / (|div v_i| + |curl v_i| + 1e-4 c_i / h_i) (Balsara
    1995; Monaghan 2005, eq. 4.12): near 1 in shocks, near 0 in shear flows.
    Pi_ij is multiplied by (f_i + f_j) / 2. (Below 3D the curl's x and y
    are 0 and not read: the same sums to the bit.)"""
    for i in prange(divv.shape[0]):
        a = abs(divv[i])
        if DIM == 3:
            b = math.sqrt(curl[i, 0] ** 2 + curl[i, 1] ** 2 + curl[i, 2] ** 2)
        elif DIM == 2:
            b = math.sqrt(curl[i, 2] ** 2)
        else:
            b = 0.0
        den = a + b + 1e-4 * cs[i] / h[i]
        out[i] = a / den if den > 0.0 else 1.0


@particle_loop
def morris_monaghan(alpha, dalpha, divv, cs, h, alpha_min, alpha_max):
    """Morris & Monaghan (1997, eq. 9) with the source of Rosswog et al.
    (2000): alpha_i, clipped to [alpha_min, alpha_max], evolves as::

        d alpha_i / dt = - (alpha_i - alpha_min) / tau_i + S_i,
        S_i = max(- div v_i, 0) (alpha_max - alpha_i),  tau_i = h_i / (DECAY c_i)

    ``dalpha`` gets the rate; the integrator kicks alpha with it."""
    for i in prange(alpha.shape[0]):
        a = min(max(alpha[i], alpha_min), alpha_max)
        alpha[i] = a
        dalpha[i] = -(a - alpha_min) * DECAY * cs[i] / h[i] + max(-divv[i], 0.0) * (alpha_max - a)


@particle_loop
def cullen_dehnen(alpha, dalpha, divv, divv_old, dt, curl, cs, h, alpha_min, alpha_max):
    """Cullen & Dehnen (2010, eqs. 12-14) as in Phantom (Price et al. 2018,
    eqs. 38-40), with the shock indicator from the time derivative of div v
    by finite difference over the last step ``dt`` (0: none yet)::

        A_i = xi_i max(- d(div v_i)/dt, 0),
        xi_i = (div v_i)^2 / ((div v_i)^2 + |curl v_i|^2 + (1e-4 c_i / h_i)^2)
        alpha_loc,i = alpha_max h_i^2 A_i / (h_i^2 A_i + c_i^2)

    alpha_i jumps to max(alpha_loc, alpha_min) when below it; otherwise it
    decays towards it: d alpha_i / dt = - (alpha_i - max(alpha_loc, alpha_min)) / tau_i,
    tau_i = h_i / (DECAY c_i) (the rate goes to ``dalpha``). Below 3D the
    curl's x and y are 0 and not read (the same sums to the bit)."""
    for i in prange(alpha.shape[0]):
        target = alpha_min
        if dt > 0.0:
            d = divv[i]
            c2 = (cs[i] / h[i]) ** 2
            if DIM == 3:
                xi_den = d * d + curl[i, 0] ** 2 + curl[i, 1] ** 2 + curl[i, 2] ** 2 + 1e-8 * c2
            elif DIM == 2:
                xi_den = d * d + curl[i, 2] ** 2 + 1e-8 * c2
            else:
                xi_den = d * d + 1e-8 * c2
            xi = d * d / xi_den if xi_den > 0.0 else 0.0
            big_a = xi * max(-(d - divv_old[i]) / dt, 0.0)
            if big_a > 0.0:
                target = max(alpha_max * big_a / (big_a + c2), alpha_min)
        a = min(max(alpha[i], target), alpha_max)
        alpha[i] = a
        dalpha[i] = -(a - target) * DECAY * cs[i] / h[i]


# ---- driver -----------------------------------------------------------------
def work_arrays(n, dim=3):
    """Scratch of one force evaluation: ``pr`` = P / (Omega rho^2), sound
    speed ``cs``, d rho / d h, div v, curl v (N, 3), the Balsara factor.

    Below 3D (``dim``) the curl is stored component by component
    (:func:`toystar.particles.component_array`), zeros to start: only its z
    component is ever written there (:func:`density_clear`), and the passes
    over it (the density loop's stores, :func:`grad_h_omega`,
    :func:`cullen_dehnen`, :func:`balsara_factor`) then touch one contiguous
    (N,) array, not every third value of an (N, 3) one (disc2d-full at 1e6:
    ``grad_h_omega`` 3.7-6.5 -> 1.0-1.7 ms and ``cullen_dehnen`` 3.1-5.6 ->
    1.3-2.0 ms a step, benchmarks/RESULTS.md, session 22). In 3D, where a
    pair writes all three, they stay side by side."""
    return {
        "pr": np.empty(n),
        "cs": np.empty(n),
        "drho_dh": np.empty(n),
        "divv": np.zeros(n),
        "curl": component_array(n) if dim < 3 else np.zeros((n, 3)),
        "balsara": np.ones(n),
    }


def density(t, p, work, cfg, subset=None):
    """The density loop: rho, d rho / d h, div v and curl v (of the
    predicted velocities ``p.vpred``) into ``p.rho`` and ``work``; with
    ``subset`` (indices) for those particles only."""
    t.density((p.rho, work["drho_dh"], t.inv_h, p.vpred, work["divv"], work["curl"]), subset)


def forces(t, p, work, cfg, adaptive=False, dt=0.0):
    """EOS, the viscosity switch, then the force loop: ``p.acc``, ``p.du``,
    ``p.vsig``. The forces see the predicted velocities ``p.vpred`` and,
    for the ideal gas, the predicted ``p.upred``; with ``adaptive`` the
    grad-h factor Omega. ``dt``: time since the last force evaluation (the
    Cullen-Dehnen switch differences div v over it; 0 at the start).
    ``p.divv`` then holds this evaluation's div v (the array the density
    loop wrote, which trades places with the last one's in ``work``)."""
    gamma = cfg.resolved_gamma()
    u = p.upred if cfg.eos == "adiabatic" else p.rho  # (p.rho: a placeholder, unread)
    if cfg.eos == "adiabatic":
        eos.adiabatic_state(p.rho, u, gamma, p.pressure, work["pr"], work["cs"])
    else:
        eos.polytrope_state(p.rho, cfg.k, gamma, p.pressure, work["pr"], work["cs"])
    sch = t.loops.scheme
    if adaptive:
        sch.grad_h_omega(p.h, p.rho, work["drho_dh"], work["pr"], work["divv"], work["curl"], cfg.h_max)
    if cfg.viscosity_switch == "morris_monaghan":
        sch.morris_monaghan(p.alpha, p.dalpha, work["divv"], work["cs"], t.h, cfg.alpha_min, cfg.alpha_max)
    elif cfg.viscosity_switch == "cullen_dehnen":
        sch.cullen_dehnen(
            p.alpha, p.dalpha, work["divv"], p.divv, dt, work["curl"], work["cs"], t.h, cfg.alpha_min, cfg.alpha_max
        )
    if cfg.balsara:
        sch.balsara_factor(work["divv"], work["curl"], work["cs"], t.h, work["balsara"])
    if p.divv is not None:  # (the two arrays trade places: no copy; the next density loop overwrites the other)
        p.divv, work["divv"] = work["divv"], p.divv
    beta_over_alpha = cfg.beta / cfg.alpha if cfg.alpha > 0 else 0.0
    alpha_u = 1.0 if cfg.conductivity else 0.0
    cond_mode = 1 if cfg.conductivity and cfg.resolved_gravity() > 0 else 0  # (eq. 22 only when it matters)
    F = (
        p.vpred, work["pr"], p.rho, work["cs"], p.alpha, p.du, p.vsig, beta_over_alpha, work["balsara"], u,
        p.pressure, alpha_u, cond_mode,
    )  # fmt: skip
    t.force(F, p.acc)


def accelerate(t, p, work, cfg, dt=0.0):
    """One force evaluation at fixed h: :func:`density`, then :func:`forces`."""
    density(t, p, work, cfg)
    forces(t, p, work, cfg, dt=dt)
