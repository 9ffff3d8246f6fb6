"""Kernels of systems/leapfrog.py and systems/gravity.py."""

from __future__ import annotations

import numba
import numpy as np

from viscobond.systems.kernels.vector import renamed


def _kick_drift(position, velocity, angular_velocity, force, torque, mass, inertia,
                fixed_translation, fixed_rotation, kick, dt):
    """One leapfrog step: v += F / m * kick, w += M / I * kick, x += v * dt.

    position, velocity, angular_velocity : (n, 3) float64 [m, m/s, rad/s], updated
    force, torque : (n, 3) float64 [N, N m]
    mass, inertia : (n,) float64 [kg, kg m2]
    fixed_translation, fixed_rotation : (n,) bool; fixed velocities are kept
    kick : float [s], the span of the kick ((last_dt + dt) / 2); dt : float [s]
    Returns the number of particles whose state went non-finite (find the
    first with :func:`first_non_finite`).
    """
    bad = 0
    for p in numba.prange(position.shape[0]):
        if not fixed_translation[p]:
            a = kick / mass[p]
            for d in range(3):
                velocity[p, d] += force[p, d] * a
        if not fixed_rotation[p]:
            a = kick / inertia[p]
            for d in range(3):
                angular_velocity[p, d] += torque[p, d] * a
        ok = True
        for d in range(3):
            position[p, d] += velocity[p, d] * dt
            ok &= np.isfinite(position[p, d]) & np.isfinite(angular_velocity[p, d])
        if not ok:
            bad += 1
    return bad


#: serial (small scenes) and parallel builds of the same step
kick_drift = numba.njit(cache=True)(_kick_drift)
kick_drift_parallel = numba.njit(cache=True, parallel=True)(renamed(_kick_drift,
                                                                   "kick_drift_parallel"))


@numba.njit(cache=True)
def first_non_finite(position, angular_velocity):
    """The first particle with a non-finite position or angular velocity, or -1."""
    for p in range(position.shape[0]):
        for d in range(3):
            if not (np.isfinite(position[p, d]) and np.isfinite(angular_velocity[p, d])):
                return p
    return -1


@numba.njit(cache=True)
def add_weight(force, mass, g):
    """force[p] += mass[p] * g. force (n, 3) [N]; mass (n,) [kg]; g (3,) [m/s2]."""
    for p in range(force.shape[0]):
        for d in range(3):
            force[p, d] += mass[p] * g[d]


@numba.njit(cache=True)
def leapfrog_step(step, time, dt, last_dt, parallel, position, velocity, angular_velocity,
                  force, torque, mass, inertia, fixed_translation, fixed_rotation):
    """Leapfrog's compiled step (engine.system.System.step_kernel): the kick
    spans (last_dt + dt) / 2. Returns the first particle gone non-finite, or
    -1."""
    kick = 0.5 * (last_dt + dt)
    if parallel:
        bad = kick_drift_parallel(position, velocity, angular_velocity, force, torque, mass,
                                  inertia, fixed_translation, fixed_rotation, kick, dt)
    else:
        bad = kick_drift(position, velocity, angular_velocity, force, torque, mass, inertia,
                         fixed_translation, fixed_rotation, kick, dt)
    if bad:
        return first_non_finite(position, angular_velocity)
    return -1


@numba.njit(cache=True)
def gravity_step(step, time, dt, last_dt, force, mass, g):
    """Gravity's compiled step: :func:`add_weight`. Returns -1."""
    add_weight(force, mass, g)
    return -1


@numba.njit(cache=True)
def point_load_step(step, time, dt, last_dt, force, torque, particles, load, moment):
    """PointLoad's compiled step: force[p] += load, torque[p] += moment for
    each listed particle p in order (a particle listed twice gets it twice,
    as numpy's add.at). Returns -1."""
    for q in range(particles.shape[0]):
        p = particles[q]
        for d in range(3):
            force[p, d] += load[d]
        for d in range(3):
            torque[p, d] += moment[d]
    return -1
