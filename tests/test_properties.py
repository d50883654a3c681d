"""Property-based tests (hypothesis): kernels and pairwise antisymmetry of the pressure force."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from toystar import sph
from toystar.kernels import KERNELS

kernel_names = st.sampled_from(sorted(KERNELS))
dims = st.integers(1, 3)
hs = st.floats(1e-3, 1e3)
qs = st.floats(0.0, 10.0)


@given(name=kernel_names, dim=dims, h=hs, q=qs)
def test_kernel_positive_and_decreasing(name, dim, h, q):
    k = KERNELS[name]
    w = float(k.w_numpy(q * h, h, dim))
    assert w >= 0.0
    assert float(k.dwdr_numpy(q * h, h, dim)) <= 0.0
    assert w <= float(k.w_numpy(0.0, h, dim)) * (1 + 1e-12)


@given(dim=dims, h=hs, q=st.floats(2.0, 100.0))
def test_cubic_compact_support(dim, h, q):
    k = KERNELS["cubic"]
    assert k.w_numpy(q * h, h, dim) == 0.0 and k.dwdr_numpy(q * h, h, dim) == 0.0


@given(name=kernel_names, dim=dims, h=hs, s=st.floats(0.1, 10.0))
def test_kernel_scales_as_h_to_minus_d(name, dim, h, s):
    # W(r, h) = h^-d F(r/h): W(s r, s h) = s^-d W(r, h)
    k = KERNELS[name]
    r = 0.7 * h
    a = float(k.w_numpy(s * r, s * h, dim))
    b = float(k.w_numpy(r, h, dim)) * s**-dim
    assert math.isclose(a, b, rel_tol=1e-12)


@given(name=kernel_names, dim=dims, q=st.floats(0.05, 1.9).filter(lambda q: abs(q - 1.0) > 1e-3))
def test_kernel_derivative_consistency(name, dim, q):
    k = KERNELS[name]
    h = 1.0
    e = 1e-6
    fd = (float(k.w_numpy(q + e, h, dim)) - float(k.w_numpy(q - e, h, dim))) / (2 * e)
    assert math.isclose(fd, float(k.dwdr_numpy(q, h, dim)), rel_tol=1e-6, abs_tol=1e-9)


@settings(max_examples=30, deadline=None)
@given(
    # antisymmetry is the traversal's (kernel-independent) doing: the cubic
    # (compact) in every dimension and the cut Gaussian in 2D and 3D cover
    # both kinds of loop; each (kernel, dim) compiles its own loops on a
    # fresh clone (10-20 s each), and the Gaussian's 1D loops served this
    # test alone
    case=st.sampled_from([("cubic", 1), ("cubic", 2), ("cubic", 3), ("gaussian", 2), ("gaussian", 3)]),
    n=st.integers(2, 60),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(0.05, 3.0),
    varying=st.booleans(),
)
def test_pair_forces_are_antisymmetric(case, n, seed, spread, varying):
    name, dim = case
    # sum_i m_i a_i = 0: each pair's forces are equal and opposite
    rng = np.random.default_rng(seed)
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.uniform(-spread, spread, (n, dim))
    m = rng.uniform(0.1, 1.0, n)
    h = 0.3 * (rng.uniform(0.6, 1.4, n) if varying else np.ones(n))
    perm, rho, P, acc = sph.evaluate(pos, m, h, name, dim, reach=2)
    m = m[perm]
    scale = (m[:, None] * np.abs(acc)).sum() + 1e-300
    assert np.abs((m[:, None] * acc).sum(0)).max() <= 1e-12 * scale
