"""Kernels of systems/bond_laws/ and of the bond-force accumulation."""

from __future__ import annotations

import math

import numba
import numpy as np

from systems.kernels.vector import cross, rotate_split

EXPLICIT, EXPONENTIAL = 0, 1


@numba.njit(cache=True, inline="always")
def relaxation(dt, tau, mode):
    """(a, g): a stored force relaxes to a F, an increment adds g k dd.

    explicit: a = 1 - dt / tau, g = 1; exponential: a = exp(-z),
    g = (1 - exp(-z)) / z with z = dt / tau (exact for constant velocity).
    """
    z = dt / tau
    if mode == EXPLICIT:
        return 1.0 - z, 1.0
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
    dt : float [s], the span of the increments; mode : EXPLICIT or EXPONENTIAL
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
        rb = radius[b]
        area = math.pi * rb * rb
        bend = 0.25 * math.pi * rb**4
        kn = young[b]
        kt = kn / (2.0 * (1.0 + poisson[b]))
        inv_l = 1.0 / length_init[b]
        an, gn = relaxation(dt, viscosity[b] / kn, mode)
        at, gt = relaxation(dt, viscosity[b] / kt, mode)
        amt, gmt, amn, gmn = 1.0, 1.0, 1.0, 1.0
        if relax_moments:
            amt, gmt, amn, gmn = an, gn, at, gt
        rotate_split(T, force_normal[b], n, True, fn)
        rotate_split(T, force_tangential[b], n, False, ft)
        rotate_split(T, moment_normal[b], n, True, mn)
        rotate_split(T, moment_tangential[b], n, False, mt)
        ok = True
        for d in range(3):
            force_normal[b, d] = an * fn[d] + gn * kn * area * inv_l * increment_normal[b, d]
            force_tangential[b, d] = (at * ft[d]
                                      + gt * kt * area * inv_l * increment_tangential[b, d])
            moment_normal[b, d] = (amn * mn[d]
                                   - gmn * kt * 2.0 * bend * inv_l * increment_twist[b, d])
            moment_tangential[b, d] = amt * mt[d] - gmt * kn * bend * inv_l * increment_bend[b, d]
            ok &= (np.isfinite(force_normal[b, d]) & np.isfinite(force_tangential[b, d])
                   & np.isfinite(moment_normal[b, d]) & np.isfinite(moment_tangential[b, d]))
        if not ok and bad < 0:
            bad = b
    return bad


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


@numba.njit(cache=True)
def breakage(radius, sigma_max, tau_max, intact, broken_time, normal, force_normal,
             force_tangential, moment_normal, moment_tangential, time, broke):
    """Flag intact bonds whose stress reached a strength (SPEC.md).

    sigma = (F_n . n) / A + |M_t| R_b / I (tension positive),
    tau = |F_t| / A + |M_n| R_b / J; the bond breaks when sigma >= sigma_max or
    tau >= tau_max.
    radius : (nb,) [m]; sigma_max, tau_max : (nb,) [Pa]; intact : (nb,) bool, out
    broken_time : (nb,) [s], out; normal : (nb, 3); force_* [N], moment_* [N m]
    time : float [s]; broke : (nb,) bool, out: True where it broke now
    Returns the number of bonds that broke.
    """
    count = 0
    for b in range(radius.shape[0]):
        broke[b] = False
        if not intact[b]:
            continue
        rb = radius[b]
        area = math.pi * rb * rb
        bend = 0.25 * math.pi * rb**4
        fn = (force_normal[b, 0] * normal[b, 0] + force_normal[b, 1] * normal[b, 1]
              + force_normal[b, 2] * normal[b, 2])
        sigma = fn / area + _norm(moment_tangential[b]) * rb / bend
        tau = _norm(force_tangential[b]) / area + _norm(moment_normal[b]) * rb / (2.0 * bend)
        if sigma >= sigma_max[b] or tau >= tau_max[b]:
            intact[b] = False
            broken_time[b] = time
            broke[b] = True
            count += 1
    return count


@numba.njit(cache=True, inline="always")
def _norm(v):
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
