"""Kernel of systems/bond_laws/maxwell.py."""

from __future__ import annotations

import math

import numba

from viscobond.systems.kernels.bond_laws.common import finite, section
from viscobond.systems.kernels.vector import axpy, put, rotated, row, scale, split

EXPLICIT, EXPONENTIAL, TRAPEZOIDAL = 0, 1, 2


@numba.njit(cache=True, inline="always")
def relaxation(dt, tau, mode):
    """(a, g): a stored force relaxes to a F, an increment adds g k dd.

    explicit: a = 1 - dt / tau, g = 1; exponential: a = exp(-z),
    g = (1 - exp(-z)) / z with z = dt / tau (exact for constant velocity);
    trapezoidal (Crank-Nicolson on dF/dt = k du/dt - F / tau with du/dt the
    step's mean rate dd / dt): a = (1 - z / 2) / (1 + z / 2),
    g = 1 / (1 + z / 2). z = 0 (tau = inf, or dt = 0: no motion, whatever
    tau) gives (1, 1) in every mode; z = inf (tau = 0: a viscosity whose
    eta / E underflows) gives the limits, exponential (0, 0) and trapezoidal
    (-1, 0), not 0 / 0.
    """
    if dt == 0.0:
        return 1.0, 1.0
    z = dt / tau
    if mode == EXPLICIT:
        return 1.0 - z, 1.0
    if mode == TRAPEZOIDAL:
        if z == math.inf:
            return -1.0, 0.0
        g = 1.0 / (1.0 + 0.5 * z)
        return (1.0 - 0.5 * z) * g, g
    if z == 0.0:
        return 1.0, 1.0
    return math.exp(-z), -math.expm1(-z) / z


@numba.njit(cache=True, error_model="numpy")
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
    for b in range(radius.shape[0]):
        if not intact[b]:
            continue
        T = frame_rotation[b]
        n = row(normal, b)
        fn, ft, mn, mt = maxwell_bond(
            split(rotated(T, row(force_normal, b)), n, True),
            split(rotated(T, row(force_tangential, b)), n, False),
            split(rotated(T, row(moment_normal, b)), n, True),
            split(rotated(T, row(moment_tangential, b)), n, False),
            row(increment_normal, b), row(increment_tangential, b), row(increment_twist, b),
            row(increment_bend, b), radius[b], young[b], poisson[b], viscosity[b],
            length_init[b], dt, mode, relax_moments)
        put(force_normal, b, fn)
        put(force_tangential, b, ft)
        put(moment_normal, b, mn)
        put(moment_tangential, b, mt)
        if bad < 0 and not finite(fn, ft, mn, mt):
            bad = b
    return bad


#: the per-bond coefficients of maxwell_coefficients, in order
COEFFICIENTS = ("a_n", "a_t", "a_twist", "a_bend", "c_n", "c_t", "c_twist", "c_bend")


@numba.njit(cache=True, inline="always")
def maxwell_coefficients(radius, young, poisson, viscosity, length_init, dt, mode, relax_moments):
    """One bond's update coefficients over a step of dt: the relaxation
    factors a and the stiffnesses c of the increments, (a_n, a_t, a_twist,
    a_bend, c_n, c_t, c_twist, c_bend), so that F_n <- a_n F_n + c_n dd_n,
    ... (maxwell_apply). They depend on the bond's material and dt only."""
    area, bend, twist, kn, kt = section(radius, young, poisson)
    inv_l = 1.0 / length_init
    an, gn = relaxation(dt, viscosity / kn, mode)
    at, gt = relaxation(dt, viscosity / kt, mode)
    amt, gmt, amn, gmn = 1.0, 1.0, 1.0, 1.0
    if relax_moments:
        amt, gmt, amn, gmn = an, gn, at, gt
    return (an, at, amn, amt, gn * kn * area * inv_l, gt * kt * area * inv_l,
            -gmn * kt * twist * inv_l, -gmt * kn * bend * inv_l)


@numba.njit(cache=True, inline="always")
def maxwell_apply(fn, ft, mn, mt, dd_n, dd_t, dphi_n, dphi_t, c):
    """One bond's update (tuples) with its coefficients c (maxwell_coefficients)."""
    return (axpy(scale(c[0], fn), c[4], dd_n), axpy(scale(c[1], ft), c[5], dd_t),
            axpy(scale(c[2], mn), c[6], dphi_n), axpy(scale(c[3], mt), c[7], dphi_t))


@numba.njit(cache=True, inline="always")
def maxwell_bond(fn, ft, mn, mt, dd_n, dd_t, dphi_n, dphi_t, radius, young, poisson, viscosity,
                 length_init, dt, mode, relax_moments):
    """One bond's update (tuples): from its state carried with the frame
    (T F re-projected onto / off the current normal) and its increments to
    the new (F_n, F_t, M_n, M_t)."""
    return maxwell_apply(fn, ft, mn, mt, dd_n, dd_t, dphi_n, dphi_t, maxwell_coefficients(
        radius, young, poisson, viscosity, length_init, dt, mode, relax_moments))


@numba.njit(cache=True, error_model="numpy")
def maxwell_coefficient_table(radius, young, poisson, viscosity, length_init, dt, mode,
                              relax_moments, out):
    """maxwell_coefficients of every bond into out (nb, 8)."""
    for b in range(radius.shape[0]):
        c = maxwell_coefficients(radius[b], young[b], poisson[b], viscosity[b], length_init[b],
                                 dt, mode, relax_moments)
        for k in range(8):
            out[b, k] = c[k]


@numba.njit(cache=True, inline="always")
def maxwell_state(n, dist, state, increments, c):
    """:func:`maxwell_apply` as the ``apply`` of the law's BondKernel."""
    fn, ft, mn, mt = state
    dd_n, dd_t, dphi_n, dphi_t = increments
    return maxwell_apply(fn, ft, mn, mt, dd_n, dd_t, dphi_n, dphi_t, c)
