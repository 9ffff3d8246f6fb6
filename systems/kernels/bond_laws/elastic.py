"""Kernels of systems/bond_laws/elastic.py and systems/bond_laws/kelvin_voigt.py."""

from __future__ import annotations

import numba
import numpy as np

from viscobond.systems.kernels.bond_laws.common import elastic_moments, finite, section, stretch
from viscobond.systems.kernels.vector import axpy, rotate_split, scale


@numba.njit(cache=True)
def elastic(radius, young, poisson, length_init, distance_init, intact, normal, frame_rotation,
            increment_normal, increment_tangential, increment_twist, increment_bend, position, i,
            j, viscosity, spring_tangential, force_normal, force_tangential, moment_normal,
            moment_tangential, dt, dashpot):
    """MUSEN's elastic bond (dashpot False) or the Kelvin-Voigt bond (True).

    The normal force follows the total strain, the tangential spring and the
    moments are incremental (turned with the bond frame T)::

        F_n = k_n A (|r_c| - d_init) / L_init n  [+ eta A / L_init dd_n / dt]
        S_t <- T S_t + k_t A / L_init dd_t;  F_t = S_t  [+ eta A / L_init dd_t / dt]
        M_n <- T M_n - k_t J / L_init dphi_n;  M_t <- T M_t - k_n I / L_init dphi_t

    radius, length_init, distance_init : (nb,) [m]; young [Pa], poisson [1],
    viscosity [Pa s] : (nb,); intact : (nb,) bool; normal (nb, 3);
    frame_rotation (nb, 3, 3); increment_* (nb, 3) [m or rad];
    position (n, 3) [m]; i, j (nb,) int64
    spring_tangential (nb, 3) [N], updated (the elastic part S_t; the
    elastic law keeps it equal to F_t); force_*, moment_* (nb, 3), written
    dt : the span of the increments [s] (0: no dashpot force)
    Returns the first bond gone non-finite, or -1.
    """
    bad = -1
    st = np.empty(3)
    mn = np.empty(3)
    mt = np.empty(3)
    for b in range(radius.shape[0]):
        if not intact[b]:
            continue
        n = normal[b]
        T = frame_rotation[b]
        area, bend, twist, kn, kt = section(radius[b], young[b], poisson[b])
        inv_l = 1.0 / length_init[b]
        c = viscosity[b] * area * inv_l / dt if dashpot and dt > 0.0 else 0.0
        s = kn * area * inv_l * stretch(position, i[b], j[b], distance_init[b])
        rotate_split(T, spring_tangential[b], n, False, st)
        for d in range(3):
            spring_tangential[b, d] = st[d] + kt * area * inv_l * increment_tangential[b, d]
            force_normal[b, d] = s * n[d] + c * increment_normal[b, d]
            force_tangential[b, d] = spring_tangential[b, d] + c * increment_tangential[b, d]
        elastic_moments(T, n, moment_normal[b], moment_tangential[b], increment_twist[b],
                        increment_bend[b], kt * twist * inv_l, kn * bend * inv_l, mn, mt)
        if bad < 0 and not finite(force_normal[b], force_tangential[b], moment_normal[b],
                                  moment_tangential[b]):
            bad = b
    return bad


@numba.njit(cache=True, inline="always")
def elastic_coefficients(radius, young, poisson, viscosity, length_init, distance_init, dt,
                         dashpot):
    """One bond's coefficients of :func:`elastic_state` over a step of dt:
    (k_n A / L_init, k_t A / L_init, the dashpot's eta A / (L_init dt) (0
    without ``dashpot`` or at dt = 0), k_t J / L_init, k_n I / L_init,
    distance_init), as the kernel :func:`elastic` computes them."""
    area, bend, twist, kn, kt = section(radius, young, poisson)
    inv_l = 1.0 / length_init
    c = viscosity * area * inv_l / dt if dashpot and dt > 0.0 else 0.0
    return (kn * area * inv_l, kt * area * inv_l, c, kt * twist * inv_l, kn * bend * inv_l,
            distance_init)


@numba.njit(cache=True, inline="always")
def elastic_state(n, dist, state, increments, c):
    """The update of :func:`elastic` for one bond (the ``apply`` of the
    Elastic and KelvinVoigt BondKernel): state (F_n, F_t, M_n, M_t, S_t),
    carried with the frame but F_n and F_t, which it recomputes (not read)."""
    mn, mt, st = state[2], state[3], state[4]
    dd_n, dd_t, dphi_n, dphi_t = increments
    spring = axpy(st, c[1], dd_t)
    return (axpy(scale(c[0] * (dist - c[5]), n), c[2], dd_n), axpy(spring, c[2], dd_t),
            axpy(mn, -c[3], dphi_n), axpy(mt, -c[4], dphi_t), spring)
