"""Linear modes of a toy star: the exact eigenfunctions, and SPH's frequencies against them."""

import math

import numpy as np
import pytest

from toystar.exact.modes import mode_omega, mode_shape, radial_coefficients
from toystar.validate import equilibrium_l1, linear_mode

CASES = [(d, l, k) for d in (1, 2, 3) for l in (0, 1, 2) for k in (0, 1, 2) if not (d == 1 and l == 2)]


@pytest.mark.parametrize("dim,l,k", CASES)
@pytest.mark.parametrize("n", [1.0, 1.5])
def test_mode_solves_the_linearised_equations(dim, l, k, n, rng):
    # ((1 - r^2) / 2n) lap w - r . grad w = -omega^2 w (units R = g = 1), by
    # central differences (step 1e-4: truncation ~1e-7 of the terms, ~1)
    x = np.zeros((20, 3))
    x[:, :dim] = rng.uniform(-0.6, 0.6, (20, dim))
    e = 1e-4
    w, grad = mode_shape(x, l, k, n, dim, 1.0)
    lap = np.zeros(20)
    r_grad = np.zeros(20)
    for a in range(dim):
        step = np.zeros(3)
        step[a] = e
        wp = mode_shape(x + step, l, k, n, dim, 1.0)[0]
        wm = mode_shape(x - step, l, k, n, dim, 1.0)[0]
        lap += (wp - 2 * w + wm) / e**2
        r_grad += x[:, a] * (wp - wm) / (2 * e)
        np.testing.assert_allclose(grad[:, a], (wp - wm) / (2 * e), atol=1e-6)
    residual = (1 - (x**2).sum(1)) / (2 * n) * lap - r_grad + mode_omega(l, k, n, dim) ** 2 * w
    assert np.abs(residual).max() < 1e-5 * max(1.0, np.abs(w).max())


def test_mode_frequencies_reduce_to_the_known_ones():
    for dim in (1, 2, 3):
        for n in (1.0, 1.5, 3.0):
            assert mode_omega(1, 0, n, dim) == pytest.approx(1.0)  # rigid sloshing
            assert mode_omega(0, 1, n, dim) ** 2 == pytest.approx(2 + dim / n)  # breathing
            assert mode_omega(2, 0, n, dim) ** 2 == pytest.approx(2.0)  # bar
    for j in range(1, 7):  # 1D, n = 1 (Monaghan & Price 2004): omega^2 = j (j + 1) / 2
        assert mode_omega(j % 2, j // 2, 1.0, 1) ** 2 == pytest.approx(j * (j + 1) / 2)
    assert radial_coefficients(0, 1, 1.0, 2) == pytest.approx([1.0, -2.0])  # w1 ~ 1 - 2 r^2 in 2D, n = 1


def test_breathing_mode_is_exact_with_an_adaptive_h():
    # scale invariance (docs/equations.md): measured +0.01% at N = 400 in 2D,
    # against +1.7% for the cubic spline at a fixed h
    w, w0, _, _ = linear_mode(2, 0, 1, 400, "cubic")
    assert abs(w / w0 - 1) < 1e-3
    w, w0, _, _ = linear_mode(2, 1, 0, 400, "cubic")  # sloshing: rigid motion
    assert abs(w / w0 - 1) < 1e-4


def test_2d_modes_match_their_exact_frequencies_and_improve_with_n():
    # measured (cubic, adaptive h, N = 400): bar (2, 0) +1.7%, (1, 1) +0.7%,
    # (0, 2) +1.8% (at N = 1600: +1.5%, +0.6%, +1.3%; `toystar validate`)
    for (l, k), tol in (((2, 0), 0.03), ((1, 1), 0.012), ((0, 2), 0.03)):
        w, w0, _, _ = linear_mode(2, l, k, 400, "cubic")
        assert abs(w / w0 - 1) < tol, (l, k, w / w0 - 1)


def test_wendland_c2_resolves_the_bar_mode_at_its_default_eta():
    # the relaxed glass of too few neighbours resists shear: measured at
    # N = 1600 (four random starts) +0.5 to +1.0% at the default eta 1.4,
    # +2.1 to +3.3% at eta 1.3 (docs/validation.md)
    from toystar.kernels import KERNELS

    assert KERNELS["wendland_c2"].eta == 1.4
    w, w0, _, _ = linear_mode(2, 2, 0, 1600, "wendland_c2")
    assert abs(w / w0 - 1) < 0.015


def test_1d_modes_converge():
    # measured j = 3, 4 (l, k = (1, 1), (0, 2)): +0.35%, +1.5% at N = 50,
    # +0.11%, +0.57% at N = 100 (order about -1.5)
    for l, k in ((1, 1), (0, 2)):
        errs = []
        for n in (50, 100):
            w, w0, _, _ = linear_mode(1, l, k, n, "cubic")
            errs.append(abs(w / w0 - 1))
        assert errs[1] < 0.01
        assert errs[1] < 0.6 * errs[0]


def test_3d_breathing_and_bar_modes():
    w, w0, _, _ = linear_mode(3, 0, 1, 500, "cubic")
    assert abs(w / w0 - 1) < 2e-3
    w, w0, _, _ = linear_mode(3, 2, 0, 500, "cubic")  # measured -0.4%
    assert abs(w / w0 - 1) < 0.02
    assert w0 == pytest.approx(math.sqrt(2.0) * linear_mode(3, 1, 0, 500, "cubic")[1])


def test_adaptive_equilibria_against_eq_20():
    # 2D: falls with N (measured 0.019, 0.0068 at N = 100, 400; order -0.7
    # up to 1600). 1D: a floor of 0.0011 at every N (a uniform offset of
    # 0.1% of rho_c; not yet understood), held to 0.002
    errs = [equilibrium_l1("cubic", n, dim=2, smoothing="adaptive") for n in (100, 400)]
    assert errs[1] < 0.7 * errs[0] and errs[1] < 0.01
    errs = [equilibrium_l1("cubic", n, dim=1, smoothing="adaptive") for n in (50, 100, 200)]
    assert max(errs) < 0.002
