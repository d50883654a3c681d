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
