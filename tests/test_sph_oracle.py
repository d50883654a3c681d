"""Compiled density and acceleration equal the all-pairs numpy oracle to round-off."""

import math

import numpy as np
import pytest

from toystar import eos, sph
from toystar.kernels import KERNELS
from toystar.sph import oracle


def _random_particles(rng, n, dim, varying_h, spread=1.0, h0=0.15):
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.uniform(-spread, spread, (n, dim))
    m = rng.uniform(0.5, 1.5, n) / n
    h = h0 * (rng.uniform(0.7, 1.3, n) if varying_h else np.ones(n))
    return pos, m, h


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("mode", ["cells", "all_pairs"])
@pytest.mark.parametrize("varying_h", [False, True])
@pytest.mark.parametrize("reach", [1, 2, 3])
def test_compiled_equals_oracle(name, dim, mode, varying_h, reach, rng):
    kernel = KERNELS[name]
    pos, m, h = _random_particles(rng, 300, dim, varying_h)
    all_pairs = mode == "all_pairs"
    if kernel.support is not None:
        cutoff = kernel.support
    else:
        cutoff = math.inf if all_pairs else 3.0
    perm, rho, P, acc = sph.evaluate(pos, m, h, name, dim, cutoff, all_pairs, reach)
    rho_o = oracle.density(pos, m, h, kernel, dim, cutoff)[perm]
    # sums of ~100 positive terms in another order: relative round-off ~1e-15
    np.testing.assert_allclose(rho, rho_o, rtol=1e-12)
    acc_o = oracle.pressure_acceleration(pos, m, h, eos.pressure(rho_o, 0.1, 1.0), rho_o, kernel, dim, cutoff)[perm]
    scale = np.abs(acc_o).max()
    np.testing.assert_allclose(acc[:, :dim], acc_o, rtol=0, atol=1e-12 * scale)
    assert np.all(acc[:, dim:] == 0.0)


def test_pair_forces_sum_to_zero(rng):
    # antisymmetry: sum_i m_i a_i = 0 to round-off for any particle set
    pos, m, h = _random_particles(rng, 500, 2, True, h0=0.1)
    perm, rho, P, acc = sph.evaluate(pos, m, h, "cubic", 2)
    total = (m[perm][:, None] * acc).sum(0)
    assert np.abs(total).max() < 1e-13 * (m[perm][:, None] * np.abs(acc)).sum()


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("n", [300, 2000])
@pytest.mark.parametrize("varying_h", [False, True])
def test_pair_once_loops_equal_oracle(dim, n, varying_h, rng):
    # the pair-once loops (compact kernel; one h, or each side of a pair with
    # its own h) against the N x N oracle, which sums the same pairs in
    # another order
    kernel = KERNELS["cubic"]
    pos, m, h = _random_particles(rng, n, dim, varying_h, h0=0.15 * (300 / n) ** (1 / dim))
    perm, rho, P, acc = sph.evaluate(pos, m, h, "cubic", dim, pair_once=True)
    rho_o = oracle.density(pos, m, h, kernel, dim, 2.0)[perm]
    np.testing.assert_allclose(rho, rho_o, rtol=1e-12)
    acc_o = oracle.pressure_acceleration(pos, m, h, eos.pressure(rho_o, 0.1, 1.0), rho_o, kernel, dim, 2.0)[perm]
    np.testing.assert_allclose(acc[:, :dim], acc_o, rtol=0, atol=1e-12 * np.abs(acc_o).max())
    assert np.all(acc[:, dim:] == 0.0)
    # each pair once with opposite signs: total momentum vanishes to round-off
    mp = m[perm][:, None]
    assert np.abs((mp * acc).sum(0)).max() < 1e-14 * (mp * np.abs(acc)).sum()


def test_pair_once_refuses_what_it_cannot_do(rng):
    pos, m, h = _random_particles(rng, 50, 2, True)
    with pytest.raises(ValueError, match="compact kernel"):
        sph.evaluate(pos, m, h, "gaussian", 2, pair_once=True)
    with pytest.raises(ValueError, match="reach 1"):
        sph.evaluate(pos, m, h, "cubic", 2, reach=2, pair_once=True)
