"""Kernel of systems/bond_laws/maxwell.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from systems.kernels.bond_laws.common import carry, finite, section

EXPLICIT, EXPONENTIAL, TRAPEZOIDAL = 0, 1, 2


@numba.njit(cache=True, inline="always")
def relaxation(dt, tau, mode):
    """(a, g): a stored force relaxes to a F, an increment adds g k dd.

    explicit: a = 1 - dt / tau, g = 1; exponential: a = exp(-z),
    g = (1 - exp(-z)) / z with z = dt / tau (exact for constant velocity);
    trapezoidal (Crank-Nicolson on dF/dt = k du/dt - F / tau with du/dt the
    step's mean rate dd / dt): a = (1 - z / 2) / (1 + z / 2),
    g = 1 / (1 + z / 2). z = 0 (tau = inf) gives (1, 1) in every mode.
    """
    z = dt / tau
    if mode == EXPLICIT:
        return 1.0 - z, 1.0
    if mode == TRAPEZOIDAL:
        g = 1.0 / (1.0 + 0.5 * z)
        return (1.0 - 0.5 * z) * g, g
    if z == 0.0:
        return 1.0, 1.0
    return math.exp(-z), -math.expm1(-z) / z


@numba.njit(cache=True)
def maxwell(radius, young, poisson, viscosity, length_init, intact, normal,
            frame_rotation, increment_normal, increment_tangential, increment_twist,
            increment_bend, force_normal, force_tangential, moment_normal, moment_tangential,
            dt, mode, relax_moments):
    """The Maxwell solid bond update of SPEC.md, for every intact bond.

    radius, length_init : (nb,) float64 [m]; young : (nb,) [Pa]; poisson : (nb,) [1]
    viscosity : (nb,) float64 [Pa s] (inf: elastic); intact : (nb,) bool
    normal : (nb, 3) float64, the current unit normal
    frame_rotation : (nb, 3, 3) float64, T of the step
    increment_normal, increment_tangential : (nb, 3) float64 [m]
    increment_twist, increment_bend : (nb, 3) float64 [rad]
    force_normal, force_tangential : (nb, 3) float64 [N], updated in place
    moment_normal, moment_tangential : (nb, 3) float64 [N m], updated in place
    dt : float [s], the span of the increments; mode : EXPLICIT, EXPONENTIAL or
    TRAPEZOIDAL
    relax_moments : bool, M_t relaxes with tau_n and M_n with tau_t
    Returns the first bond whose state went non-finite, or -1.
    """
    bad = -1
    fn = np.empty(3)
    ft = np.empty(3)
    mn = np.empty(3)
    mt = np.empty(3)
    for b in range(radius.shape[0]):
        if not intact[b]:
            continue
        n = normal[b]
        T = frame_rotation[b]
        area, bend, twist, kn, kt = section(radius[b], young[b], poisson[b])
        inv_l = 1.0 / length_init[b]
        an, gn = relaxation(dt, viscosity[b] / kn, mode)
        at, gt = relaxation(dt, viscosity[b] / kt, mode)
        amt, gmt, amn, gmn = 1.0, 1.0, 1.0, 1.0
        if relax_moments:
            amt, gmt, amn, gmn = an, gn, at, gt
        carry(T, n, force_normal[b], force_tangential[b], fn, ft)
        carry(T, n, moment_normal[b], moment_tangential[b], mn, mt)
        for d in range(3):
            force_normal[b, d] = an * fn[d] + gn * kn * area * inv_l * increment_normal[b, d]
            force_tangential[b, d] = (at * ft[d]
                                      + gt * kt * area * inv_l * increment_tangential[b, d])
            moment_normal[b, d] = amn * mn[d] - gmn * kt * twist * inv_l * increment_twist[b, d]
            moment_tangential[b, d] = amt * mt[d] - gmt * kn * bend * inv_l * increment_bend[b, d]
        if bad < 0 and not finite(force_normal[b], force_tangential[b], moment_normal[b],
                                  moment_tangential[b]):
            bad = b
    return bad
