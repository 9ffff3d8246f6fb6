"""Kernel of systems/bond_breakage.py."""

from __future__ import annotations

import math

import numba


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
