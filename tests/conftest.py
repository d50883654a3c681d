import os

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


@pytest.fixture(autouse=True, scope="session")
def _no_warm_helpers():
    """No cold-start helper processes (toystar.warm) in the tests, so that
    each test compiles only in its own process; test_warm switches it on."""
    os.environ["TOYSTAR_WARM"] = "0"
    yield
