"""Kernel of systems/bond_kinematics.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from systems.kernels.vector import cross, dot


@numba.njit(cache=True, inline="always")
def align(m, n, out, a):
    """The rotation taking unit vector m onto unit vector n about m x n
    (Rodrigues: c I + [a]x + a a^T / (1 + c), a = m x n, c = m . n), into
    the (3, 3) ``out`` (``a``: a (3,) scratch array); a half turn about an
    axis normal to m when n = -m."""
    cross(m, n, a)
    c = dot(m, n)
    if c > -1.0 + 1e-12:
        f = 1.0 / (1.0 + c)
        for r in range(3):
            for s in range(3):
                out[r, s] = a[r] * a[s] * f
            out[r, r] += c
        out[0, 1] -= a[2]
        out[1, 0] += a[2]
        out[0, 2] += a[1]
        out[2, 0] -= a[1]
        out[1, 2] -= a[0]
        out[2, 1] += a[0]
    else:
        e = np.zeros(3)  # practically never: no allocation on the usual path
        e[0 if abs(m[0]) < 0.9 else 1] = 1.0
        cross(m, e, a)
        s2 = dot(a, a)
        for r in range(3):
            for s in range(3):
                out[r, s] = 2.0 * a[r] * a[s] / s2 - (1.0 if r == s else 0.0)


@numba.njit(cache=True, inline="always")
def spin(n, phi, out):
    """The rotation by angle phi about unit vector n, into (3, 3) ``out``."""
    co, si = math.cos(phi), math.sin(phi)
    for r in range(3):
        for s in range(3):
            out[r, s] = (1.0 - co) * n[r] * n[s]
        out[r, r] += co
    out[0, 1] -= si * n[2]
    out[1, 0] += si * n[2]
    out[0, 2] += si * n[1]
    out[2, 0] -= si * n[1]
    out[1, 2] -= si * n[0]
    out[2, 1] += si * n[0]


@numba.njit(cache=True, inline="always")
def rotation(phi, out, axis):
    """The rotation by the rotation vector phi (angle |phi| about phi / |phi|),
    into (3, 3) ``out`` (``axis``: a (3,) scratch array)."""
    angle = math.sqrt(dot(phi, phi))
    for d in range(3):
        axis[d] = phi[d] / angle if angle > 0.0 else 0.0
    spin(axis, angle, out)


@numba.njit(cache=True)
def bond_kinematics(position, velocity, angular_velocity, particle_radius, i, j, bond_radius,
                    intact, normal, length, frame_rotation, increment_normal,
                    increment_tangential, increment_twist, increment_bend, dt):
    """Per-bond kinematics of the step that led to the current positions (SPEC.md).

    position, velocity, angular_velocity : (n, 3) float64 [m, m/s, rad/s]; the
        velocities are the half-step ones that carried the particles over dt
    particle_radius : (n,) float64 [m]
    i, j : (nb,) int64; bond_radius : (nb,) float64 [m]; intact : (nb,) bool
    normal : (nb, 3) float64, in: the unit normal at the previous update,
        out: the current one
    length : (nb,) float64 [m], out: L_b
    frame_rotation : (nb, 3, 3) float64, out: T
    increment_normal, increment_tangential : (nb, 3) float64 [m], out
    increment_twist, increment_bend : (nb, 3) float64 [rad], out
    dt : float [s], the span of the motion (0 at the first state)

    SPEC's increments, v_rel dt with v_rel = v_j - v_i - (w_i + w_j) x r_c / 2
    and w_rel dt, are evaluated in the middle of the step, where the
    half-step velocities acted: with D = (v_j - v_i) dt the relative
    displacement of the centres over the step and r_m = r_c - D / 2 the
    mid-step centre vector,

        delta = D - g x r_m,   g = (2 tan(a / 2) / a) phi,   phi = (w_i + w_j) dt / 2,

    a = |phi| (g is phi to O(a^3): the Cayley form, which makes delta vanish
    exactly for a rigid rotation of the pair by phi, whose chord is
    D = g x r_m; a pure bending by opposite spins gives delta = 0 as in the
    continuous law). delta and w_rel dt are split into normal and tangential
    parts about the mid-step normal r_m / |r_m|, then turned with the bond
    onto the current normal n. (Splitting about the end-of-step normal
    instead stretches a bond turning by theta per step by |r_c| theta^2 / 2
    each step: a first-order drift.)

    T is the rotation by the two spheres' mean rotation vector phi (a turn
    about n by the mean axial spin and a turn of the axis), followed by the
    Rodrigues rotation taking the normal so turned onto n: an exact rotation
    that takes the previous normal onto n and equals the rigid rotation of
    the pair when the motion is rigid. Broken bonds are skipped.
    """
    rc = np.empty(3)
    mid = np.empty(3)
    n = np.empty(3)
    phi = np.empty(3)
    wr = np.empty(3)
    delta = np.empty(3)
    turned = np.empty(3)
    scratch = np.empty(3)
    mean = np.empty((3, 3))
    half = np.empty((3, 3))
    rest = np.empty((3, 3))
    for b in range(i.shape[0]):
        if not intact[b]:
            continue
        p, q = i[b], j[b]
        for d in range(3):
            rc[d] = position[q, d] - position[p, d]
            delta[d] = dt * (velocity[q, d] - velocity[p, d])
            mid[d] = rc[d] - 0.5 * delta[d]
            phi[d] = 0.5 * dt * (angular_velocity[p, d] + angular_velocity[q, d])
            wr[d] = dt * (angular_velocity[p, d] - angular_velocity[q, d])
        dist = math.sqrt(dot(rc, rc))
        rb = bond_radius[b]
        length[b] = (dist - math.sqrt(particle_radius[p] ** 2 - rb * rb)
                     - math.sqrt(particle_radius[q] ** 2 - rb * rb))
        angle = math.sqrt(dot(phi, phi))
        cayley = 2.0 * math.tan(0.5 * angle) / angle if angle > 0.0 else 1.0
        cross(phi, mid, turned)
        for d in range(3):
            delta[d] -= cayley * turned[d]
        dmid = math.sqrt(dot(mid, mid))
        for d in range(3):
            n[d] = rc[d] / dist
            mid[d] /= dmid
        sv = dot(mid, delta)
        sw = dot(mid, wr)
        for d in range(3):
            delta[d] -= sv * mid[d]
            wr[d] -= sw * mid[d]
        align(mid, n, half, scratch)
        for d in range(3):
            increment_normal[b, d] = sv * n[d]
            increment_twist[b, d] = sw * n[d]
            increment_tangential[b, d] = dot(half[d], delta)
            increment_bend[b, d] = dot(half[d], wr)
        rotation(phi, mean, scratch)
        for d in range(3):
            turned[d] = dot(mean[d], normal[b])
        align(turned, n, rest, scratch)
        for r in range(3):
            for s in range(3):
                frame_rotation[b, r, s] = (rest[r, 0] * mean[0, s] + rest[r, 1] * mean[1, s]
                                           + rest[r, 2] * mean[2, s])
            normal[b, r] = n[r]
