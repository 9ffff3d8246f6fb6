"""Pieces every bond-law kernel shares (inlined)."""

from __future__ import annotations

import math

import numba

from viscobond.systems.kernels.vector import rotate_split


@numba.njit(cache=True, inline="always")
def section(radius, young, poisson):
    """(A, I, J, k_n, k_t): area, second moments of area and moduli of a bond."""
    area = math.pi * radius * radius
    bend = 0.25 * area * radius * radius
    return area, bend, 2.0 * bend, young, young / (2.0 * (1.0 + poisson))


@numba.njit(cache=True, inline="always")
def carry(T, n, normal_vector, tangential_vector, out_normal, out_tangential):
    """Turn a normal and a tangential state vector with the bond frame (T)
    and re-project them onto / off the current normal n."""
    rotate_split(T, normal_vector, n, True, out_normal)
    rotate_split(T, tangential_vector, n, False, out_tangential)


@numba.njit(cache=True, inline="always")
def elastic_moments(T, n, moment_normal, moment_tangential, increment_twist, increment_bend,
                    k_twist, k_bend, scratch_n, scratch_t):
    """M_n <- T M_n - k_twist dphi_n, M_t <- T M_t - k_bend dphi_t, in place."""
    carry(T, n, moment_normal, moment_tangential, scratch_n, scratch_t)
    for d in range(3):
        moment_normal[d] = scratch_n[d] - k_twist * increment_twist[d]
        moment_tangential[d] = scratch_t[d] - k_bend * increment_bend[d]


@numba.njit(cache=True, inline="always")
def finite(a, b, c, d):
    """All components of four 3-vectors finite."""
    ok = True
    for k in range(3):
        ok &= math.isfinite(a[k]) and math.isfinite(b[k]) and math.isfinite(c[k]) \
            and math.isfinite(d[k])
    return ok


@numba.njit(cache=True, inline="always")
def stretch(position, p, q, distance_init):
    """|x_q - x_p| - distance_init [m]."""
    d2 = 0.0
    for k in range(3):
        e = position[q, k] - position[p, k]
        d2 += e * e
    return math.sqrt(d2) - distance_init


@numba.njit(cache=True, inline="always")
def combine(a, x, b, y, c, z):
    """a x + b y + c z for scalars a, b, c and 3-tuples x, y, z, summed left to right."""
    return (a * x[0] + b * y[0] + c * z[0], a * x[1] + b * y[1] + c * z[1],
            a * x[2] + b * y[2] + c * z[2])
