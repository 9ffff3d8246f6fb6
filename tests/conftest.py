"""Factory fixtures shared by the tests."""

import numpy as np
import pytest

from components import Particles
from engine import Scene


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
