"""Kernels of systems/motion.py."""

from __future__ import annotations

import math

import numba

from viscobond.systems.kernels.leapfrog import leapfrog_step

#: Profile codes of :func:`shape` (systems.motion.PROFILES).
RAMP, SINE = 0, 1


@numba.njit(cache=True)
def shape(profile, time, frequency, phase, ramp):
    """The displacement profile s(t), with s(0) = 0 [1].

    profile : int, RAMP (s = min(t / ramp, 1); ramp = 0: s = 1 for t > 0, a
        step on the first step) or SINE (s = sin(2 pi f t + phase) - sin(phase))
    time : float [s]; frequency : float [Hz]; phase : float [rad]; ramp : float [s]
    """
    if profile == SINE:
        return math.sin(2.0 * math.pi * frequency * time + phase) - math.sin(phase)
    if time <= 0.0:
        return 0.0
    if ramp <= 0.0 or time >= ramp:
        return 1.0
    return time / ramp


@numba.njit(cache=True)
def prescribe(velocity, particles, amplitude, rate):
    """velocity[p] = amplitude * rate for each listed particle p.

    velocity : (n, 3) float64 [m/s], written for the listed rows
    particles : (q,) int64; amplitude : (3,) float64 [m]; rate : float [1/s]
    """
    for q in range(particles.shape[0]):
        p = particles[q]
        for d in range(3):
            velocity[p, d] = amplitude[d] * rate


@numba.njit(cache=True)
def motion_step(step, time, dt, last_dt, parallel, position, velocity, angular_velocity, force,
                torque, mass, inertia, fixed_translation, fixed_rotation, particles, amplitude,
                profile, frequency, phase, ramp):
    """PrescribedMotion's compiled step: the listed particles get the
    velocity (u(t + dt) - u(t)) / dt, u = amplitude * :func:`shape`, that
    carries them from u(t) to u(t + dt) over the step; then the leapfrog
    step of every particle (kernels.leapfrog.leapfrog_step; the listed ones
    are fixed_translation, so they keep that velocity). Returns the first
    particle gone non-finite, or -1.

    particles : (q,) int64; amplitude : (3,) float64 [m]; the other arrays
    as for leapfrog_step; profile, frequency [Hz], phase [rad], ramp [s] as
    for :func:`shape`.
    """
    rate = (shape(profile, time + dt, frequency, phase, ramp)
            - shape(profile, time, frequency, phase, ramp)) / dt
    prescribe(velocity, particles, amplitude, rate)
    return leapfrog_step(step, time, dt, last_dt, parallel, position, velocity,
                         angular_velocity, force, torque, mass, inertia, fixed_translation,
                         fixed_rotation)


@numba.njit(cache=True)
def damper_step(step, time, dt, last_dt, force, velocity, particles, coefficient):
    """EndDamper's compiled step: force[p] -= coefficient * velocity[p] for
    each listed particle p. force, velocity : (n, 3) float64 [N, m/s];
    particles : (q,) int64; coefficient : float [N s/m]. Returns -1."""
    for q in range(particles.shape[0]):
        p = particles[q]
        for d in range(3):
            force[p, d] -= coefficient * velocity[p, d]
    return -1
