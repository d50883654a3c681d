"""Snapshot layout (FORMAT.md), round trips, and refusal of foreign files."""

import re

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import make_config
from toystar.io.output import RunWriter, snapshot_paths
from toystar.io.snapshot import UNIT_NAMES, SnapshotError, particles_from_snapshot, read_snapshot, write_snapshot
from toystar.particles import Particles
from toystar.simulation import Simulation


@pytest.fixture
def run_folder(tmp_path):
    cfg = make_config(
        steps=10, output_every=5, body=[{"n_particles": 40}, {"n_particles": 20, "radius": 0.3, "center": [2.0, 0.0]}]
    )
    sim = Simulation(cfg)
    sim.run(on_output=RunWriter(tmp_path, cfg))
    return tmp_path, sim


def test_layout_follows_format_md(run_folder):
    folder, sim = run_folder
    path = snapshot_paths(folder)[-1]
    with h5py.File(path, "r") as f:
        hd = f["Header"].attrs
        assert hd["BoxSize"].shape == (3,) and hd["BoxSize"][2] == 1.0
        assert int(hd["Dimension"][0]) == 2
        assert hd["NumPart_ThisFile"][0] == 60 and hd["NumPart_Total"][0] == 60
        assert list(hd["MassTable"]) == [0.0] * 6
        assert hd["Code"] == b"SWIFT" and isinstance(hd["Code"], np.bytes_)
        assert sorted(f["Units"].attrs) == sorted(UNIT_NAMES)
        assert sorted(f["InternalCodeUnits"].attrs) == sorted(UNIT_NAMES)
        for g in ("Cosmology", "Policy", "Parameters", "HydroScheme", "SubgridScheme", "Code"):
            assert g in f
        pt = f["PartType0"]
        assert pt["Coordinates"].shape == (60, 3) and pt["Velocities"].shape == (60, 3)
        assert pt["ParticleIDs"].dtype == np.int64 and pt["ParticleIDs"][...].min() > 0
        np.testing.assert_array_equal(pt["Densities"][...], pt["Density"][...])
        assert not isinstance(pt.get("Density", getlink=True), h5py.SoftLink)
        np.testing.assert_array_equal(pt["InternalEnergies"][...], pt["InternalEnergy"][...])
        box = hd["BoxSize"]
        c = pt["Coordinates"][...]
        assert (c >= 0).all() and (c[:, :2] < box[:2]).all() and (c[:, 2] == 0).all()
        for name, d in pt.items():
            for attr in (
                "U_M exponent",
                "U_L exponent",
                "U_t exponent",
                "U_I exponent",
                "U_T exponent",
                "a-scale exponent",
                "h-scale exponent",
                "Value stored as physical",
                "Property can be converted to comoving",
                "Description",
            ):
                assert attr in d.attrs, (name, attr)
        # SWIFT's h = support / gamma_K; GADGET's = the support radius (2h for the cubic)
        np.testing.assert_allclose(pt["SmoothingLength"][...], 2.0 * pt["ScaleLengths"][...])
        np.testing.assert_allclose(pt["SmoothingLengths"][...], 2.0 * pt["ScaleLengths"][...] / 1.778002)
        assert b"n_particles = 40" in bytes(f["Toystar"].attrs["RunConfig"])


def test_round_trip_is_bit_exact(run_folder):
    folder, sim = run_folder
    snap = read_snapshot(snapshot_paths(folder)[-1])
    p = sim.p
    for a, b in (
        (snap.pos, p.pos),
        (snap.vel, p.vel),
        (snap.mass, p.mass),
        (snap.rho, p.rho),
        (snap.ids, p.ids),
        (snap.body, p.body),
        (snap.acc, p.acc),
        (snap.h, p.h),
    ):
        np.testing.assert_array_equal(a, b)
    assert snap.step == 10 and snap.time == pytest.approx(0.4)
    # shifted coordinates + shift give the positions back to round-off
    with h5py.File(snap.path) as f:
        np.testing.assert_allclose(f["PartType0/Coordinates"][...] + f["Toystar"].attrs["Shift"], p.pos, atol=1e-14)


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 50), dim=st.integers(1, 3), seed=st.integers(0, 2**31), time=st.floats(0, 1e6))
def test_round_trip_property(tmp_path_factory, n, dim, seed, time):
    rng = np.random.default_rng(seed)
    pos = np.zeros((n, 3))
    pos[:, :dim] = rng.normal(0, 10, (n, dim))
    vel = np.zeros((n, 3))
    vel[:, :dim] = rng.normal(0, 1, (n, dim))
    p = Particles.create(pos, vel, rng.uniform(0.1, 1, n), rng.uniform(0.1, 1, n), rng.integers(0, 3, n))
    p.rho = rng.uniform(0.5, 2, n)
    p.pressure = 0.1 * p.rho**2
    p.acc = rng.normal(0, 1, (n, 3))
    path = tmp_path_factory.mktemp("rt") / "s.h5"
    write_snapshot(path, p, time, 7, dim, "dim = 2\n", "cubic", 2.0, 1.778002, 2.0)
    q = particles_from_snapshot(read_snapshot(path))
    for name in ("pos", "vel", "mass", "h", "rho", "pressure", "ids", "body", "acc"):
        np.testing.assert_array_equal(getattr(q, name), getattr(p, name))


def test_no_temporary_files_left(run_folder):
    folder, _ = run_folder
    assert not list(folder.rglob("*.tmp"))


def test_foreign_files_are_refused(tmp_path, run_folder):
    folder, _ = run_folder
    good = snapshot_paths(folder)[-1]
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(good.read_bytes()[:2000])
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as f:
        f.create_group("Header")
    missing = tmp_path / "missing.h5"
    missing.write_bytes(good.read_bytes())
    with h5py.File(missing, "a") as f:
        del f["PartType0/Densities"]
    wrong = tmp_path / "wrong.h5"
    wrong.write_bytes(good.read_bytes())
    with h5py.File(wrong, "a") as f:
        del f["PartType0/Velocities"]
        f["PartType0/Velocities"] = np.zeros((3, 2))
    run = tmp_path / "run"
    (run / "snapshots").mkdir(parents=True)
    for k in (0, 1):
        (run / "snapshots" / f"snap_{k:04d}.h5").write_bytes(good.read_bytes())
    cases = {
        tmp_path / "absent.h5": "no such file",
        run: f"run: a folder, not a snapshot file; its last snapshot is {run / 'snapshots' / 'snap_0001.h5'}",
        run / "snapshots": "snapshots: a folder, not a snapshot file",
        text: "not a readable HDF5 file",
        truncated: "not a readable HDF5 file",
        empty: "no /PartType0 group",
        missing: "lacks Densities",
        wrong: "Velocities has shape (3, 2)",
    }
    for path, message in cases.items():
        with pytest.raises(SnapshotError, match=re.escape(message)):
            read_snapshot(path)
