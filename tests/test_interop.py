"""What the field's readers make of a toystar snapshot (test extras: yt,
pynbody, swiftsimio): swiftsimio and pynbody load the HDF5 file itself; yt
through toystar.to_yt (yt.load goes to yt's SWIFT frontend, which fails on
any SWIFT file under numpy >= 2.4; see docs/formats.md)."""

import numpy as np
import pytest

import toystar

# one worker under pytest-xdist for the module's shared fixture (Makefile: --dist loadgroup);
# the same as tests/test_movie.py's and tests/test_interop.py's, which compile the same 3D loops
pytestmark = pytest.mark.xdist_group("interop-movie")

RUN = {
    "dim": 3,
    "kernel": "cubic",
    "smoothing_length": "adaptive",
    "steps": 4,
    "output_every": 4,
    "dt": 0.01,
    "body": [{"n_particles": 2000, "mass": 2.0, "radius": 0.75}],
}


@pytest.fixture(scope="module")
def snap3d(tmp_path_factory):
    out = tmp_path_factory.mktemp("interop") / "run"
    run = toystar.run(toystar.parse_config(RUN), out=out)
    return run.final


def test_swiftsimio_loads_a_3d_snapshot(snap3d):
    import swiftsimio

    d = swiftsimio.load(str(snap3d.path))
    assert d.metadata.dimension == 3 and d.metadata.time.value == pytest.approx(snap3d.time)
    assert np.array_equal(d.gas.densities.value, snap3d.rho)
    assert np.array_equal(d.gas.particle_ids.value, snap3d.ids)


def test_pynbody_loads_a_3d_snapshot(snap3d):
    import pynbody

    s = pynbody.load(str(snap3d.path))
    assert len(s.gas) == snap3d.n
    assert np.array_equal(np.asarray(s.gas["rho"]), snap3d.rho)
    assert np.array_equal(np.asarray(s.gas["iord"]), snap3d.ids)
    assert float(s.properties["time"].in_units("s")) == pytest.approx(snap3d.time)  # code time unit 1 "s"


def test_yt_projects_the_snapshot_as_toystar_renders_it(snap3d):
    """yt's SPH projection of ("gas", "density") through to_yt equals
    toystar's column render on the same pixels within 1e-4 of the peak
    (yt's cubic spline against toystar's column table); the total mass too."""
    import yt

    yt.set_log_level(40)
    ds = toystar.to_yt(snap3d)
    ad = ds.all_data()
    assert float(ad["gas", "particle_mass"].sum()) == pytest.approx(snap3d.mass.sum())
    c = np.asarray(ds.domain_center)
    w = 0.8 * float(ds.domain_width[0])
    frb = ds.proj(("gas", "density"), "z").to_frb(width=w, resolution=96, center=list(c))
    theirs = np.asarray(frb["gas", "density"])
    ours = toystar.render(
        snap3d, "rho", 96, extent=(c[0] - w / 2, c[0] + w / 2, c[1] - w / 2, c[1] + w / 2), project="z", conserve=False
    )
    assert np.abs(theirs - ours.grid).max() < 1e-4 * ours.grid.max()


def test_to_yt_refuses_other_dimensions(tmp_path):
    snap = toystar.run(toystar.parse_config(dict(RUN, dim=2, body=[{"n_particles": 100}]))).final
    with pytest.raises(ValueError, match="3D"):
        toystar.to_yt(snap)
