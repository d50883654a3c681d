import numpy as np
import pytest

from toystar.config import parse_config


def make_config(**overrides):
    """A small valid run configuration with ``overrides`` applied."""
    data = {"dim": 2, "kernel": "cubic", "dt": 0.04, "steps": 20, "output_every": 5, "body": [{"n_particles": 60}]}
    data.update(overrides)
    return parse_config(data)


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def pytest_collection_modifyitems(config, items):
    """The parametrized cases of one module that compile the same loops
    (same kernel and dimension) share an ``xdist_group``, so that ``make
    test`` (``--dist loadgroup``) runs them on one worker, one after the
    other. Handed out one by one, neighbouring cases (threads 1 and 2, reach
    1 to 3, gather and pair-once) land on both workers at once, and on a new
    install (numba's cache empty) both compile the same loops at the same
    time: some 70 s of the two workers' compiling in a fresh-clone run
    (benchmarks/RESULTS.md, session 26). One group per test function still
    left the module's other tests of those loops (test_sph_oracle's pair-once
    and large-particle cases beside its gather cases) to compile them again
    on the other worker: some 100 s more (session 32). Tests marked with a
    group of their own keep it."""
    from toystar.kernels import KERNELS

    for item in items:
        spec = getattr(item, "callspec", None)
        if spec is None or item.get_closest_marker("xdist_group") is not None:
            continue
        params = spec.params
        kernel = params.get("kernel", params.get("name"))
        kernel = kernel if isinstance(kernel, str) and kernel in KERNELS else None
        if kernel is None and "dim" not in params:
            continue
        keys = (kernel, params.get("dim"))
        group = "-".join([item.module.__name__] + [str(k) for k in keys if k is not None])
        item.add_marker(pytest.mark.xdist_group(group))
