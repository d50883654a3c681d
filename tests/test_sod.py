"""The Sod shock tube: the exact Riemann solver, and SPH against it."""

import math

import numpy as np
import pytest

from toystar.exact.riemann import sample, star_state
from toystar.validate import SOD_GAMMA, SOD_LEFT, SOD_RIGHT, sod


@pytest.mark.parametrize(
    "left,right,p_star,u_star",
    # Toro (2009), table 4.2: tests 1-3 (gamma = 1.4), to the digits printed there
    [
        ((1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 0.30313, 0.92745),
        ((1.0, -2.0, 0.4), (1.0, 2.0, 0.4), 0.00189, 0.0),
        ((1.0, 0.0, 1000.0), (1.0, 0.0, 0.01), 460.894, 19.5975),
    ],
)
def test_riemann_star_state_matches_toro(left, right, p_star, u_star):
    p, u = star_state(left, right, 1.4)
    assert p == pytest.approx(p_star, rel=2e-5, abs=5e-6)
    assert u == pytest.approx(u_star, rel=2e-5, abs=1e-9)


def test_riemann_solution_conserves_mass_and_momentum():
    # over [-1, 1] at t = 0.2 (no wave has reached the ends): mass stays
    # 1 + 0.125, momentum grows by (P_L - P_R) t = 0.18 (the flux through
    # the ends); trapezoid rule on 2e5 cells across the jumps: ~1e-5
    x = np.linspace(-1.0, 1.0, 200_001)
    rho, u, _ = sample(x, 0.2, SOD_LEFT, SOD_RIGHT, SOD_GAMMA)
    assert np.trapezoid(rho, x) == pytest.approx(1.125, abs=1e-5)
    assert np.trapezoid(rho * u, x) == pytest.approx(0.18, abs=1e-5)


def test_sph_sod_tube_matches_the_exact_solution_and_converges():
    # adaptive h, Monaghan viscosity, adiabatic gas, Courant steps. Measured
    # L1 errors (|x| < 0.4): n_left = 200: rho 0.0123, v 0.0250, P 0.0147;
    # 400: 0.0065, 0.0132, 0.0079 (800: 0.0036, 0.0075, 0.0043): order 0.9,
    # as expected of shock-capturing SPH (first order at discontinuities).
    # Without viscosity (n_left = 400) the post-shock state rings: measured
    # L1 rho 0.0140, v 0.0766, P 0.0172, which fails these bounds.
    coarse, *_ = sod(200)
    fine, *_ = sod(400)
    assert fine["rho"] < 0.01 and fine["v"] < 0.02 and fine["P"] < 0.012
    for q in ("rho", "v", "P"):
        assert math.log2(coarse[q] / fine[q]) > 0.7
