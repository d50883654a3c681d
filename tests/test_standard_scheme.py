"""The standard scheme (viscosity, energy equation): oracle agreement,
conservation, and the head-on collision of the physics issue."""

import math

import numpy as np
import pytest

from toystar import sph
from toystar.config import parse_config
from toystar.kernels import KERNELS
from toystar.simulation import NumericalError, Simulation
from toystar.sph import oracle
from toystar.validate import collision


def _state(rng, n, dim, varying_h, h0):
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.uniform(-1.0, 1.0, (n, dim))
    vel = np.zeros((n, 3))
    vel[:, :dim] = rng.normal(0.0, 0.5, (n, dim)) - 0.8 * pos[:, :dim]  # converging: viscosity acts
    m = rng.uniform(0.5, 1.5, n) / n
    h = h0 * (rng.uniform(0.7, 1.3, n) if varying_h else np.ones(n))
    u = rng.uniform(0.5, 1.5, n)
    alpha = rng.uniform(0.1, 1.0, n)
    return pos, vel, m, h, u, alpha


STANDARD_ORACLE_CASES = [
    ("cubic", dim, varying_h, pair_once)
    for dim in (1, 2, 3)
    for varying_h in (False, True)
    for pair_once in (False, True)
] + [("gaussian", 2, True, True)]  # the cut Gaussian, each pair once (its one-h mask: test_sph_oracle.py)


@pytest.mark.parametrize("name,dim,varying_h,pair_once", STANDARD_ORACLE_CASES)
def test_compiled_standard_force_equals_oracle(name, dim, varying_h, pair_once, rng):
    # acceleration, du/dt and v_sig of the compiled gather and pair-once loops
    # against the all-pairs numpy form of the same equations: sums of ~50
    # terms of both signs, relative round-off ~1e-15 of the largest term
    n = 400
    pos, vel, m, h, u, alpha = _state(rng, n, dim, varying_h, 0.2 * (300 / n) ** (1 / dim))
    kernel = KERNELS[name]
    cutoff = kernel.support or 3.0
    params = {"vel": vel, "u": u, "alpha_i": alpha, "eos": "adiabatic", "gamma": 5.0 / 3.0, "alpha": 1.0, "beta": 2.0}
    perm, p = sph.evaluate(pos, m, h, name, dim, pair_once=pair_once, scheme="standard", standard=params)
    rho_o = oracle.density(pos, m, h, kernel, dim, cutoff)
    P_o = (5.0 / 3.0 - 1.0) * rho_o * u
    cs_o = np.sqrt(5.0 / 3.0 * P_o / rho_o)
    acc_o, du_o, vs_o = oracle.standard_force(pos, vel, m, h, P_o, rho_o, cs_o, alpha, 2.0, kernel, dim, cutoff)
    np.testing.assert_allclose(p.rho, rho_o[perm], rtol=1e-12)
    np.testing.assert_allclose(p.acc[:, :dim], acc_o[perm], rtol=0, atol=1e-12 * np.abs(acc_o).max())
    np.testing.assert_allclose(p.du, du_o[perm], rtol=0, atol=1e-12 * np.abs(du_o).max())
    np.testing.assert_allclose(p.vsig, vs_o[perm], rtol=1e-13)
    assert np.abs(acc_o).max() > 0 and np.abs(du_o).max() > 0


@pytest.mark.parametrize("pair_once", [False, True])
def test_standard_force_of_coincident_and_nearly_coincident_pairs_equals_oracle(pair_once, rng):
    # a pair on top of each other (r = 0) and one 1e-160 apart, where r^2 is
    # subnormal and 1 / r^2 would overflow (pair-once: 1 / r and the kernel
    # gradients from the density loop's pair cache, and r = r^2 / r):
    # accelerations, du/dt and v_sig stay finite, the first two equal to the
    # all-pairs form
    n = 300
    pos, vel, m, h, u, alpha = _state(rng, n, 2, True, 0.2)
    pos[1] = pos[0]
    pos[2:4] = 0.0  # (at the origin, where 1e-160 is representable as an offset)
    pos[3, 0] = 1e-160
    kernel = KERNELS["cubic"]
    params = {"vel": vel, "u": u, "alpha_i": alpha, "eos": "adiabatic", "gamma": 5.0 / 3.0, "alpha": 1.0, "beta": 2.0}
    perm, p = sph.evaluate(pos, m, h, "cubic", 2, pair_once=pair_once, scheme="standard", standard=params)
    rho_o = oracle.density(pos, m, h, kernel, 2, 2.0)
    P_o = (5.0 / 3.0 - 1.0) * rho_o * u
    cs_o = np.sqrt(5.0 / 3.0 * P_o / rho_o)
    acc_o, du_o, _ = oracle.standard_force(pos, vel, m, h, P_o, rho_o, cs_o, alpha, 2.0, kernel, 2, 2.0)
    assert np.isfinite(p.acc).all() and np.isfinite(p.du).all() and np.isfinite(p.vsig).all()
    np.testing.assert_allclose(p.acc[:, :2], acc_o[perm], rtol=0, atol=1e-12 * np.abs(acc_o).max())
    np.testing.assert_allclose(p.du, du_o[perm], rtol=0, atol=1e-12 * np.abs(du_o).max())


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("pair_once", [False, True])
def test_standard_force_with_large_particles_equals_oracle(dim, pair_once, rng):
    # h over a factor of 10 and cells following the median h: half the
    # particles are large, and their pairs come from the wide stencil and the
    # large particles' grid, each side summing its own; with conductivity in
    # 1D and 2D, and the Balsara limiter in 2D (the variants other tests
    # compile too: the Sod tube's conductivity in 1D, the switch's restart
    # test in 2D)
    n = 500
    pos, vel, m, _, u, alpha = _state(rng, n, dim, False, 0.0)
    h = 0.06 * (300 / n) ** (1 / dim) * np.exp(rng.uniform(0.0, math.log(10.0), n))
    kernel = KERNELS["cubic"]
    params = {
        "vel": vel, "u": u, "alpha_i": alpha, "eos": "adiabatic", "gamma": 5.0 / 3.0, "alpha": 1.0, "beta": 2.0,
        "conductivity": dim < 3, "balsara": dim == 2,
    }  # fmt: skip
    perm, p = sph.evaluate(
        pos, m, h, "cubic", dim, pair_once=pair_once, scheme="standard", standard=params, cell_quantile=0.5
    )
    rho_o = oracle.density(pos, m, h, kernel, dim, 2.0)
    P_o = (5.0 / 3.0 - 1.0) * rho_o * u
    cs_o = np.sqrt(5.0 / 3.0 * P_o / rho_o)
    balsara = p.balsara[np.argsort(perm)] if dim == 2 else None  # (the loop's own factors, in the input order)
    if dim == 2:
        assert 0.05 < balsara.mean() < 0.95  # (the limiter acts: neither all 1 nor all 0)
    acc_o, du_o, vs_o = oracle.standard_force(
        pos, vel, m, h, P_o, rho_o, cs_o, alpha, 2.0, kernel, dim, 2.0, balsara=balsara, u=u if dim < 3 else None
    )
    np.testing.assert_allclose(p.rho, rho_o[perm], rtol=1e-12)
    np.testing.assert_allclose(p.acc[:, :dim], acc_o[perm], rtol=0, atol=1e-12 * np.abs(acc_o).max())
    np.testing.assert_allclose(p.du, du_o[perm], rtol=0, atol=1e-12 * np.abs(du_o).max())
    np.testing.assert_allclose(p.vsig, vs_o[perm], rtol=1e-13)


def test_collision_without_viscosity_interpenetrates():
    # the report's physics: the stars pass through each other (t = 1)
    sim, _, _ = collision(0.005, 200, viscosity="none", eos="polytropic")
    x0 = sim.p.pos[sim.p.body == 0, 0]
    assert (x0 > 0.3).mean() > 0.5


def test_collision_with_viscosity_stops_heats_and_conserves():
    # t = 1: the discs have met at x = 0 and stopped there
    sim, d0, d1 = collision(0.005, 200)
    p = sim.p
    x0 = p.pos[p.body == 0, 0]
    x1 = p.pos[p.body == 1, 0]
    # no interpenetration: measured 0.2% of body 0 beyond x = 0.3 (about 4 h
    # past the contact plane), against 90% without viscosity
    assert (x0 > 0.3).mean() < 0.01 and (x1 < -0.3).mean() < 0.01
    # shock heating: measured thermal energy 0.51 -> 1.82 (kinetic energy 8 went in)
    assert d1["thermal"] > 2.5 * d0["thermal"]
    # momentum to round-off: every pair term is antisymmetric
    scale = float(np.sum(p.mass * np.linalg.norm(p.vel, axis=1))) + 4.0
    for c in ("px", "py", "pz", "Lz"):
        assert abs(d1[c] - d0[c]) < 1e-13 * scale
    # total energy: the energy equation holds pair by pair; what remains is
    # the leapfrog's truncation error, measured 3.2e-3 (dt = 0.005)
    assert abs(d1["total"] / d0["total"] - 1) < 6e-3


def test_seed_plus_head_on_collision_runs_to_its_end_and_conserves_energy():
    # the study's own run file (2 x 2000 particles, adaptive h, Cullen &
    # Dehnen, the adiabatic gas, Courant steps): measured 1043 steps, total
    # energy -1.4e-5 relative, dozens of particles thrown out to h_max. With
    # the grad-h factor of a capped h taken from its formula (near 0 for a
    # particle with few neighbours left) it stopped at t = 0.48 with
    # non-finite accelerations; at the cap Omega = 1 (grad_h_omega)
    from toystar.config import load_config
    from toystar.studies import study_files

    (path,) = [f for f in study_files("seed-plus") if f.name == "headon_plus.toml"]
    sim = Simulation(load_config(path))
    e0 = sim.diagnostics()["total"]
    assert sim.run()
    p = sim.p
    assert sim.time == pytest.approx(1.0, abs=1e-12) and (p.h >= sim.h_max).sum() > 10
    assert abs(sim.diagnostics()["total"] / e0 - 1) < 1e-4
    assert np.isfinite(p.rho).all() and np.isfinite(p.h).all()


def test_collision_energy_error_converges_with_dt():
    # measured relative errors 3.2e-3, 3.3e-4 at dt = 0.005, 0.0025: at least
    # second order (leapfrog with predicted v and u in the forces)
    errs = []
    for dt in (0.005, 0.0025):
        _, d0, d1 = collision(dt, int(round(1.0 / dt)))
        errs.append(abs(d1["total"] / d0["total"] - 1))
    assert math.log2(errs[0] / errs[1]) > 1.8


def test_adiabatic_star_without_viscosity_keeps_its_entropy():
    # no shocks, no viscosity: the energy equation is the adiabat's, so
    # A = (gamma - 1) u / rho^(gamma - 1) stays at k (the isentropic start)
    # to the SPH error of the continuity equation. Measured after three
    # breathing periods of the undamped star (N = 400): max |A/k - 1| =
    # 0.0078, median 0.00037; a missing factor in du/dt gives O(1).
    cfg = parse_config(
        {
            "dim": 2,
            "kernel": "cubic",
            "smoothing_length": 0.1,
            "dt": 0.01,
            "steps": 300,
            "output_every": 300,
            "damping": 0.0,
            "eos": "adiabatic",
            "body": [{"n_particles": 400}],
        }
    )
    sim = Simulation(cfg)
    sim.run()
    gamma = cfg.resolved_gamma()
    A = (gamma - 1.0) * sim.p.u / sim.p.rho ** (gamma - 1.0)
    assert np.abs(A / cfg.k - 1).max() < 0.02
    assert np.median(np.abs(A / cfg.k - 1)) < 0.002


def _timed_collision(tmp_path=None, courant=0.3, t_end=0.6, interval=0.25, n=300):
    cfg = parse_config(
        {
            "dim": 2,
            "kernel": "cubic",
            "smoothing_length": 0.1,
            "dt": "courant",
            "courant": courant,
            "t_end": t_end,
            "output_interval": interval,
            "damping": 0.0,
            "gravity": 0.0,
            "viscosity": "monaghan",
            "eos": "adiabatic",
            "body": [
                {"n_particles": n, "center": [-1.0, 0.0], "velocity": [2.0, 0.0]},
                {"n_particles": n, "center": [1.0, 0.0], "velocity": [-2.0, 0.0]},
            ],
        }
    )
    return cfg


def test_courant_run_lands_exactly_on_output_times_and_t_end():
    cfg = _timed_collision()
    sim = Simulation(cfg)
    outputs = []
    sim.run(on_output=lambda s: outputs.append((s.time, s.last_dt)))
    # t_end = 0.6 is not a multiple of 0.25: outputs at 0, 0.25, 0.5 and 0.6 exactly
    assert [t for t, _ in outputs] == [0.0, 0.25, 0.5, 0.6]
    # every step obeys the Courant and force conditions of its start
    steps = [dt for _, dt in outputs[1:]]
    assert all(0 < dt <= 0.1 for dt in steps)
    assert sim.time == 0.6 and sim.finished()


def test_courant_leapfrog_energy_error_is_second_order():
    # halving the Courant number halves every step: the energy error of the
    # collision falls by 4 or more (measured 2.1e-4 -> 2.5e-5 for C = 0.4, 0.2)
    errs = []
    for c in (0.4, 0.2):
        sim = Simulation(_timed_collision(courant=c, t_end=0.5, interval=0.5))
        e0 = sim.diagnostics()["total"]
        sim.run()
        errs.append(abs(sim.diagnostics()["total"] / e0 - 1))
    assert math.log2(errs[0] / errs[1]) > 1.6


def test_an_overflowing_courant_step_stops_the_run_instead_of_taking_a_whole_interval():
    # u = 1e300: |a| ~ 1e301 makes min h / |a| underflow, so the force condition
    # gives dt = 0; that once fell back to a step of output_interval
    cfg = _timed_collision()
    cfg = cfg.model_copy(update={"body": [{**b.model_dump(), "internal_energy": 1e300} for b in cfg.body]})
    sim = Simulation(cfg)
    with pytest.raises(NumericalError, match=r"Courant step collapsed to 0 at step 0 .* arithmetic overflows"):
        sim.advance()
    assert sim.time == 0.0 and sim.step_number == 0


def test_a_run_whose_first_courant_step_implies_more_than_a_billion_steps_stops_before_it():
    # u = 1e100: c ~ 1e50, dt ~ 1e-52, some 1e52 steps to t_end: run() stops
    # at once, naming the signal speed; advance() (the benchmarks') is not bounded
    cfg = _timed_collision()
    cfg = cfg.model_copy(update={"body": [{**b.model_dump(), "internal_energy": 1e100} for b in cfg.body]})
    sim = Simulation(cfg)
    outputs = []
    with pytest.raises(NumericalError, match=r"would take [0-9.]+e\+5\d steps to t_end = 0.6 \(at most 1e\+09\)"):
        sim.run(on_output=lambda s: outputs.append(s.time))
    assert sim.step_number == 0 and outputs == [0.0]
    sim.advance()
    assert sim.step_number == 1 and 0.0 < sim.last_dt < 1e-45


def test_collapsing_courant_step_stops_the_run_with_the_particles_named():
    sim = Simulation(_timed_collision())
    sim.advance()
    sim.p.vsig[:3] *= 1e9  # three particles suddenly see an enormous signal speed
    with pytest.raises(NumericalError, match=r"Courant step collapsed .* ids \[") as info:
        sim.advance()
    for i in sim.p.ids[:3]:
        assert str(int(i)) in str(info.value)
