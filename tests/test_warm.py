"""Cold starts (toystar.warm, toystar.sph.build.cache_loaded): the loops a
cold run needs are compiled in other processes and loaded from numba's
cache, so a cold run computes what a warm one does, to the last bit."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import make_config
from toystar import warm
from toystar.simulation import Simulation

# a 2D run whose loops no other test compiles (the Wendland C4 kernel with
# the report scheme and one h), so that the fresh cache below is the only one
CONFIG = {"dim": 2, "kernel": "wendland_c4", "dt": 0.01, "steps": 2, "output_every": 1, "body": [{"n_particles": 300}]}

CHILD = r"""
import json, sys
import numpy as np
from toystar import warm
from toystar.config import parse_config
from toystar.simulation import Simulation

started = []
start = warm.start
warm.start = lambda sim: started.append(start(sim)) or started[-1]
served = []  # the traversals the run had the compile server compile
serve = warm.compile_elsewhere
warm.compile_elsewhere = lambda key, name, sig: served.append(name) or serve(key, name, sig)
cfg = parse_config(json.loads(sys.argv[1]))
sim = Simulation(cfg)
force = sim.loops.force_pairs
hits = sum(force.stats.cache_hits.values())
misses = sum(force.stats.cache_misses.values())
sim.advance()
again = Simulation(cfg)  # the cache is warm now: no second helper
np.save(sys.argv[2], np.concatenate([sim.p.rho, sim.p.acc.ravel(), sim.p.ids.astype(float)]))
print(json.dumps({"started": started, "hits": hits, "misses": misses, "served": served}))
"""


@pytest.mark.parametrize("helper", [True, False])
def test_a_cold_run_loads_its_loops_and_computes_what_a_warm_run_computes(tmp_path, helper):
    """With the helper (two cores or more) or without: the cold run's force
    loop comes from numba's cache (compiled by the helper, or by a child
    process), and the cold run equals a run on the cache it left, bit for
    bit. (Compiled and run in one process, the 2D loops differed from their
    cached copies at 1e-14.)"""
    if helper and warm._cores() < 2:
        pytest.skip("the helper starts only with two cores or more")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), TOYSTAR_WARM="1" if helper else "0")
    reports = []
    for k in range(2):  # a cold cache, then the cache it left
        run = subprocess.run(
            [sys.executable, "-c", CHILD, json.dumps(CONFIG), str(tmp_path / f"state{k}.npy")],
            env=env,
            capture_output=True,
            text=True,
        )
        assert run.returncode == 0, run.stderr
        reports.append(json.loads(run.stdout.strip().splitlines()[-1]))
    assert [r["started"] for r in reports] == [[helper, False], [False, False]]
    # the force loop came from the cache, not from the run's own compiler:
    # compiled by the helper (which had done its part), or by the server
    assert reports[0]["hits"] >= 1 and reports[0]["misses"] == 0, reports
    assert ("force_pairs" in reports[0]["served"]) == (not helper), reports
    assert reports[1]["served"] == [], reports
    np.testing.assert_array_equal(np.load(tmp_path / "state0.npy"), np.load(tmp_path / "state1.npy"))


def test_no_helper_when_switched_off_or_cached(monkeypatch):
    sim = Simulation(make_config())  # (this suite's loops: compiled or cached by now)
    monkeypatch.setenv("TOYSTAR_WARM", "1")
    assert not warm.wanted(sim)  # cached
    monkeypatch.setattr(warm, "in_cache", lambda dispatcher, sig=None: False)
    assert warm.wanted(sim) == (warm._cores() >= 2)
    monkeypatch.setenv("TOYSTAR_WARM", "0")
    assert not warm.wanted(sim)
