"""Kernel of systems/bond_breakage.py."""

from __future__ import annotations

import math

import numba

from viscobond.systems.kernels.vector import dot, row


@numba.njit(cache=True, error_model="numpy")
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
        if breaks(row(normal, b), row(force_normal, b), row(force_tangential, b),
                  row(moment_normal, b), row(moment_tangential, b), radius[b], sigma_max[b],
                  tau_max[b]):
            intact[b] = False
            broken_time[b] = time
            broke[b] = True
            count += 1
    return count


@numba.njit(cache=True, inline="always")
def breaks(n, fn, ft, mn, mt, rb, sigma_max, tau_max):
    """Whether one bond's state (tuples) reaches a strength: sigma >= sigma_max
    or tau >= tau_max (the formulas of breakage)."""
    area = math.pi * rb * rb
    bend = 0.25 * area * rb * rb
    sigma = dot(fn, n) / area + math.sqrt(dot(mt, mt)) * rb / bend
    tau = math.sqrt(dot(ft, ft)) / area + math.sqrt(dot(mn, mn)) * rb / (2.0 * bend)
    return (sigma >= sigma_max) | (tau >= tau_max)  # no short circuit: no branch, SIMD
