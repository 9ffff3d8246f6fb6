"""Kernel of systems/bond_force.py."""

from __future__ import annotations

import numba
import numpy as np

from systems.kernels.vector import cross


@numba.njit(cache=True)
def apply_bond_loads(position, i, j, intact, force_normal, force_tangential, moment_normal,
                     moment_tangential, force, torque, sign, only):
    """Add (sign = 1) or take back (sign = -1) the loads of bonds on their particles.

    position : (n, 3) float64 [m]; force, torque : (n, 3) float64 [N, N m], +=
    i, j : (nb,) int64; intact : (nb,) bool
    force_* : (nb, 3) [N]; moment_* : (nb, 3) [N m]: actions on particle i
    only : (nb,) bool or empty; when given, just those bonds, intact or not
    Particle i gets F = F_n + F_t and M = M_n + M_t + (r_c / 2) x F_t;
    particle j gets -F and -(M_n + M_t) + (r_c / 2) x F_t. Serial: race-free
    and deterministic.
    """
    rc = np.empty(3)
    lever = np.empty(3)
    ft = np.empty(3)
    for b in range(i.shape[0]):
        if only.shape[0] > 0:
            if not only[b]:
                continue
        elif not intact[b]:
            continue
        p, q = i[b], j[b]
        for d in range(3):
            rc[d] = 0.5 * (position[q, d] - position[p, d])
            ft[d] = force_tangential[b, d]
        cross(rc, ft, lever)
        for d in range(3):
            f = sign * (force_normal[b, d] + ft[d])
            m = sign * (moment_normal[b, d] + moment_tangential[b, d])
            force[p, d] += f
            force[q, d] -= f
            torque[p, d] += m + sign * lever[d]
            torque[q, d] += -m + sign * lever[d]
