"""External loads: Gravity and PointLoad."""

from __future__ import annotations

import numpy as np

from viscobond.engine.system import System
from viscobond.systems.kernels.leapfrog import gravity_step, point_load_step


def _vector(name, value):
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):  # strings, ragged lists
        v = np.full(0, np.nan)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {value!r}")
    return v


class Gravity(System):
    """Weight m g on every particle.

    >>> Gravity((0, 0, -9.81))
    Gravity(g=(0.0, 0.0, -9.81))
    """

    requires = ("particles",)
    reads = ("particles.mass",)
    accumulates = ("particles.force",)

    def __init__(self, g=(0.0, 0.0, -9.81), trigger=None):
        super().__init__(trigger)
        self.g = _vector("Gravity.g", g)

    def step_kernel(self, view):
        return gravity_step, (view.particles.force, view.particles.mass, self.g)

    def __repr__(self):
        return f"Gravity(g={tuple(self.g.tolist())})"


class PointLoad(System):
    """A constant force (and torque) on each of the listed particles.

    >>> PointLoad([4], force=(0, -1.0, 0))
    PointLoad([4], force=(0.0, -1.0, 0.0), torque=(0.0, 0.0, 0.0))
    """

    requires = ("particles",)
    accumulates = ("particles.force", "particles.torque")

    def __init__(self, particles, force=(0.0, 0.0, 0.0), torque=(0.0, 0.0, 0.0),
                 trigger=None):
        super().__init__(trigger)
        index = np.atleast_1d(np.asarray(particles))
        if index.ndim != 1 or index.size and index.dtype.kind not in "iu":
            # np.asarray(..., dtype=int) would turn particle 4.5 into 4
            raise TypeError(f"PointLoad.particles: expected a list of particle indices "
                            f"(integers), got {particles!r}")
        self.particles = index.astype(np.int64)
        self.force = _vector("PointLoad.force", force)
        self.torque = _vector("PointLoad.torque", torque)

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        n = len(tables["particles"]) if reason is None else 0
        if reason is None and np.any((self.particles < 0) | (self.particles >= n)):
            raise ValueError(f"PointLoad.particles: {self.particles.tolist()} has an index "
                             f"outside 0..{n - 1}")
        return reason

    def step_kernel(self, view):
        # a particle listed twice gets the load twice
        return point_load_step, (view.particles.force, view.particles.torque, self.particles,
                                 self.force, self.torque)

    def __repr__(self):
        return (f"PointLoad({self.particles.tolist()}, force={tuple(self.force.tolist())}, "
                f"torque={tuple(self.torque.tolist())})")
