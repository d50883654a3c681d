"""div v and curl v, the viscosity switches, the Balsara limiter and the
artificial conductivity of the standard scheme."""

import numpy as np
import pytest

from toystar import sph
from toystar.kernels import KERNELS
from toystar.sph import oracle
from toystar.validate import sod

PARAMS = {"eos": "adiabatic", "gamma": 5.0 / 3.0, "alpha": 1.0, "beta": 2.0}


def _random_state(rng, n, dim, varying_h):
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.uniform(-1.0, 1.0, (n, dim))
    vel = np.zeros((n, 3))
    vel[:, :dim] = rng.normal(0.0, 0.5, (n, dim)) - 0.8 * pos[:, :dim]
    m = rng.uniform(0.5, 1.5, n) / n
    h = 0.2 * (300 / n) ** (1 / dim) * (rng.uniform(0.7, 1.3, n) if varying_h else np.ones(n))
    return pos, vel, m, h, rng.uniform(0.5, 1.5, n), rng.uniform(0.1, 1.0, n)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("varying_h", [False, True])
@pytest.mark.parametrize("pair_once", [False, True])
def test_div_and_curl_of_the_density_loop_equal_the_oracle(dim, varying_h, pair_once, rng):
    pos, vel, m, h, u, alpha = _random_state(rng, 400, dim, varying_h)
    params = {**PARAMS, "vel": vel, "u": u, "alpha_i": alpha}
    perm, p = sph.evaluate(pos, m, h, "cubic", dim, pair_once=pair_once, scheme="standard", standard=params)
    rho = oracle.density(pos, m, h, KERNELS["cubic"], dim, 2.0)
    divv, curl = oracle.velocity_derivatives(pos, vel, m, h, rho, KERNELS["cubic"], dim, 2.0)
    np.testing.assert_allclose(p.divv, divv[perm], rtol=0, atol=1e-12 * np.abs(divv).max())
    np.testing.assert_allclose(p.curl, curl[perm], rtol=0, atol=1e-12 * max(np.abs(curl).max(), 1.0))
    assert np.abs(divv).max() > 0.1 and (dim == 1 or np.abs(curl).max() > 0.1)


def _lattice(dim, n, rng, jitter=0.005):
    s = 2.0 / n
    axes = np.meshgrid(*[np.arange(n) * s - 1 + s / 2] * dim, indexing="ij")
    pos = np.zeros((n**dim, 3))
    for k in range(dim):
        pos[:, k] = axes[k].ravel()
    pos[:, :dim] += rng.normal(0.0, jitter * s, (n**dim, dim))
    return pos, np.full(len(pos), s**dim), np.full(len(pos), 1.3 * s)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_div_and_curl_of_an_expanding_rotating_flow_are_exact(dim, rng):
    # v = a r + Omega z x r: div v = a d, curl v = 2 Omega z (3.5% in the interior of
    # a lattice jittered by 0.5% of a spacing; a disordered one has the zeroth-order
    # error of this estimate, 13% at 5%)
    pos, m, h = _lattice(dim, {1: 200, 2: 40, 3: 16}[dim], rng)
    a, omega = 0.3, 0.7
    vel = np.zeros_like(pos)
    vel[:, :dim] = a * pos[:, :dim]
    if dim >= 2:
        vel[:, 0] -= omega * pos[:, 1]
        vel[:, 1] += omega * pos[:, 0]
    params = {**PARAMS, "eos": "polytropic", "gamma": 2.0, "vel": vel, "alpha_i": np.zeros(len(pos))}
    perm, p = sph.evaluate(pos, m, h, "cubic", dim, scheme="standard", standard=params)
    inner = np.all(np.abs(pos[perm, :dim]) < 0.6, axis=1)
    np.testing.assert_allclose(p.divv[inner], a * dim, rtol=0.035)
    np.testing.assert_allclose(p.curl[inner, 2], 2 * omega if dim >= 2 else 0.0, rtol=0.035, atol=1e-12)
    np.testing.assert_allclose(p.curl[inner, :2], 0.0, atol=0.035 * 2 * omega)


def test_balsara_factor_is_near_one_in_compression_and_near_zero_in_shear(rng):
    pos, m, h = _lattice(2, 40, rng)
    out = {}
    for name, (a, omega) in {"compression": (-1.0, 0.0), "rotation": (0.0, 1.0)}.items():
        vel = np.zeros_like(pos)
        vel[:, :2] = a * pos[:, :2]
        vel[:, 0] -= omega * pos[:, 1]
        vel[:, 1] += omega * pos[:, 0]
        params = {**PARAMS, "vel": vel, "u": np.ones(len(pos)), "alpha_i": np.ones(len(pos)), "balsara": True}
        perm, p = sph.evaluate(pos, m, h, "cubic", 2, scheme="standard", standard=params)
        inner = np.all(np.abs(pos[perm, :2]) < 0.6, axis=1)
        out[name] = p.balsara[inner]
        # f = |div v| / (|div v| + |curl v| + 1e-4 c / h) from the loop's own div and curl
        cs = np.sqrt(PARAMS["gamma"] * p.pressure / p.rho)
        expect = np.abs(p.divv) / (np.abs(p.divv) + np.linalg.norm(p.curl, axis=1) + 1e-4 * cs / h[perm])
        np.testing.assert_allclose(p.balsara, expect, rtol=1e-12)
    assert out["compression"].min() > 0.95
    assert out["rotation"].max() < 0.05


@pytest.mark.parametrize("gravity", [0.0, 1.0], ids=["pressure-signal", "velocity-signal"])
@pytest.mark.parametrize("pair_once", [False, True])
def test_balsara_and_conductivity_forces_equal_the_oracle_and_conserve_energy(gravity, pair_once, rng):
    dim = 2
    pos, vel, m, h, u, alpha = _random_state(rng, 400, dim, varying_h=True)
    base = {**PARAMS, "vel": vel, "u": u, "alpha_i": alpha, "gravity": gravity}
    perm, p = sph.evaluate(
        pos, m, h, "cubic", dim, pair_once=pair_once, scheme="standard",
        standard={**base, "balsara": True, "conductivity": True},
    )  # fmt: skip
    kernel = KERNELS["cubic"]
    rho = oracle.density(pos, m, h, kernel, dim, 2.0)
    P = (PARAMS["gamma"] - 1.0) * rho * u
    cs = np.sqrt(PARAMS["gamma"] * P / rho)
    inv = np.argsort(perm)
    acc, du, vs = oracle.standard_force(
        pos, vel, m, h, P, rho, cs, alpha, 2.0, kernel, dim, 2.0, balsara=p.balsara[inv], u=u,
        cond_mode=1 if gravity > 0 else 0,
    )  # fmt: skip
    np.testing.assert_allclose(p.acc[:, :dim], acc[perm], rtol=0, atol=1e-12 * np.abs(acc).max())
    np.testing.assert_allclose(p.du, du[perm], rtol=0, atol=1e-12 * np.abs(du).max())
    assert 0.05 < p.balsara.mean() < 0.95
    # every pair term (pressure, viscosity, conduction) gives its two particles
    # equal and opposite energy: sum_i m_i (v_i . a_i + du_i/dt) = 0 to
    # round-off (p.acc holds no external force)
    mm = m[perm]
    work = mm * np.sum(vel[perm, :dim] * p.acc[:, :dim], axis=1)
    heat = mm * p.du
    assert abs(np.sum(work + heat)) < 1e-13 * np.sum(np.abs(work) + np.abs(heat))
    # the conduction term alone (the loop's du less the oracle's without it)
    # moves heat between particles, from hot to cold: sum m du_cond = 0 to
    # round-off. (The oracle, not a second compiled variant without
    # conductivity: that is compiled by no other test.)
    _, du_plain, _ = oracle.standard_force(
        pos, vel, m, h, P, rho, cs, alpha, 2.0, kernel, dim, 2.0, balsara=p.balsara[inv],
    )  # fmt: skip
    cond = p.du - du_plain[perm]
    assert abs(np.sum(mm * cond)) < 1e-13 * np.sum(np.abs(mm * cond))
    assert np.corrcoef(cond, u[perm])[0, 1] < -0.3


@pytest.mark.parametrize("switch", ["morris_monaghan", "cullen_dehnen"])
def test_switch_raises_alpha_at_the_shock_and_lets_it_decay_elsewhere(switch):
    # Sod at t = 0.2 (n_left = 200): the shock is at x = 0.35; the gas left of
    # the rarefaction head (x < -0.24) never moved (until the open end's own
    # rarefaction, from x = -1), and alpha there has decayed over ~8 decay
    # times from its start alpha_max = 1 to near alpha_min
    from toystar.simulation import Simulation
    from toystar.validate import sod_config

    sim = Simulation(sod_config(200, viscosity_switch=switch))
    sim.run()
    x, alpha = sim.p.pos[:, 0], sim.p.alpha
    alpha_min = sim.cfg.alpha_min
    assert alpha[np.abs(x - 0.35) < 0.03].max() > 0.5
    assert alpha[(x < -0.4) & (x > -0.7)].max() < alpha_min + 0.05
    assert alpha.min() >= alpha_min - 1e-12 and alpha.max() <= 1.0 + 1e-12


def test_sod_with_switches_and_conductivity_stays_close_to_the_exact_solution():
    # measured at n_left = 200 (rho, v, P): no switch 0.0123, 0.025, 0.015;
    # within 25% of that with a switch and with conductivity
    plain = sod(200)[0]
    variants = ({"viscosity_switch": "morris_monaghan"}, {"viscosity_switch": "cullen_dehnen"}, {"conductivity": True})
    for keys in variants:
        errs = sod(200, **keys)[0]
        for q in ("rho", "v", "P"):
            assert errs[q] < 1.25 * plain[q], (keys, q, errs[q], plain[q])
