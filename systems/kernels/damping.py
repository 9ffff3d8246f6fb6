"""Kernel of systems/damping.py."""

import numba
import numpy as np


@numba.njit(cache=True)
def local_damping(force, torque, velocity, angular_velocity, mass, inertia, coefficient, dt):
    """Cundall's local damping, per component, as YADE's NewtonIntegrator:
    F <- F (1 - c sign(F (v + F / m dt / 2))), likewise for the torque.

    force, torque : (n, 3) float64 [N, N m], updated in place
    velocity, angular_velocity : (n, 3) float64 [m/s, rad/s]
    mass, inertia : (n,) float64 [kg, kg m2]; coefficient : float in [0, 1); dt [s]
    """
    for p in range(force.shape[0]):
        for d in range(3):
            f = force[p, d]
            force[p, d] = f * (1.0 - coefficient * np.sign(f * (velocity[p, d]
                                                                + 0.5 * dt * f / mass[p])))
            m = torque[p, d]
            torque[p, d] = m * (1.0 - coefficient * np.sign(
                m * (angular_velocity[p, d] + 0.5 * dt * m / inertia[p])))


@numba.njit(cache=True)
def damping_step(step, time, dt, last_dt, force, torque, velocity, angular_velocity, mass,
                 inertia, coefficient):
    """LocalDamping's compiled step: :func:`local_damping`. Returns -1."""
    local_damping(force, torque, velocity, angular_velocity, mass, inertia, coefficient, dt)
    return -1
