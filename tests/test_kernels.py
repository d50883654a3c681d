"""Kernels: normalisation, derivative, compiled vs numpy twin, loop over the registry."""

import math

import numba
import numpy as np
import pytest
from scipy.integrate import quad

from toystar.kernels import KERNELS

SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}


def _compiled(kernel):
    """W and dW/dr from the compiled sigma, f, f' that the traversals inline."""
    sigma, f, df = kernel.module.sigma, kernel.module.f, kernel.module.df

    @numba.njit
    def w(r, h, dim):
        return sigma(dim) / h**dim * f(r / h, dim)

    @numba.njit
    def dw(r, h, dim):
        return sigma(dim) / h ** (dim + 1) * df(r / h, dim)

    return w, dw


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("h", [0.3, 1.7])
def test_kernel_integrates_to_one(name, dim, h):
    # int_{R^d} W d^d r = S_d int_0^inf W(r) r^(d-1) dr; quad is accurate to ~1e-10 here
    k = KERNELS[name]
    upper = (k.support or 12.0) * h
    points = [h, 2 * h] if k.support else None
    val, _ = quad(lambda r: SURFACE[dim] * r ** (dim - 1) * k.w_numpy(r, h, dim), 0.0, upper, points=points, limit=200)
    assert abs(val - 1.0) < 1e-9


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_derivative_matches_finite_differences(name, dim):
    # central differences with step 1e-6 h have truncation error ~1e-12 W'''
    k = KERNELS[name]
    h = 0.8
    r = np.linspace(0.01, (k.support or 3.0) * h * 0.999, 157)
    # the splines' higher derivatives jump at the knots q = 1, 2
    r = r[(np.abs(r / h - 1.0) > 1e-3) & (np.abs(r / h - 2.0) > 1e-3)]
    eps = 1e-6 * h
    fd = (k.w_numpy(r + eps, h, dim) - k.w_numpy(r - eps, h, dim)) / (2 * eps)
    scale = abs(k.dwdr_numpy(r, h, dim)).max()
    np.testing.assert_allclose(k.dwdr_numpy(r, h, dim), fd, rtol=0, atol=1e-7 * scale)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compiled_equals_numpy_twin(name, dim):
    k = KERNELS[name]
    h = 0.37
    _w, _dw = _compiled(k)
    for r in np.linspace(0.0, 3.0 * h, 41):
        assert _w(r, h, dim) == pytest.approx(float(k.w_numpy(r, h, dim)), rel=1e-14, abs=1e-300)
        assert _dw(r, h, dim) == pytest.approx(float(k.dwdr_numpy(r, h, dim)), rel=1e-14, abs=1e-300)


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_swift_gamma_is_support_over_twice_the_kernel_sigma(name, dim):
    # SWIFT's h = H / gamma_K with gamma_K = H / (2 sigma), sigma^2 = <r^2> / d
    # (Dehnen & Aly 2012, table 1); the table holds 7 digits
    k = KERNELS[name]
    if k.support is None:
        pytest.skip("the truncated Gaussian borrows the cubic spline's gamma")
    H = k.support * 1.0
    knots = [1.0, 2.0]
    m0, _ = quad(lambda r: r ** (dim - 1) * k.w_numpy(r, 1.0, dim), 0.0, H, points=knots, limit=200)
    m2, _ = quad(lambda r: r ** (dim + 1) * k.w_numpy(r, 1.0, dim), 0.0, H, points=knots, limit=200)
    assert k.swift_gamma[dim - 1] == pytest.approx(H / (2.0 * math.sqrt(m2 / m0 / dim)), rel=1e-6)


@pytest.mark.parametrize("name", [n for n in sorted(KERNELS) if KERNELS[n].support is not None])
@pytest.mark.parametrize("dim", [1, 2, 3])
def test_compact_kernels_vanish_smoothly_at_their_support(name, dim):
    # W and dW/dr go to zero at the support (no jump for the force to feel),
    # and W decreases monotonically from the centre
    k = KERNELS[name]
    H = k.support
    assert k.w_numpy(H, 1.0, dim) == 0.0 and k.w_numpy(H * 1.01, 1.0, dim) == 0.0
    assert abs(k.dwdr_numpy(H * (1 - 1e-6), 1.0, dim)) < 1e-9 * abs(k.dwdr_numpy(0.5 * H, 1.0, dim))
    r = np.linspace(0.0, H, 301)
    assert np.all(np.diff(k.w_numpy(r, 1.0, dim)) <= 0.0)


def test_cubic_compact_support_and_gaussian_exponent():
    c = KERNELS["cubic"]
    assert c.w_numpy(2.0, 1.0, 2) == 0.0 and c.w_numpy(2.5, 1.0, 3) == 0.0
    # NOTES erratum 3: exponent -r^2/h^2, so W(h)/W(0) = 1/e for any h
    g = KERNELS["gaussian"]
    assert g.w_numpy(0.3, 0.3, 2) / g.w_numpy(0.0, 0.3, 2) == pytest.approx(math.exp(-1.0), rel=1e-14)


def test_gaussian_exp_matches_the_exact_exp_to_round_off():
    # the table-and-polynomial exp(-t) the Gaussian's loops use (so they
    # vectorise) against numpy's exp: every table interval, its ends, and
    # random points; 0 from t = EXP_T_MAX (q = 8) on
    from toystar.kernels import gaussian as g

    exp_neg = numba.njit(lambda t: g.exp_neg(t))
    steps = np.arange(int(g.EXP_T_MAX) * g.EXP_STEPS) / g.EXP_STEPS
    ends = np.nextafter(steps + 1 / g.EXP_STEPS, 0.0)
    t = np.concatenate([steps, steps + 0.5 / g.EXP_STEPS, ends, 64.0 * np.random.default_rng(3).random(20000)])
    t = t[t < g.EXP_T_MAX]
    got = np.array([exp_neg(v) for v in t])
    rel = np.abs(got - np.exp(-t)) / np.exp(-t)
    assert rel.max() < 4e-16
    assert exp_neg(g.EXP_T_MAX) == 0.0 and exp_neg(100.0) == 0.0 and exp_neg(math.inf) == 0.0
    assert math.isnan(exp_neg(math.nan))  # a blow-up stays visible
