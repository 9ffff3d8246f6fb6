"""Factory fixtures shared by the tests."""

import contextlib
import io
import os

import numpy as np
import pytest

from viscobond.components import Particles
from viscobond.engine import Scene

#: most pytest-xdist workers (``-n auto``, pyproject.toml): each compiles the
#: numba kernels its test files need that the shared cache does not yet hold
MAX_WORKERS = 4


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: a worker per core, at most :data:`MAX_WORKERS`."""
    return max(1, min(len(os.sched_getaffinity(0)), MAX_WORKERS))


@pytest.fixture
def free_particles():
    """A factory: ``n`` spheres of random radius, position and velocity."""

    def make(n=6, seed=0):
        rng = np.random.default_rng(seed)
        p = Particles()
        p.add(position=rng.uniform(-1, 1, (n, 3)), radius=rng.uniform(0.01, 0.02, n),
              density=2500.0, velocity=rng.normal(0, 1, (n, 3)),
              angular_velocity=rng.normal(0, 1, (n, 3)))
        return Scene(p, seed=seed)

    return make


def run_study_cli(name, out):
    """Run ``viscobond study NAME --smoke --out OUT`` through the CLI; return
    (the Dataset the study returned, what it printed)."""
    from viscobond import studies
    from viscobond.engine.cli import main

    returned = {}
    real = studies.STUDIES[name]

    def keep(**options):
        returned["ds"] = real(**options)
        return returned["ds"]

    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(printed):
        patch.setitem(studies.STUDIES, name, keep)
        assert main(["study", name, "--smoke", "--out", str(out)]) == 0
    return returned["ds"], printed.getvalue()


def snapshot(scene):
    """A copy of every stored column of every table of a scene."""
    return {(t, c): a.copy() for t, table in scene.tables.items()
            for c, a in table._data.items()}


def assert_unchanged(scene, before):
    """No table changed (and the clock did not move) since ``snapshot``."""
    assert scene.step == 0
    now = snapshot(scene)
    assert now.keys() == before.keys()
    for key, a in before.items():
        assert np.array_equal(now[key], a, equal_nan=True), key
