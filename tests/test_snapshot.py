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


def _contents(path):
    """Every object of an HDF5 file: attributes, data, type, shape, layout."""
    out = {}
    with h5py.File(path, "r") as f:

        def visit(name, obj):
            attrs = sorted((k, np.asarray(a).tobytes(), np.asarray(a).dtype.str) for k, a in obj.attrs.items())
            data = (obj[...].tobytes(), obj.dtype.str, obj.shape, obj.chunks) if isinstance(obj, h5py.Dataset) else None
            out[name] = (attrs, data)

        f.visititems(visit)
    return out


def test_a_snapshot_copied_from_the_runs_layout_equals_one_written_afresh(run_folder, tmp_path):
    # write_snapshot copies one in-memory layout for all the snapshots of a run
    # (toystar.io.snapshot._layout); what changes between them (Time, Step,
    # BoxSize, Shift, the data) is set on each copy
    from toystar.io import snapshot as S

    folder, sim = run_folder
    p = sim.p
    args = {"dim": 2, "config_toml": "dim = 2\n", "kernel_name": "cubic", "support": 2.0, "gamma_k": 1.778002,
            "adiabatic_index": 2.0}  # fmt: skip
    S.write_snapshot(tmp_path / "a1.h5", p, 0.25, 7, **args)  # the layout of this state
    other = Particles.create(p.pos[:5] * 3.0, p.vel[:5], p.mass[:5], p.h[:5], p.body[:5])
    other.rho, other.pressure = np.ones(5), np.ones(5)
    S.write_snapshot(tmp_path / "b.h5", other, 1.0, 1, **args)  # another layout
    S.write_snapshot(tmp_path / "a2.h5", p, 0.5, 9, **args)  # a fresh layout of the first state
    S.write_snapshot(tmp_path / "a3.h5", p, 0.25, 7, **args)  # from the cached layout
    assert _contents(tmp_path / "a3.h5") == _contents(tmp_path / "a1.h5")
    for name, time, step, q in (("a2.h5", 0.5, 9, p), ("b.h5", 1.0, 1, other)):
        snap = read_snapshot(tmp_path / name)
        assert snap.time == time and snap.step == step and snap.pos.shape == (q.n, 3)
        np.testing.assert_allclose(snap.pos, q.pos, atol=1e-13)
        with h5py.File(tmp_path / name) as f:
            c, box = f["PartType0/Coordinates"][...], f["Header"].attrs["BoxSize"]
            assert (c[:, :2] >= 0).all() and (c[:, :2] < box[:2]).all()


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


def test_replacing_renames_on_success_and_keeps_the_old_file_on_any_error(tmp_path):
    from toystar.io.atomic import replacing

    path = tmp_path / "f.txt"
    path.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with replacing(path) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    with pytest.raises(OSError, match=r"cannot write thing \(.*\): '.*f\.txt'") as err:
        with replacing(path, "cannot write thing") as tmp:
            tmp.write_text("half")
            (tmp_path / "missing" / "x").write_text("")  # (FileNotFoundError)
    assert err.value.filename == str(path) and err.value.errno == 2
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]
    with replacing(path) as tmp:
        tmp.write_text("new")
    assert path.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["f.txt"]
