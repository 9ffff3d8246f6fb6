"""Kernel of systems/bond_kinematics.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from systems.kernels.vector import cross, dot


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
    frame_rotation : (nb, 3, 3) float64, out: T (rotate n_prev onto n, then
        spin about n by n . (w_i + w_j) dt / 2)
    increment_normal, increment_tangential : (nb, 3) float64 [m], out
    increment_twist, increment_bend : (nb, 3) float64 [rad], out
    dt : float [s], the span of the motion (0 at the first state)
    Broken bonds are skipped.
    """
    rc = np.empty(3)
    n = np.empty(3)
    a = np.empty(3)
    ws = np.empty(3)
    wr = np.empty(3)
    vr = np.empty(3)
    tmp = np.empty(3)
    align = np.empty((3, 3))
    spin = np.empty((3, 3))
    for b in range(i.shape[0]):
        if not intact[b]:
            continue
        p, q = i[b], j[b]
        for d in range(3):
            rc[d] = position[q, d] - position[p, d]
        dist = math.sqrt(dot(rc, rc))
        for d in range(3):
            n[d] = rc[d] / dist
        rb = bond_radius[b]
        length[b] = (dist - math.sqrt(particle_radius[p] ** 2 - rb * rb)
                     - math.sqrt(particle_radius[q] ** 2 - rb * rb))
        for d in range(3):
            ws[d] = angular_velocity[p, d] + angular_velocity[q, d]
            wr[d] = angular_velocity[p, d] - angular_velocity[q, d]
        cross(ws, rc, tmp)
        for d in range(3):
            vr[d] = velocity[q, d] - velocity[p, d] - 0.5 * tmp[d]
        sv = dot(n, vr)
        sw = dot(n, wr)
        for d in range(3):
            increment_normal[b, d] = sv * n[d] * dt
            increment_tangential[b, d] = (vr[d] - sv * n[d]) * dt
            increment_twist[b, d] = sw * n[d] * dt
            increment_bend[b, d] = (wr[d] - sw * n[d]) * dt

        # rotation taking the previous normal m onto n: c I + [a]x + a a^T / (1 + c)
        m = normal[b]
        cross(m, n, a)
        c = dot(m, n)
        if c > -1.0 + 1e-12:
            f = 1.0 / (1.0 + c)
            for r in range(3):
                for s in range(3):
                    align[r, s] = a[r] * a[s] * f
                align[r, r] += c
            align[0, 1] -= a[2]
            align[1, 0] += a[2]
            align[0, 2] += a[1]
            align[2, 0] -= a[1]
            align[1, 2] -= a[0]
            align[2, 1] += a[0]
        else:  # reversed in one step: a half turn about an axis normal to m
            k = 0 if abs(m[0]) < 0.9 else 1
            tmp[:] = 0.0
            tmp[k] = 1.0
            cross(m, tmp, a)
            s = math.sqrt(dot(a, a))
            for r in range(3):
                for t in range(3):
                    align[r, t] = 2.0 * a[r] * a[t] / (s * s) - (1.0 if r == t else 0.0)
        # spin about n by the mean axial rotation of the two particles
        phi = 0.5 * dot(n, ws) * dt
        co, si = math.cos(phi), math.sin(phi)
        for r in range(3):
            for s in range(3):
                spin[r, s] = (1.0 - co) * n[r] * n[s]
            spin[r, r] += co
        spin[0, 1] -= si * n[2]
        spin[1, 0] += si * n[2]
        spin[0, 2] += si * n[1]
        spin[2, 0] -= si * n[1]
        spin[1, 2] -= si * n[0]
        spin[2, 1] += si * n[0]
        for r in range(3):
            for s in range(3):
                frame_rotation[b, r, s] = (spin[r, 0] * align[0, s] + spin[r, 1] * align[1, s]
                                           + spin[r, 2] * align[2, s])
            normal[b, r] = n[r]
