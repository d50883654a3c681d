"""Whole runs: conservation, equilibrium against eq. (20), the report's runs 1 and 2."""

import math
import re

import numpy as np
import pytest

from conftest import make_config
from toystar.analysis import l1_density_error, mean_radius
from toystar.config import load_config, parse_config
from toystar.exact.polytrope import breathing_omega, breathing_radius
from toystar.simulation import Simulation
from toystar.studies import study_files
from toystar.validate import breathing_mode, energy_drift, equilibrium_l1, order


def _momenta(sim):
    d = sim.diagnostics()
    return np.array([d["px"], d["py"], d["pz"]]), np.array([d["Lx"], d["Ly"], d["Lz"]])


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel,neighbours", [("cubic", "cells"), ("gaussian", "cells"), ("gaussian", "all_pairs")])
def test_momentum_and_angular_momentum_conserved_without_external_force(dim, kernel, neighbours):
    # two bodies in relative (and rotating) motion, no gravity, no damping.
    # Pair forces are antisymmetric and central and leapfrog's kick and drift
    # each keep sum m v and sum m r x v exactly, so only round-off remains.
    v = [0.3, -0.2, 0.1][:dim]
    cfg = make_config(
        dim=dim,
        kernel=kernel,
        neighbours=neighbours,
        damping=0.0,
        gravity=0.0,
        smoothing_length=0.15,
        dt=0.01,
        steps=60,
        body=[
            {"n_particles": 80, "radius": 0.5, "center": [-0.6, 0.0, 0.0][:dim], "velocity": v},
            {"n_particles": 50, "radius": 0.4, "center": [0.5, 0.1, 0.0][:dim], "velocity": [-x for x in v]},
        ],
    )
    sim = Simulation(cfg)
    p0, L0 = _momenta(sim)
    scale_p = float(np.sum(sim.p.mass * np.linalg.norm(sim.p.vel, axis=1)))
    scale_L = float(np.sum(sim.p.mass * np.linalg.norm(np.cross(sim.p.pos, sim.p.vel), axis=1)))
    sim.run()
    p1, L1 = _momenta(sim)
    assert np.abs(p1 - p0).max() < 1e-13 * scale_p
    assert np.abs(L1 - L0).max() < 1e-13 * max(scale_L, 1e-3)
    assert np.abs(sim.p.vel).max() > 0.05  # the bodies did move and interact


def test_angular_momentum_conserved_with_central_gravity():
    # -g r is a central force: torque-free, so L stays at round-off with gravity too
    cfg = make_config(damping=0.0, steps=50, body=[{"n_particles": 120, "velocity": [0.0, 0.0]}])
    sim = Simulation(cfg)
    sim.p.vel[:, 0] = -sim.p.pos[:, 1]  # solid-body rotation
    sim.p.vel[:, 1] = sim.p.pos[:, 0]
    sim.accelerate(sim.p)
    _, L0 = _momenta(sim)
    sim.run()
    _, L1 = _momenta(sim)
    assert abs(L1[2] - L0[2]) < 1e-13 * abs(L0[2])


# Tolerance for runs 4 and 5 (N = 100): 0.025. Measured 0.0133 (Gaussian) and
# 0.0127 (cubic). With N = 100 the edge layer (about one spacing, 0.13 of R)
# holds a third of the particles, where SPH density is under-estimated by
# smoothing across the surface; seeds change the value by about 20%. The
# report's misprinted eq. (20) (4k(n+1)) would give an error of about 0.5, and
# a kernel normalised wrongly by 10% an error near 0.1: both fail.
L1_TOLERANCE_N100 = 0.025


@pytest.mark.parametrize("run", ["run4", "run5"])
def test_report_runs_4_and_5_match_the_exact_profile(run):
    cfg = load_config([f for f in study_files() if f.name == f"{run}.toml"][0])
    sim = Simulation(cfg)
    sim.run()
    p = sim.p
    err = l1_density_error(p.pos, p.mass, p.rho, sim.gravity, cfg.body[0].radius, cfg.k, cfg.n)
    assert err < L1_TOLERANCE_N100


@pytest.mark.parametrize("kernel", ["cubic", "gaussian"])
def test_equilibrium_error_decreases_with_n(kernel):
    # measured: cubic 0.0180, 0.0060, 0.0049; Gaussian 0.0273, 0.0080, 0.0038 (h = 1.3 spacings)
    errs = [equilibrium_l1(kernel, n) for n in (100, 400, 1600)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.5 * errs[0]
    assert errs[2] < 0.006


@pytest.mark.parametrize("kernel", ["quintic", "wendland_c2", "wendland_c4", "wendland_c6"])
def test_newer_kernels_relax_to_the_exact_profile(kernel):
    # N = 400, h = 1.3 spacings: measured quintic 0.0080, Wendland C2 0.0044,
    # C4 0.0072, C6 0.0122 (C4 and C6 are wider-bodied: at the same h they
    # smooth more of the surface). A normalisation 10% off gives about 0.1,
    # support 2h read as H gives O(1): 0.015 separates them.
    assert equilibrium_l1(kernel, 400) < 0.015


def test_3d_star_relaxes_to_the_exact_profile():
    # eq. (22) generalised to 3D (docs/equations.md); measured 0.0145 at N = 2000
    assert equilibrium_l1("cubic", 2000, dim=3) < 0.025


def _run(name):
    cfg = load_config([f for f in study_files() if f.name == f"{name}.toml"][0])
    sim = Simulation(cfg)
    r0 = mean_radius(sim.p.pos, sim.p.mass)
    k0 = sim.diagnostics()["kinetic"]
    ke = []
    sim.run(on_output=lambda s: ke.append(s.diagnostics()["kinetic"]))
    return sim, r0, k0, ke


def test_run1_disperses():
    sim, r0, _, _ = _run("run1")
    assert mean_radius(sim.p.pos, sim.p.mass) > 2.0 * r0


def test_run2_comes_to_rest():
    # measured: the kinetic energy peaks at 0.050 and ends at 1.8e-4 (the
    # Gaussian never lets go entirely: the gas keeps expanding slowly)
    sim, _, _, ke = _run("run2")
    assert ke[-1] < 1e-2 * max(ke)


def test_run3_keeps_oscillating_without_damping():
    # gravity without damping: total energy is conserved (leapfrog, no dissipation)
    sim, _, _, ke = _run("run3")
    assert ke[-1] > 1e-2 * max(ke)


@pytest.mark.parametrize("path", study_files(), ids=lambda p: p.name)
def test_every_shipped_run_file_parses_and_runs(path):
    cfg = load_config(path).model_copy(update={"steps": 3, "output_every": 1})
    sim = Simulation(cfg)
    sim.run()
    assert sim.step_number == 3 and np.isfinite(sim.p.pos).all()
    assert sim.p.n == cfg.n_particles


def test_energy_is_conserved_without_damping():
    # leapfrog is symplectic: the energy error stays bounded and O(dt^2)
    drifts = [energy_drift(dt) for dt in (0.02, 0.01)]
    assert drifts[0] < 1e-2
    assert 1.3 < order((0.02, 0.01), drifts) < 2.6  # second order: halving dt divides the error by ~4


def test_same_seed_same_state_different_seed_different_state():
    a = Simulation(make_config())
    b = Simulation(make_config())
    c = Simulation(make_config(seed=7))
    for s in (a, b, c):
        s.run()
    np.testing.assert_array_equal(a.p.pos, b.p.pos)
    assert not np.array_equal(a.p.pos, c.p.pos)


def test_report_h_is_eq_16():
    cfg = make_config(body=[{"n_particles": 800}], dt=0.04)
    assert cfg.resolved_h() == pytest.approx(0.04 / math.sqrt(0.8), rel=1e-15)


@pytest.mark.parametrize(
    "kernel,tolerance",
    # measured at N = 400: Gaussian -0.8%, cubic +1.8% (the cubic runs +1.7%
    # fast at every N and h tried: a property of the kernel, see validate.py)
    [("gaussian", 0.015), ("cubic", 0.03)],
)
def test_breathing_mode_frequency(kernel, tolerance):
    # exact: omega^2 = g (2 + d/n) for homologous oscillation (docs/equations.md)
    w, w0 = breathing_mode(400, 2, 1.0, kernel=kernel)
    assert abs(w / w0 - 1) < tolerance


@pytest.mark.parametrize("dim,n", [(1, 1.0), (2, 1.0), (3, 1.5)])
def test_breathing_ode_linearises_to_omega(dim, n):
    # the nonlinear ODE of the exact breathing motion, at small amplitude,
    # oscillates at breathing_omega: e(t) = (v0 / (omega R0)) sin(omega t)
    g, R0, v0 = 1.7, 0.75, 1e-5
    w = breathing_omega(g, n, dim)
    t = np.linspace(0, 3 * 2 * np.pi / w, 200)
    e = breathing_radius(t, g, n, dim, R0, v0) - 1
    np.testing.assert_allclose(e, v0 / (w * R0) * np.sin(w * t), atol=1e-3 * v0 / (w * R0))


@pytest.mark.parametrize(
    "over,term",
    [
        ({"damping": 1e9, "dt": 0.02}, "damping (2 / eps)"),
        ({"gravity": 1e6, "dt": 0.02}, "gravity (2 / sqrt(g))"),
        # flung 1e297 out in one step: the cell grid's counts must not overflow before the check
        ({"gravity": 1e300, "dt": 0.04}, "gravity (2 / sqrt(g))"),
    ],
)
def test_a_blow_up_names_the_term_whose_stability_limit_dt_exceeds(over, term):
    # explicit damping amplifies once eps dt > 2, the linear gravity once
    # sqrt(g) dt > 2: the message names the term and its limit
    from toystar.simulation import NumericalError

    sim = Simulation(make_config(steps=20, **over))
    with pytest.raises(NumericalError, match=re.escape(term)):
        sim.run()


@pytest.mark.parametrize("v0", [1e5, 1e300])
def test_a_body_flung_out_by_its_own_velocity_is_not_blamed_on_dt(v0):
    # dt = 0.04 is within every stability limit of the starting state (the
    # limits of the last good state, not of the blown-up one): the message
    # says so, and names the escapees' speed, v0 damped by exp(-eps t)
    # (1e300: past the runaway radius in one step, |v|^2 past the largest double)
    from toystar.simulation import NumericalError

    sim = Simulation(make_config(steps=50, body=[{"n_particles": 60, "velocity": [v0, 0.0]}]))
    with pytest.raises(NumericalError, match=r"likely cause: unknown \(dt is within the stability limits") as info:
        sim.run()
    speed = float(re.search(r"moves at \|v\| = ([0-9.e+]+)", str(info.value)).group(1))
    assert speed == pytest.approx(v0 * math.exp(-sim.cfg.damping * sim.time), rel=0.02)
    assert "check the bodies' velocity" in str(info.value)


def test_a_run_too_large_for_the_memory_is_refused_before_anything_is_allocated(tmp_path):
    from toystar.config import ConfigError
    from toystar.simulation import MIN_BYTES_PER_PARTICLE, check_memory

    cfg = make_config(body=[{"n_particles": 60}, {"n_particles": 1000, "center": [5.0, 0.0]}])
    check_memory(cfg, memory=1060 * MIN_BYTES_PER_PARTICLE)  # (fits exactly)
    with pytest.raises(ConfigError, match=r"key 'body\[1\].n_particles' = 1000: 1.06e\+03 particles in all need"):
        check_memory(cfg, memory=1059 * MIN_BYTES_PER_PARTICLE)
    # 1e12 particles: 140 TB on any machine; once a MemoryError traceback, and the folder made
    import subprocess
    import sys

    (tmp_path / "huge.toml").write_text("dim = 2\nsteps = 2\noutput_every = 1\n[[body]]\nn_particles = 1000000000000\n")
    r = subprocess.run(
        [sys.executable, "-m", "toystar.cli", "run", str(tmp_path / "huge.toml"), "--out", str(tmp_path / "out")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 2 and "1e+12 particles in all need at least" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_sound_limit_is_the_kernels():
    # the Wendland kernels go unstable sooner in units of their h (0.8, 0.7,
    # 0.6 h / c for C2, C4, C6; 1.0 for the others): dt = 0.8 h / c is past
    # C6's limit and within the cubic's
    for kernel, limit, past in (("cubic", 1.0, False), ("wendland_c6", 0.6, True)):
        sim = Simulation(make_config(kernel=kernel, smoothing_length=0.1))
        name = f"sound ({limit:g} h / c)"
        h_over_c = sim.stability_limits()[name] / limit
        sim.cfg = sim.cfg.model_copy(update={"dt": 0.8 * h_over_c})
        assert sim.unstable_step() == (f"{name} = {limit * h_over_c:.3g}" if past else "")


def test_a_file_of_particles_flung_out_names_the_files_velocities(tmp_path):
    from toystar.io.initial import write_initial_conditions
    from toystar.simulation import NumericalError

    rng = np.random.default_rng(3)
    pos = rng.uniform(-0.5, 0.5, (60, 2))
    write_initial_conditions(tmp_path / "ic.h5", pos, np.full((60, 2), 1e200), np.full(60, 1.0 / 60), dim=2)
    data = {"dim": 2, "dt": 0.04, "steps": 5, "output_every": 5, "smoothing_length": 0.2}
    cfg = parse_config({**data, "initial_conditions": str(tmp_path / "ic.h5")})
    with pytest.raises(NumericalError, match="check the initial_conditions file's Velocities"):
        Simulation(cfg).run()


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_the_bounds_and_the_drift_are_one_compiled_signature(dim, monkeypatch):
    # position_bounds is the drift's pass without the drift: with a run's
    # arrays both calls type alike, so a cold run compiles _drift once
    # (a (0, 3) stand-in for the velocities, typed C-contiguous, made two)
    from numba import typeof

    from toystar import integrators
    from toystar.particles import Particles

    rng = np.random.default_rng(dim)
    pos = rng.normal(size=(50, 3)) * (np.arange(3) < dim)
    p = Particles.create(pos, np.zeros((50, 3)), np.ones(50), np.full(50, 0.3), np.zeros(50))
    drift, types = integrators._drift, []

    def recording(*args):
        types.append(tuple(typeof(a) for a in args))
        return drift(*args)

    monkeypatch.setattr(integrators, "_drift", recording)
    bounds = integrators.position_bounds(p.pos, dim)
    moved = integrators.kick_drift(p.pos, p.vel, p.acc, 0.5, 0.0, dim)
    assert len(types) == 2 and types[0] == types[1]
    assert bounds == moved  # (dt = 0: the same positions, the same bounds)


def test_fused_closing_kick_equals_the_separate_passes(rng):
    # add_external_kick = eq. (17)'s external terms, then v += half a, then
    # the state scan: bit for bit against numpy, with a non-finite particle
    # and one far out; add_external leaves v alone
    from toystar.forces import add_external, add_external_kick
    from toystar.particles import component_array

    n = 1001
    pos, vel = component_array(n, rng.normal(size=(n, 3))), rng.normal(size=(n, 3))
    acc = component_array(n, rng.normal(size=(n, 3)))
    pos[7, 1] = 1e3
    acc[11, 2] = np.nan
    a1 = acc - (0.3 * vel + 0.7 * pos)
    v1 = vel + 0.05 * a1
    a0, v0 = acc.copy(), vel.copy()
    add_external(a0, pos, v0, 0.3, 0.7)
    np.testing.assert_array_equal(a0, a1)
    np.testing.assert_array_equal(v0, vel)
    bad, r2max = add_external_kick(acc, pos, vel, 0.3, 0.7, 0.05, 3)
    np.testing.assert_array_equal(acc, a1)
    np.testing.assert_array_equal(vel, v1)
    finite = np.isfinite(np.einsum("ij,ij->i", a1, a1))
    assert bad == int(np.sum(~finite)) == 1
    assert r2max == float(np.max(np.einsum("ij,ij->i", pos, pos)[finite])) == float(np.sum(pos[7] ** 2))


@pytest.mark.parametrize("dim", [1, 2])
@pytest.mark.parametrize("scheme", ["report", "standard"])
def test_passes_over_the_active_components_equal_the_full_passes(dim, scheme):
    # the drift, the closing kick, the prediction of v and the reorder touch
    # components 0 .. dim - 1 only (Particles.dim; the vectors are stored
    # component by component); the others are zero, so a run whose passes go over
    # all three (p.dim = 3) computes the same bits, and they stay zero. And the
    # reorder leaves equal masses and a fixed h in place (Particles.uniform):
    # the same bits as permuting them
    from toystar.config import parse_config

    data = {"dim": dim, "kernel": "cubic", "dt": 0.01, "steps": 12}
    if scheme == "standard":
        data = {"dim": dim, "kernel": "cubic", "dt": "courant", "t_end": 0.05, "output_interval": 0.05}
        data.update(viscosity="monaghan", smoothing_length="adaptive", eos="adiabatic")
    data["body"] = [{"n_particles": 90, "center": [0.0] * dim, "velocity": [0.2] * dim}]
    cfg = parse_config(data)
    lean, full = Simulation(cfg), Simulation(cfg)
    full.p.dim = 3
    full.p.uniform = ()
    lean.run()
    full.run()
    assert lean.p.dim == dim and (lean.scheme_name == "standard") == (scheme == "standard")
    assert lean.p.uniform == (("mass", "h") if scheme == "report" else ("mass",))
    vectors = ("pos", "vel", "acc") + (("vpred",) if scheme == "standard" else ())
    for name in vectors + ("rho", "pressure", "mass", "h", "ids", "body"):
        np.testing.assert_array_equal(getattr(lean.p, name), getattr(full.p, name), err_msg=name)
    for name in vectors:  # (stored component by component: the passes skip whole arrays)
        assert not getattr(lean.p, name)[:, dim:].any() and getattr(lean.p, name).flags.f_contiguous, name
    assert lean.step_number > 3 and np.abs(lean.p.vel[:, :dim]).max() > 0.1  # (it moved)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_drift_finds_the_bounds_the_sort_would(dim, rng):
    # kick_drift returns the new positions' bounds (handed to the sort, which
    # then skips its own pass): exactly those the sort finds without them
    from toystar.integrators import kick_drift, position_bounds
    from toystar.particles import component_array

    n = 5003
    mask = np.arange(3) < dim
    pos = component_array(n, rng.normal(size=(n, 3)) * mask)
    vel, acc = rng.normal(size=(n, 3)) * mask, component_array(n, rng.normal(size=(n, 3)) * mask)
    want = pos + 0.1 * (vel + 0.05 * acc)
    got = kick_drift(pos, vel, acc, 0.05, 0.1, dim)
    np.testing.assert_allclose(pos, want, rtol=1e-14, atol=1e-15)
    assert got == position_bounds(pos, dim)
    lo, hi = pos.min(0), pos.max(0)
    assert got == tuple(lo) + tuple(hi)


def test_automatic_threads_give_each_thread_its_share_of_particles():
    # threads = 0: all cores, but at least PARTICLES_PER_THREAD particles a
    # thread (a small run on one); an explicit count is kept at any size
    import numba

    from toystar import _numba

    top, per = numba.config.NUMBA_NUM_THREADS, _numba.PARTICLES_PER_THREAD
    before = numba.get_num_threads()
    try:
        assert _numba.set_threads(0, particles=2 * per - 1) == 1
        assert _numba.set_threads(0, particles=10 * top * per) == top
        assert _numba.set_threads(0, particles=2 * per) == min(2, top)
        assert _numba.set_threads(0) == top
        assert _numba.set_threads(top, particles=10) == top
        sim = Simulation(make_config(threads=0))
        assert sim.p.n < per and sim.threads == 1 == numba.get_num_threads()
    finally:
        numba.set_num_threads(before)


def test_each_simulation_steps_on_its_own_threads():
    # numba's thread count is one setting for the calling Python thread: a
    # second Simulation (made after the first) must not leave the first one
    # stepping on the second's threads, nor must another Python thread
    import threading

    import numba

    top = numba.config.NUMBA_NUM_THREADS
    if top < 2:
        pytest.skip("needs numba with two threads or more")
    before = numba.get_num_threads()
    try:
        one = Simulation(make_config(threads=1))
        two = Simulation(make_config(threads=2))
        assert (one.threads, two.threads) == (1, 2) and numba.get_num_threads() == 2
        one.step()
        assert numba.get_num_threads() == 1
        two.step()
        assert numba.get_num_threads() == 2
        seen = []

        def other():  # a new Python thread starts with numba's default count
            one.step()
            seen.append(numba.get_num_threads())

        worker = threading.Thread(target=other)
        worker.start()
        worker.join()
        assert seen == [1]
    finally:
        numba.set_num_threads(before)
