"""initial_conditions = "FILE.h5": a toystar snapshot or a user's file replaces the bodies."""

import re
import subprocess
import sys

import h5py
import numpy as np
import pytest

from conftest import make_config
from toystar import eos
from toystar.config import ConfigError, loads_config
from toystar.io.initial import write_initial_conditions
from toystar.io.output import snapshot_paths
from toystar.io.snapshot import read_snapshot
from toystar.runner import restart_run, start_run
from toystar.simulation import Simulation

RUN = """
dim = 2
initial_conditions = "{path}"
smoothing_length = {h}
dt = 0.01
steps = 10
output_every = 5
{extra}
"""


def _run_text(path, h="0.1", extra=""):
    return RUN.format(path=path, h=h, extra=extra)


@pytest.fixture
def snapshot_run(tmp_path):
    cfg = make_config(steps=10, output_every=5, damping=0.5, body=[{"n_particles": 150, "velocity": [0.3, -0.1]}])
    start_run(cfg, tmp_path / "first", progress=False)
    return tmp_path, snapshot_paths(tmp_path / "first")[-1]


def test_a_toystar_snapshot_restarts_as_given_positions_unshifted(snapshot_run):
    tmp_path, snap_path = snapshot_run
    snap = read_snapshot(snap_path)
    cfg = loads_config(_run_text(snap_path, h='"file"'))
    sim = Simulation(cfg)
    order = np.argsort(sim.p.ids)
    ref = np.argsort(snap.ids)
    np.testing.assert_array_equal(sim.p.pos[order], snap.pos[ref])  # CodeCoordinates, bit-exact
    np.testing.assert_array_equal(sim.p.vel[order], snap.vel[ref])
    np.testing.assert_array_equal(sim.p.h[order], snap.h[ref])
    np.testing.assert_array_equal(sim.p.body[order], snap.body[ref])
    # without CodeCoordinates the shifted Coordinates are shifted back
    plain = tmp_path / "plain.h5"
    with h5py.File(snap_path) as f, h5py.File(plain, "w") as g:
        f.copy("PartType0", g)
        f.copy("Toystar", g)
        f.copy("Header", g)
        del g["PartType0/CodeCoordinates"]
    sim2 = Simulation(loads_config(_run_text(plain, h='"file"')))
    np.testing.assert_allclose(sim2.p.pos[np.argsort(sim2.p.ids)], snap.pos[ref], rtol=0, atol=1e-15)


def test_a_users_file_gives_ids_bodies_h_and_u_and_equilibrium_gravity(tmp_path):
    rng = np.random.default_rng(5)
    n = 200
    pos = rng.uniform(-0.5, 0.5, (n, 2))
    vel = rng.normal(0, 0.1, (n, 2))
    mass = rng.uniform(0.5, 1.5, n) / n
    u = rng.uniform(0.5, 1.0, n)
    h = rng.uniform(0.08, 0.12, n)
    ids = rng.permutation(np.arange(1000, 1000 + n))
    body = (pos[:, 0] > 0).astype(np.int32)
    write_initial_conditions(tmp_path / "ic.h5", pos, vel, mass, u=u, h=h, ids=ids, body=body, dim=2)
    (tmp_path / "run.toml").write_text(_run_text("ic.h5", h='"file"', extra='eos = "adiabatic"'))
    from toystar.config import load_config

    cfg = load_config(tmp_path / "run.toml")  # a relative path is relative to the run file
    assert cfg.initial_conditions == str((tmp_path / "ic.h5").resolve())
    # eq. (22) with the file's total mass and the farthest particle from the centre of mass
    from toystar.exact.polytrope import equilibrium_gravity

    com = (mass[:, None] * pos).sum(0) / mass.sum()
    radius = np.sqrt(((pos - com) ** 2).sum(1).max())
    assert cfg.gravity == pytest.approx(equilibrium_gravity(mass.sum(), radius, cfg.k, cfg.n, 2), rel=1e-12)
    sim = Simulation(cfg)
    order = np.argsort(sim.p.ids)
    src = np.argsort(ids)
    np.testing.assert_array_equal(sim.p.ids[order], ids[src])
    np.testing.assert_array_equal(sim.p.pos[order, :2], pos[src])
    np.testing.assert_array_equal(sim.p.h[order], h[src])
    np.testing.assert_array_equal(sim.p.u[order], u[src])
    np.testing.assert_array_equal(sim.p.body[order], body[src])


def test_a_file_without_u_starts_isentropic(tmp_path):
    rng = np.random.default_rng(2)
    n = 150
    write_initial_conditions(tmp_path / "ic.h5", rng.uniform(-0.5, 0.5, (n, 2)), np.zeros((n, 2)), np.full(n, 1.0 / n))
    cfg = loads_config(_run_text(tmp_path / "ic.h5", extra='eos = "adiabatic"\ngamma = 1.4'))
    sim = Simulation(cfg)
    np.testing.assert_allclose(sim.p.u, eos.isentropic_internal_energy(sim.p.rho, cfg.k, 1.4), rtol=1e-12)


def test_a_run_from_a_file_restarts_bit_identically_without_the_file(snapshot_run):
    tmp_path, snap_path = snapshot_run
    ic = tmp_path / "ic.h5"
    ic.write_bytes(snap_path.read_bytes())
    cfg = loads_config(_run_text(ic, h='"adaptive"', extra='eos = "adiabatic"\nviscosity = "monaghan"'))
    start_run(cfg, tmp_path / "whole", progress=False)
    sim = Simulation(cfg)
    from toystar.io.output import RunWriter

    sim.run(on_output=RunWriter(tmp_path / "parts", cfg), should_stop=lambda: sim.step_number == 3)
    ic.unlink()
    _, result = restart_run(tmp_path / "parts", progress=False)
    assert result["completed"]
    a = read_snapshot(snapshot_paths(tmp_path / "whole")[-1])
    b = read_snapshot(snapshot_paths(tmp_path / "parts")[-1])
    for name in ("pos", "vel", "h", "rho", "acc", "ids"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _write_bad(path, change):
    n = 20
    data = {"Coordinates": np.zeros((n, 3)), "Velocities": np.zeros((n, 3)), "Masses": np.full(n, 0.05)}
    data["Coordinates"][:, :2] = np.random.default_rng(0).uniform(-1, 1, (n, 2))
    header = {}
    change(data, header)
    with h5py.File(path, "w") as f:
        if header:
            f.create_group("Header").attrs.update(header)
        pt = f.create_group("PartType0")
        for name, arr in data.items():
            pt[name] = arr


BAD = [
    (lambda d, h: d.pop("Masses"), "lacks Masses (required)"),
    (lambda d, h: d.update(Velocities=np.zeros((20, 2))), "Velocities has shape (20, 2), expected (20, 3)"),
    (lambda d, h: d.update(Masses=-d["Masses"]), "Masses holds -0.05; every value must be finite and > 0"),
    (lambda d, h: d["Coordinates"].__setitem__((3, 2), 0.5), "non-zero components beyond dim = 2"),
    (lambda d, h: d["Velocities"].__setitem__((1, 0), np.nan), "Velocities holds non-finite values"),
    (lambda d, h: d.update(ParticleIDs=np.ones(20, dtype=np.int64)), "ParticleIDs are not unique"),
    (lambda d, h: d.update(InternalEnergies=-np.ones(20)), "InternalEnergies holds -1; every value must be"),
    (lambda d, h: h.update(Dimension=np.array([3])), "Dimension is 3, the run has dim = 2"),
    (lambda d, h: d["Coordinates"].__setitem__(7, d["Coordinates"][4]), "Coordinates rows 4 and 7 are the same point"),
    (
        lambda d, h: d.update(Coordinates=np.zeros((20, 3))),
        "Coordinates rows 0 and 1 are the same point [0.0, 0.0, 0.0]",
    ),
    (lambda d, h: d.update(Masses=np.array([b"a"] * 20)), "Masses must hold numbers (got |S1)"),
]


@pytest.mark.parametrize("change,message", BAD)
def test_bad_files_are_refused_naming_the_key_and_the_problem(tmp_path, change, message):
    path = tmp_path / "bad.h5"
    _write_bad(path, change)
    with pytest.raises(ConfigError) as err:
        loads_config(_run_text(path))
    assert "'initial_conditions'" in str(err.value) and message in str(err.value)


def test_missing_file_both_sources_and_file_h_are_refused_by_the_cli(tmp_path):
    run = tmp_path / "run.toml"
    cases = [
        (_run_text("nowhere.h5"), "no such file"),
        (_run_text("nowhere.h5") + "[[body]]\nn_particles = 10\n", "replaces the [[body]] tables"),
        ('dim = 2\nsmoothing_length = "file"\n[[body]]\nn_particles = 10\n', "takes h from initial_conditions"),
        ("dim = 2\n", "is required: one [[body]] table per star"),
    ]
    line = np.zeros((4, 2)) + np.arange(4)[:, None]
    write_initial_conditions(tmp_path / "noh.h5", line, np.zeros((4, 2)), np.ones(4))
    cases.append((_run_text("noh.h5", h='"file"'), "needs ScaleLengths or SmoothingLengths"))
    for text, message in cases:
        run.write_text(text)
        r = subprocess.run(
            [sys.executable, "-m", "toystar.cli", "run", str(run), "--out", str(tmp_path / "out")],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 2 and message in r.stderr and "Traceback" not in r.stderr, (text, r.stderr)
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "arrays,message",
    [
        # 6 numbers for 2 masses: reshaped to (2, 3) before, two wrong points
        ({"pos": np.zeros((3, 2)), "mass": np.ones(2)}, "pos has shape (3, 2): must be (2, d), d = 1, 2 or 3"),
        ({"vel": np.zeros((4, 4))}, "vel has shape (4, 4): must be (4, d)"),
        ({"mass": np.ones((4, 1))}, "mass has shape (4, 1): must be (N,), N >= 1"),
        ({"mass": np.ones(0), "pos": np.zeros((0, 2)), "vel": np.zeros((0, 2))}, "mass has shape (0,)"),
        ({"ids": np.arange(3)}, "ids has shape (3,): must be (4,), as mass"),
        ({"dim": 4}, "dim = 4: must be 1, 2 or 3"),
    ],
)
def test_write_initial_conditions_refuses_arrays_that_do_not_fit_and_keeps_the_old_file(tmp_path, arrays, message):
    path = tmp_path / "ic.h5"
    good = {"pos": np.arange(8.0).reshape(4, 2), "vel": np.zeros((4, 2)), "mass": np.ones(4)}
    write_initial_conditions(path, **good)
    before = path.read_bytes()
    with pytest.raises(ValueError, match=re.escape(message)):
        write_initial_conditions(path, **{**good, **arrays})
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["ic.h5"]


def test_write_initial_conditions_takes_a_line_as_n_values(tmp_path):
    x = np.linspace(-1.0, 1.0, 5)
    write_initial_conditions(tmp_path / "line.h5", x, np.zeros(5), np.ones(5), dim=1)
    with h5py.File(tmp_path / "line.h5") as f:
        np.testing.assert_array_equal(f["PartType0/Coordinates"][:], np.stack([x, 0 * x, 0 * x], axis=1))
        assert f["Header"].attrs["Dimension"][0] == 1


def test_write_initial_conditions_failing_half_way_keeps_the_old_file(tmp_path):
    # ids of Python objects pass the shape check; h5py refuses them once the
    # new file is open, and the old file must come through whole
    path = tmp_path / "ic.h5"
    good = {"pos": np.arange(8.0).reshape(4, 2), "vel": np.zeros((4, 2)), "mass": np.ones(4)}
    write_initial_conditions(path, **good)
    before = path.read_bytes()
    with pytest.raises(TypeError, match="Object dtype"):
        write_initial_conditions(path, **good, ids=np.array([object()] * 4))
    assert path.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["ic.h5"]
