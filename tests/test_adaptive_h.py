"""Adaptive smoothing length: h_i = eta (m_i / rho_i)^(1/d) solved with the
density, d rho / d h, and the grad-h terms that keep energy conserved."""

import math

import numpy as np
import pytest

from toystar.analysis import l1_density_error
from toystar.config import parse_config
from toystar.kernels import KERNELS
from toystar.simulation import Simulation
from toystar.sph import oracle


def _star(dim, n, kernel="cubic", **over):
    data = {
        "dim": dim,
        "kernel": kernel,
        "smoothing_length": "adaptive",
        "dt": 0.01,
        "steps": 10,
        "output_every": 10,
        "body": [{"n_particles": n}],
    }
    data.update(over)
    return parse_config(data)


@pytest.mark.parametrize("dim,n", [(1, 100), (2, 400), (3, 1000)])
def test_h_and_density_satisfy_h_eta_relation(dim, n):
    # the Newton-Raphson sweeps stop when no h moves by more than 1e-4 h;
    # the relation then holds to about d * 1e-4 (measured 1.8e-4 in 2D)
    sim = Simulation(_star(dim, n))
    p = sim.p
    target = sim.cfg.eta * (p.mass / p.rho) ** (1.0 / dim)
    assert np.abs(p.h / target - 1).max() < 1e-3
    # and rho is the SPH sum at those h (all-pairs oracle): to round-off for
    # a particle summed at its h, to second order in the step for one whose
    # last Newton step (below H_ACCEPT = 1e-3 h) carried its density along
    # (measured at most 5.1e-7 relative); most are summed at their h
    rho_o = oracle.density(p.pos, p.mass, p.h, KERNELS["cubic"], dim, 2.0)
    np.testing.assert_allclose(p.rho, rho_o, rtol=10 * sim.H_ACCEPT**2)
    assert np.mean(np.abs(p.rho / rho_o - 1) < 1e-12) > 0.5


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_drho_dh_equals_finite_differences(dim):
    # central differences of the oracle density in each particle's own h,
    # step 1e-5 h: truncation ~1e-10, round-off ~1e-11 of rho / h
    sim = Simulation(_star(dim, 300))
    p = sim.p
    # the density loop at the converged h (a particle whose last Newton step
    # carried its density along holds the d rho / d h of its previous h)
    sim.scheme.density(sim._traversal(p, sim.cell_size(p)), p, sim._work, sim.cfg)
    eps = 1e-5
    kern = KERNELS["cubic"]
    up = oracle.density(p.pos, p.mass, p.h * (1 + eps), kern, dim, 2.0)
    down = oracle.density(p.pos, p.mass, p.h * (1 - eps), kern, dim, 2.0)
    fd = (up - down) / (2 * eps * p.h)
    scale = np.abs(p.rho / p.h).max()
    np.testing.assert_allclose(sim._work["drho_dh"], fd, rtol=0, atol=1e-7 * scale)


def test_grad_h_terms_make_the_energy_error_second_order():
    # undamped star in its linear gravity, polytrope, adaptive h. With the
    # grad-h factor Omega the energy error falls as dt^2 (measured 9.9e-4,
    # 2.3e-4 at dt = 0.01, 0.005 over t = 2); without it the error stays at
    # 4e-2 whatever dt (the forces are then not the gradient of the energy)
    errs = []
    for dt in (0.01, 0.005):
        steps = int(round(2.0 / dt))
        sim = Simulation(_star(2, 300, dt=dt, steps=steps, output_every=steps, damping=0.0))
        e0 = sim.diagnostics()["total"]
        sim.run()
        errs.append(abs(sim.diagnostics()["total"] / e0 - 1))
    assert errs[0] < 2e-3
    assert math.log2(errs[0] / errs[1]) > 1.7


def test_adaptive_star_relaxes_to_the_exact_profile():
    # measured L1 = 0.0089 at N = 400 (eta = 1.2); 0.015 as for the newer kernels
    cfg = _star(2, 400, steps=800, output_every=800)
    sim = Simulation(cfg)
    sim.run()
    p = sim.p
    assert l1_density_error(p.pos, p.mass, p.rho, sim.gravity, 0.75, cfg.k, cfg.n) < 0.015
    assert p.h.max() > 1.5 * p.h.min()  # h did adapt: larger at the thin edge


def test_newton_keeps_an_h_at_its_root_and_steps_towards_it():
    # at the root (f a rounding error below 0, so lo = h) the step is h
    # itself: it must be kept, not taken for a step outside the bracket
    # (which once doubled h and cost ten bisection sweeps a step)
    sim = Simulation(_star(2, 50))
    newton = sim.loops.scheme.newton_h

    def fresh(k):
        return np.zeros(k), np.full(k, np.inf), np.zeros(k, dtype=bool), np.zeros(k, dtype=bool)

    h = np.array([1.0, 1.0, 1.0])
    m = np.ones(3)
    rho = np.array([1.0 - 1e-16, 0.5, 2.0])  # m (eta / h)^2 = 1 with eta = 1
    drho = np.full(3, 1.0)
    lo, hi, active, took = fresh(3)
    count = newton(h, m, rho, drho, 1.0, 1e-4, 1e-3, 10.0, lo, hi, active, took)
    assert h[0] == 1.0 and count == 2 and active.tolist() == [False, True, True]
    assert took.tolist() == [False, True, True]
    # too little mass in the kernel: h grows; too much: h shrinks (Newton: h - f / f')
    assert h[1] == pytest.approx(1.0 + 0.5 / 3.0) and h[2] == pytest.approx(1.0 - 1.0 / 3.0)
    # the first sweep stores the brackets of the active particles only (the
    # only ones a later sweep reads): 1 is too light (lo = h), 2 too heavy
    # (hi = h), and 0's are left as they were
    assert lo.tolist() == [0.0, 1.0, 0.0] and hi.tolist() == [np.inf, np.inf, 1.0]
    # a particle that did not step does not step again with the same rho (its
    # bracket moves to its h, and its step stays there): the later sweeps
    # take only those that stepped
    before = h.copy()
    args = (h, m, rho, drho, 1.0, 1e-4, 1e-3, 10.0, lo, hi, active, took)
    assert sim.loops.scheme.newton_h_subset(np.arange(1), *args) == 0
    np.testing.assert_array_equal(h, before)
    assert lo[0] == 1.0 and hi[0] == np.inf
    assert active.tolist() == [False, True, True] and took.tolist() == [False, True, True]


def test_a_particle_that_loses_its_neighbours_keeps_h_max_and_a_finite_state():
    # a 1D random star of 100 particles in its gravity: two start 9e-5
    # apart, and their pressure throws one out at about 3 (sound speeds);
    # by t = 0.26 it is more than 2 h_max from the rest. Its h stays at the
    # cap, where Omega = 1 (the formula's 0 for a self term alone once gave
    # div v = 0 / 0, then a NaN h and density, and the run went on)
    cfg = parse_config(
        {"dim": 1, "kernel": "cubic", "smoothing_length": "adaptive", "dt": "courant", "t_end": 0.3,
         "output_interval": 0.3, "gravity": "equilibrium", "damping": 1.0, "body": [{"n_particles": 100}]}
    )  # fmt: skip
    sim = Simulation(cfg)
    sim.run()
    p = sim.p
    i = int(np.argmin(p.pos[:, 0]))
    gap = np.sort(p.pos[:, 0])[1] - p.pos[i, 0]
    assert gap > 2.0 * sim.h_max and p.h[i] == sim.h_max  # (alone: no neighbour within its support)
    assert p.rho[i] == pytest.approx(p.mass[i] * float(KERNELS["cubic"].w_numpy(0.0, sim.h_max, 1)), rel=1e-12)
    for values in (p.h, p.rho, p.divv, p.vel, p.alpha if p.alpha is not None else p.h):
        assert np.isfinite(values).all()
    assert p.divv[i] == 0.0
    assert all(np.isfinite(v) for v in sim.diagnostics().values())


def test_omega_is_one_for_an_h_held_at_the_cap():
    # below h_max: Omega = 1 + h / (d rho) d rho / d h divides P / rho^2, div v
    # and curl v; at the cap h no longer follows rho, so Omega = 1 (the
    # formula's 0.01 here, for a particle with few neighbours left, made its
    # pressure force 100 times too strong: the seed-plus head-on collision
    # blew up at t = 0.48 with 4 particles at the cap)
    from toystar.particles import component_array

    sim = Simulation(_star(2, 50))
    h = np.array([0.1, 0.2])
    rho = np.ones(2)
    drho_dh = np.array([-1.0, -9.9])
    pr, divv, curl = np.ones(2), np.ones(2), component_array(2, np.ones((2, 3)))
    sim.loops.scheme.grad_h_omega(h, rho, drho_dh, pr, divv, curl, 0.2)
    omega = np.array([1.0 + 0.1 / 2 * -1.0, 1.0])
    np.testing.assert_allclose(pr, 1.0 / omega, rtol=1e-15)
    np.testing.assert_allclose(divv, 1.0 / omega, rtol=1e-15)
    np.testing.assert_allclose(curl[:, 2], 1.0 / omega, rtol=1e-15)


def test_a_non_finite_h_stops_the_run_naming_the_particle():
    from toystar.simulation import NumericalError

    sim = Simulation(_star(2, 100))
    sim.p.h[7] = np.nan
    with pytest.raises(NumericalError, match=rf"ids \[{sim.p.ids[7]}\]; h = \[nan\].*likely cause: a non-finite h"):
        sim.advance()


def test_a_small_newton_step_converges_without_another_sum():
    # f = rho - m (eta / h)^2 with the density of a power law rho(h) = h^-a:
    # a step of 5e-4 h (between the tolerance 1e-4 and the acceptance 1e-3)
    # is taken, the density carried along it to first order, and the
    # particle is not summed again: its h then solves the relation to
    # second order in the step (here about 5e-7), where a step of 5e-3
    # leaves it to be summed again with its old density
    sim = Simulation(_star(2, 50))
    newton = sim.loops.scheme.newton_h
    a = 1.0
    for rel, again in ((5e-4, False), (5e-3, True)):
        h = np.array([1.0])
        rho = np.array([1.0])
        drho = np.array([-a])
        m = np.array([(1.0 + rel) / (1.0 + 2.0 * rel)])  # f = 1 - m, f' = 2 m - a: dh = (m - 1) / (2 m - a) = -rel
        lo, hi, active, took = np.zeros(1), np.full(1, np.inf), np.zeros(1, dtype=bool), np.zeros(1, dtype=bool)
        count = newton(h, m, rho, drho, 1.0, 1e-4, 1e-3, 10.0, lo, hi, active, took)
        dh = (m[0] - 1.0) / (2.0 * m[0] - a)
        assert h[0] == pytest.approx(1.0 + dh, rel=1e-14) and took[0]
        assert count == int(again) and active[0] == again
        if again:
            assert rho[0] == 1.0  # (summed again at the new h)
        else:
            assert rho[0] == pytest.approx(1.0 - a * dh, rel=1e-14)
            exact = h[0] ** -a  # the power law's density at the new h
            assert abs(rho[0] / exact - 1) < 4 * dh**2 and abs(exact / (m[0] / h[0] ** 2) - 1) < 4 * dh**2


def test_h_prediction_from_div_v_saves_density_sweeps(monkeypatch):
    # the Sod tube's first 150 steps (n_left = 200): the sweeps start from
    # h + dt (h / d) div v; measured 2.0 sweeps a step against 2.3 from the
    # last h (disc2d-full, N = 1e5: 2.2 against 4.1)
    from toystar.validate import sod_config

    def mean_sweeps(predict):
        sim = Simulation(sod_config(200))
        if not predict:
            solve = sim._solve_h
            monkeypatch.setattr(sim, "_solve_h", lambda p, dt=0.0: solve(p, 0.0))
        counts = []
        for _ in range(150):
            sim.advance()
            counts.append(sim.last_sweeps)
        return np.mean(counts[5:])

    with_prediction, without = mean_sweeps(True), mean_sweeps(False)
    assert with_prediction < 0.95 * without


@pytest.mark.parametrize("dim", [2, 3])
def test_following_the_changed_h_gives_the_passes_over_every_h(dim, monkeypatch):
    # after a Newton sweep the traversal updates its large particles, and the
    # kept partners their stale and grown particles, from the particles
    # whose h changed (Traversal.with_h, _partners_kept) while they are few
    # (Traversal.FEW); from every h otherwise: the same run to the bit
    from toystar.sph.build import Traversal

    followed = []
    kept = Traversal._partners_kept

    def spy(self):
        if self._kept is not None and self._kept.h is not None:
            followed.append(self._kept.changed is not None and sum(map(len, self._kept.changed)) > 0)
        return kept(self)

    monkeypatch.setattr(Traversal, "_partners_kept", spy)

    def run(few):
        monkeypatch.setattr(Traversal, "FEW", few)
        followed.clear()
        cfg = _star(dim, {2: 1500, 3: 2500}[dim], steps=8, output_every=8, dt=0.002, viscosity="monaghan")
        sim = Simulation(cfg)
        sim.p.vel[:, :dim] += 0.3 * sim.p.pos[:, :dim]  # (expanding: h grows, some particles become large)
        for _ in range(8):
            sim.advance()
        o = np.argsort(sim.p.ids)
        return [a[o] for a in (sim.p.pos, sim.p.vel, sim.p.h, sim.p.acc, sim.p.rho)], list(followed)

    every, none_followed = run(0.0)
    changed, some_followed = run(1.0)
    assert not any(none_followed) and sum(some_followed) >= 5
    for a, b in zip(every, changed, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("dim", [2, 3])
def test_partners_kept_by_the_density_loop_give_the_forces_found_afresh(dim, monkeypatch):
    # the force loop takes the pair-once partners the first density sweep
    # kept as masks (toystar.sph.build.Traversal.keep_partners): a superset,
    # whose extra pairs add zeros, so the run is the same as one that finds
    # them afresh, to round-off (the same pairs in the same order, but the
    # two paths are compiled apart and may contract the kernel gradients'
    # products differently: 1e-16 in 2D; a missing pair would show at 1e-3);
    # with any growth of h counted (most cells find their own) the fallback
    # runs too. With the pair cache (1 / r and the kernel gradients of the
    # density loop, for the pairs whose h are unchanged since; the others
    # afresh) the same to round-off
    from toystar.sph.build import Traversal

    used, stale = [], []
    kept = Traversal._partners_kept
    keep_use_default = Traversal.KEEP_USE

    def spy(self):
        masks, moff, ok, poff, pc, fresh = kept(self)
        used.append((int(ok.sum()), int(ok.size - ok.sum())))
        if pc.shape[0]:
            stale.append(int(fresh.size - fresh.sum()))
        return masks, moff, ok, poff, pc, fresh

    def run(pair_cache=Traversal.CACHE_BYTES):
        cfg = _star(dim, 1500, steps=6, output_every=6, dt=0.002, viscosity="monaghan", pair_cache=pair_cache)
        sim = Simulation(cfg)
        for _ in range(6):
            sim.advance()
        o = np.argsort(sim.p.ids)
        return [a[o] for a in (sim.p.pos, sim.p.vel, sim.p.h, sim.p.acc)]

    monkeypatch.setattr(Traversal, "_partners_kept", spy)
    cached_runs = [run()]
    assert sum(cells_ok > 0 for cells_ok, _ in used) >= 5  # (not at the start: h there is a first guess)
    if dim == 2:  # (the cache, and pairs recomputed; none in 3D: traversal.PAIR_CACHE)
        assert len(stale) >= 5 and any(s > 0 for s in stale)
    else:
        assert not stale
    monkeypatch.setattr(Traversal, "KEEP_USE", 1.0)
    used.clear()
    cached_runs.append(run())
    assert any(off > 0 for _, off in used)
    stale.clear()
    kept_runs = []
    for keep_use in (keep_use_default, 1.0):
        monkeypatch.setattr(Traversal, "KEEP_USE", keep_use)
        kept_runs.append(run(pair_cache=0))  # (the run file's pair_cache = 0: none)
    assert not stale  # (no cache)
    monkeypatch.setattr(Traversal, "keep_partners", lambda self, store, cache_bytes=None: None)
    afresh = run()
    for kept_run, cached_run in zip(kept_runs, cached_runs, strict=True):
        for a, b, c in zip(kept_run, afresh, cached_run, strict=True):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max())
            np.testing.assert_allclose(c, b, rtol=0, atol=1e-12 * np.abs(b).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_curl_of_a_run_is_the_oracle_s_and_below_3d_has_only_a_z_component(dim):
    # below 3D the density loop never writes the curl's x and y (the work
    # array's zeros stand for them, standard.density_clear) and stores it
    # component by component: after several evaluations of a rotating star
    # x and y are still exactly 0, and the curl of the last evaluation is
    # the oracle's at its state (positions, h and the predicted velocities)
    # to the Newton step's O(dh / h) (a particle converged by a small last
    # step keeps the curl of its sum at the h before it: about 1e-3 here)
    cfg = _star(dim, {2: 600, 3: 1500}[dim], steps=4, output_every=4, dt=0.002, viscosity="monaghan")
    sim = Simulation(cfg)
    sim.p.vel[:, :dim] += 0.1 * sim.p.pos[:, :dim]  # (expanding and rotating)
    sim.p.vel[:, 0] -= 0.5 * sim.p.pos[:, 1]
    sim.p.vel[:, 1] += 0.5 * sim.p.pos[:, 0]
    for _ in range(4):
        sim.advance()
    p, curl = sim.p, sim._work["curl"]
    if dim < 3:
        assert curl.flags.f_contiguous and not np.any(curl[:, :2])
    rho = oracle.density(p.pos, p.mass, p.h, KERNELS["cubic"], dim, 2.0)
    _, expect = oracle.velocity_derivatives(p.pos, p.vpred, p.mass, p.h, rho, KERNELS["cubic"], dim, 2.0)
    omega = 1.0 + p.h / (dim * p.rho) * sim._work["drho_dh"]  # (the run's curl has the grad-h factor)
    np.testing.assert_allclose(curl * omega[:, None], expect, rtol=0, atol=0.01 * np.abs(expect).max())
    assert np.abs(expect[:, 2]).max() > 0.5
