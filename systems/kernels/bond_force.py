"""Kernel of systems/bond_force.py."""

from __future__ import annotations

import numba
from viscobond.systems.kernels.bond_kinematics import image_of
from viscobond.systems.kernels.vector import add, row, scale, sub, vcross


@numba.njit(cache=True, error_model="numpy")
def apply_bond_loads(position, i, j, intact, force_normal, force_tangential, moment_normal,
                     moment_tangential, force, torque, sign, only, matrix, image):
    """Add (sign = 1) or take back (sign = -1) the loads of bonds on their particles.

    position : (n, 3) float64 [m]; force, torque : (n, 3) float64 [N, N m], +=
    i, j : (nb,) int64; intact : (nb,) bool
    force_* : (nb, 3) [N]; moment_* : (nb, 3) [N m]: actions on particle i
    only : (nb,) bool or empty; when given, just those bonds, intact or not
    matrix (3, 3) [m], image (nb, 3) int64: in a periodic cell particle j at
        its image x_j + H image[b] (r_c = x_j + H image[b] - x_i); image
        (0, 3): no cell (:data:`bond_kinematics.NO_CELL`)
    Particle i gets F = F_n + F_t and M = M_n + M_t + (r_c / 2) x F_t;
    particle j gets -F and -(M_n + M_t) + (r_c / 2) x F_t. Serial: race-free
    and deterministic.
    """
    periodic = image.shape[0] > 0
    for b in range(i.shape[0]):
        if only.shape[0] > 0:
            if not only[b]:
                continue
        elif not intact[b]:
            continue
        p, q = i[b], j[b]
        xq = image_of(row(position, q), b, matrix, image) if periodic else row(position, q)
        f, mp, mq = loads(sub(xq, row(position, p)), row(force_normal, b),
                          row(force_tangential, b), row(moment_normal, b),
                          row(moment_tangential, b))
        for d in range(3):
            force[p, d] += sign * f[d]
            force[q, d] -= sign * f[d]
            torque[p, d] += sign * mp[d]
            torque[q, d] += sign * mq[d]


@numba.njit(cache=True, inline="always")
def loads(rc, fn, ft, mn, mt):
    """One bond's loads (tuples) from its centre vector r_c = x_j - x_i and
    state: (F, M_i, M_j) with F = F_n + F_t on particle i (-F on j),
    M_i = M_n + M_t + (r_c / 2) x F_t, M_j = -(M_n + M_t) + (r_c / 2) x F_t."""
    lever = vcross(scale(0.5, rc), ft)
    m = add(mn, mt)
    return add(fn, ft), add(m, lever), sub(lever, m)
