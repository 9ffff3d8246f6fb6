"""Kernel of systems/bond_laws/burgers.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from viscobond.systems.kernels.bond_laws.common import (carry, combine, elastic_moments, finite,
                                                        section)
from viscobond.systems.kernels.bond_laws.maxwell import EXPLICIT, relaxation
from viscobond.systems.kernels.vector import axpy

#: Terms of the Taylor series of :func:`phi2` (|x| <= 1: the next one is below 2e-20).
_TERMS = 20


@numba.njit(cache=True)
def phi1(x):
    """(e^x - 1) / x for x <= 0 (1 at x = 0), to round-off for every x."""
    if x == 0.0:
        return 1.0
    return math.expm1(x) / x


@numba.njit(cache=True)
def phi2(x1, x2):
    """e[0, x1, x2]: the second divided difference of exp on 0 >= x1 >= x2.

    It is a mean of e^x over a simplex, so positive, and computed without
    cancellation beyond a factor of about 4 (McCurdy, Ng and Parlett, Math.
    Comp. 43, 1984, on divided differences of exp): for |x2| <= 1 by its
    Taylor series sum_k h_k(x1, x2) / (k + 2)! (h_k the complete homogeneous
    polynomial of degree k, h_k = x1 h_{k-1} + x2^k), otherwise as
    (e[0, x1] - e[x1, x2]) / (0 - x2) with e[0, x1] = phi1(x1) and
    e[x1, x2] = e^x1 phi1(x2 - x1), both to round-off.
    """
    if x2 >= -1.0:
        total, h, power, factorial = 0.5, 1.0, 1.0, 2.0
        for k in range(1, _TERMS + 1):
            power *= x2
            h = x1 * h + power
            factorial *= k + 2.0
            total += h / factorial
        return total
    return (phi1(x1) - math.exp(x1) * phi1(x2 - x1)) / -x2


@numba.njit(cache=True)
def step_matrix(a, b, c, mode):
    """One step of the Burgers ODE of one direction (notation of
    systems/bond_laws/burgers.py) as y' = A y + (K_M v, 0) in y = (F, K_M x_K),
    the rates made dimensionless with the step h: a = h K_M / C_M,
    b = h K_K / C_K, c = h K_M / C_K (all >= 0, finite), so that
    h A = [[-(a + c), b], [c, -b]].

    Returns (e11, e12, e21, e22, g1, g2): y <- E y + (g1, g2) K_M dd.
    explicit (forward Euler): E = I + h A, g = (1, 0).
    exponential (exact for constant v over the step): E = e^{hA},
    g = (1 / h) int_0^h e^{As} ds (1, 0), in the Newton form of a function of a
    2 x 2 matrix (Cayley-Hamilton), f(hA) = f(x2) I + f[x2, x1] (hA - x2 I),
    with the real eigenvalues 0 >= x1 >= x2 of hA (x1 x2 = a b,
    x1 + x2 = -(a + b + c), x1 - x2 = 2 delta,
    4 delta^2 = (a - b)^2 + c^2 + 2 c (a + b)): f = exp gives E, f = phi1
    (whose divided difference is e[0, x1, x2]) gives g. Every term is a product of
    non-negative factors computed to round-off (x2 and delta from sums of
    non-negative terms, x1 = a b / x2; the diagonal of hA - x2 I, p and q, as
    the roots of s^2 - 2 delta s + b c whose difference is b - a - c, the
    larger one first; e[x1, x2] = e^x1 phi1(-2 delta); phi1 and phi2), so
    every entry is accurate to a few ulps times the conditioning of exp,
    including near-equal eigenvalues (c -> 0 with a ~ b), z -> 0, a = 0
    (viscosity inf: x1 = 0) and a stiff Kelvin arm (b -> inf: e^x2 -> 0).
    h = 0 gives E = I, g = (1, 0).
    """
    if mode == EXPLICIT:
        return 1.0 - a - c, b, c, 1.0 - b, 1.0, 0.0
    s = a + b + c
    if s == 0.0:
        return 1.0, 0.0, 0.0, 1.0, 1.0, 0.0
    u, w, r = a / s, b / s, c / s
    delta = 0.5 * s * math.sqrt((u - w) * (u - w) + r * (r + 2.0 * (u + w)))
    x2 = -0.5 * s - delta
    x1 = a * b / x2
    e = 0.5 * (b - a - c)
    if e >= 0.0:
        p = delta + e
        q = b * c / p if p > 0.0 else 0.0
    else:
        q = delta - e
        p = b * c / q
    first = math.exp(x1) * phi1(-2.0 * delta)   # e[x1, x2]
    second = phi2(x1, x2)                       # e[0, x1, x2]
    decay = math.exp(x2)
    return (decay + first * p, first * b, first * c, decay + first * q,
            phi1(x2) + second * p, second * c)


@numba.njit(cache=True)
def burgers(radius, young, poisson, viscosity, kelvin_young, kelvin_viscosity, length_init,
            intact, normal, frame_rotation, increment_normal, increment_tangential,
            increment_twist, increment_bend, force_normal, force_tangential, moment_normal,
            moment_tangential, kelvin_normal, kelvin_tangential, kelvin_twist, kelvin_bend, dt,
            mode, relax_moments):
    """The Burgers solid bond update (systems/bond_laws/burgers.py), every intact bond.

    Per direction (normal: k = E, k_K = E_K; tangential: k = G, k_K = G_K),
    with K_M = k A / L_init, the force F and the Kelvin deformation x_K
    (vectors, carried with T and re-projected first) follow
    :func:`step_matrix` with a = dt k / eta, b = dt k_K / eta_K,
    c = dt k / eta_K::

        F   <- e11 F + e12 K_M x_K + g1 K_M dd
        x_K <- e21 F / K_M + e22 x_K + g2 dd

    A rigid Kelvin arm (kelvin_young or kelvin_viscosity inf) takes the Maxwell
    kernel's own factors (e11, g1) = (a, g) and e12 = e21 = g2 = 0, e22 = 1: the
    Maxwell update to the bit, x_K carried unchanged.

    Moments: without ``relax_moments`` as Maxwell's (elastic, incremental).
    With it, the bending moment follows the normal direction's element and
    the torsional one the tangential one (the same step matrices: their
    rates do not depend on the section), with K_M = k I / L_init (bending),
    k_t J / L_init (torsion) and the Kelvin arm's rotation theta_K
    (kelvin_bend, kelvin_twist [rad], carried with T like x_K); the moment
    on particle i is restoring, M = -m with m the element's moment, so::

        M       <- e11 M - e12 K_M theta_K - g1 K_M dphi
        theta_K <- -e21 M / K_M + e22 theta_K + g2 dphi

    (a rigid Kelvin arm: Maxwell's relax_moments update to the bit).

    radius, length_init : (nb,) float64 [m]; young, kelvin_young : (nb,) float64
    [Pa] (kelvin_young inf: rigid Kelvin spring); poisson : (nb,) float64 [1]
    viscosity, kelvin_viscosity : (nb,) float64 [Pa s] (inf: rigid dashpot)
    intact : (nb,) bool; normal : (nb, 3) float64, the current unit normal [1]
    frame_rotation : (nb, 3, 3) float64 [1], T of the step
    increment_normal, increment_tangential : (nb, 3) float64 [m]
    increment_twist, increment_bend : (nb, 3) float64 [rad]
    force_normal, force_tangential : (nb, 3) float64 [N], updated in place
    moment_normal, moment_tangential : (nb, 3) float64 [N m], updated in place
    kelvin_normal, kelvin_tangential : (nb, 3) float64 [m], the Kelvin arm's
    deformation, updated in place
    kelvin_twist, kelvin_bend : (nb, 3) float64 [rad], the Kelvin arm's
    rotations, updated in place (read only with relax_moments: else any
    (0, 3) arrays)
    dt : float [s], the span of the increments; mode : EXPLICIT or EXPONENTIAL
    relax_moments : bool
    Returns the first bond whose state went non-finite, or -1.
    """
    bad = -1
    fn = np.empty(3)
    ft = np.empty(3)
    xn = np.empty(3)
    xt = np.empty(3)
    mn = np.empty(3)
    mt = np.empty(3)
    xw = np.empty(3)
    xb = np.empty(3)
    for b in range(radius.shape[0]):
        if not intact[b]:
            continue
        n = normal[b]
        T = frame_rotation[b]
        area, bend, twist, kn, kt = section(radius[b], young[b], poisson[b])
        inv_l = 1.0 / length_init[b]
        ek, etak = kelvin_young[b], kelvin_viscosity[b]
        if math.isinf(ek) or math.isinf(etak):
            an, gn = relaxation(dt, viscosity[b] / kn, mode)
            at, gt = relaxation(dt, viscosity[b] / kt, mode)
            n11, n12, e21n, n22, n1, n2 = an, 0.0, 0.0, 1.0, gn, 0.0
            t11, t12, e21t, t22, t1, t2 = at, 0.0, 0.0, 1.0, gt, 0.0
        else:
            ekt = ek / (2.0 * (1.0 + poisson[b]))
            n11, n12, e21n, n22, n1, n2 = step_matrix(dt * kn / viscosity[b], dt * ek / etak,
                                                      dt * kn / etak, mode)
            t11, t12, e21t, t22, t1, t2 = step_matrix(dt * kt / viscosity[b], dt * ekt / etak,
                                                      dt * kt / etak, mode)
        kmn, kmt = kn * area * inv_l, kt * area * inv_l
        n21, t21 = e21n / kmn, e21t / kmt
        carry(T, n, force_normal[b], force_tangential[b], fn, ft)
        carry(T, n, kelvin_normal[b], kelvin_tangential[b], xn, xt)
        for d in range(3):
            # the order of Maxwell's kernel, so that a rigid Kelvin arm is Maxwell bit for bit
            force_normal[b, d] = (n11 * fn[d] + n12 * kmn * xn[d]
                                  + n1 * kn * area * inv_l * increment_normal[b, d])
            force_tangential[b, d] = (t11 * ft[d] + t12 * kmt * xt[d]
                                      + t1 * kt * area * inv_l * increment_tangential[b, d])
            kelvin_normal[b, d] = n21 * fn[d] + n22 * xn[d] + n2 * increment_normal[b, d]
            kelvin_tangential[b, d] = t21 * ft[d] + t22 * xt[d] + t2 * increment_tangential[b, d]
        if relax_moments:
            kmw, kmb = kt * twist * inv_l, kn * bend * inv_l
            w21, b21 = e21t / kmw, e21n / kmb
            carry(T, n, moment_normal[b], moment_tangential[b], mn, mt)
            carry(T, n, kelvin_twist[b], kelvin_bend[b], xw, xb)
            for d in range(3):
                # M = -m: Maxwell's M <- a M + (-(g k J / L)) dphi, bit for bit when rigid
                moment_normal[b, d] = (t11 * mn[d] - t12 * kmw * xw[d]
                                       - t1 * kt * twist * inv_l * increment_twist[b, d])
                moment_tangential[b, d] = (n11 * mt[d] - n12 * kmb * xb[d]
                                           - n1 * kn * bend * inv_l * increment_bend[b, d])
                kelvin_twist[b, d] = t22 * xw[d] - w21 * mn[d] + t2 * increment_twist[b, d]
                kelvin_bend[b, d] = n22 * xb[d] - b21 * mt[d] + n2 * increment_bend[b, d]
        else:
            elastic_moments(T, n, moment_normal[b], moment_tangential[b], increment_twist[b],
                            increment_bend[b], kt * twist * inv_l, kn * bend * inv_l, mn, mt)
        if bad < 0 and not (finite(force_normal[b], force_tangential[b], moment_normal[b],
                                   moment_tangential[b])
                            and finite(kelvin_normal[b], kelvin_tangential[b],
                                       kelvin_normal[b], kelvin_tangential[b])):
            bad = b
        if bad < 0 and relax_moments and not finite(kelvin_twist[b], kelvin_bend[b],
                                                     kelvin_twist[b], kelvin_bend[b]):
            bad = b
    return bad


@numba.njit(cache=True, inline="always")
def burgers_directions(radius, young, poisson, viscosity, kelvin_young, kelvin_viscosity,
                       length_init, dt, mode):
    """The per-direction factors of :func:`burgers` for one bond: (area, I,
    J, k_n, k_t, 1 / L_init, normal, tangential), each direction
    (e11, e12, e21, e22, g1, g2) of :func:`step_matrix` (Maxwell's
    factors for a rigid Kelvin arm)."""
    area, bend, twist, kn, kt = section(radius, young, poisson)
    inv_l = 1.0 / length_init
    if math.isinf(kelvin_young) or math.isinf(kelvin_viscosity):
        an, gn = relaxation(dt, viscosity / kn, mode)
        at, gt = relaxation(dt, viscosity / kt, mode)
        n11, n12, e21n, n22, n1, n2 = an, 0.0, 0.0, 1.0, gn, 0.0
        t11, t12, e21t, t22, t1, t2 = at, 0.0, 0.0, 1.0, gt, 0.0
    else:
        ekt = kelvin_young / (2.0 * (1.0 + poisson))
        n11, n12, e21n, n22, n1, n2 = step_matrix(dt * kn / viscosity,
                                                  dt * kelvin_young / kelvin_viscosity,
                                                  dt * kn / kelvin_viscosity, mode)
        t11, t12, e21t, t22, t1, t2 = step_matrix(dt * kt / viscosity,
                                                  dt * ekt / kelvin_viscosity,
                                                  dt * kt / kelvin_viscosity, mode)
    return (area, bend, twist, kn, kt, inv_l, (n11, n12, e21n, n22, n1, n2),
            (t11, t12, e21t, t22, t1, t2))


@numba.njit(cache=True, inline="always")
def burgers_coefficients(radius, young, poisson, viscosity, kelvin_young, kelvin_viscosity,
                         length_init, dt, mode):
    """One bond's coefficients of :func:`burgers_state`: per direction
    (normal, then tangential) (e11, e12 K_M, g1 K_M, e21 / K_M, e22, g2),
    then the elastic moments' k_t J / L_init, k_n I / L_init; the products
    in the order :func:`burgers` forms them (the same bits)."""
    area, bend, twist, kn, kt, inv_l, N, T = burgers_directions(
        radius, young, poisson, viscosity, kelvin_young, kelvin_viscosity, length_init, dt, mode)
    kmn, kmt = kn * area * inv_l, kt * area * inv_l
    return (N[0], N[1] * kmn, N[4] * kn * area * inv_l, N[2] / kmn, N[3], N[5],
            T[0], T[1] * kmt, T[4] * kt * area * inv_l, T[2] / kmt, T[3], T[5],
            kt * twist * inv_l, kn * bend * inv_l)


@numba.njit(cache=True, inline="always")
def burgers_state(n, dist, state, increments, c):
    """The update of :func:`burgers` (without relax_moments) for one bond:
    state (F_n, F_t, M_n, M_t, x_Kn, x_Kt) carried with the frame."""
    fn, ft, mn, mt, xn, xt = state
    dd_n, dd_t, dphi_n, dphi_t = increments
    return (combine(c[0], fn, c[1], xn, c[2], dd_n), combine(c[6], ft, c[7], xt, c[8], dd_t),
            axpy(mn, -c[12], dphi_n), axpy(mt, -c[13], dphi_t),
            combine(c[3], fn, c[4], xn, c[5], dd_n), combine(c[9], ft, c[10], xt, c[11], dd_t))


@numba.njit(cache=True, inline="always")
def burgers_moment_coefficients(radius, young, poisson, viscosity, kelvin_young,
                                kelvin_viscosity, length_init, dt, mode):
    """The coefficients of :func:`burgers_moment_state` (relax_moments): the
    12 forces' ones of :func:`burgers_coefficients`, then for torsion (the
    tangential factors) and bending (the normal ones) with K_M = k_t J /
    L_init and k_n I / L_init: (e11, -e12 K_M, -g1 k J / L_init, -e21 / K_M,
    e22, g2), negated where :func:`burgers` subtracts (the same bits)."""
    area, bend, twist, kn, kt, inv_l, N, T = burgers_directions(
        radius, young, poisson, viscosity, kelvin_young, kelvin_viscosity, length_init, dt, mode)
    kmw, kmb = kt * twist * inv_l, kn * bend * inv_l
    forces = burgers_coefficients(radius, young, poisson, viscosity, kelvin_young,
                                  kelvin_viscosity, length_init, dt, mode)
    return forces[:12] + (
        T[0], -(T[1] * kmw), -(T[4] * kt * twist * inv_l), -(T[2] / kmw), T[3], T[5],
        N[0], -(N[1] * kmb), -(N[4] * kn * bend * inv_l), -(N[2] / kmb), N[3], N[5])


@numba.njit(cache=True, inline="always")
def burgers_moment_state(n, dist, state, increments, c):
    """The update of :func:`burgers` with relax_moments for one bond: state
    (F_n, F_t, M_n, M_t, x_Kn, x_Kt, theta_Kn, theta_Kt) carried with the frame."""
    fn, ft, mn, mt, xn, xt, xw, xb = state
    dd_n, dd_t, dphi_n, dphi_t = increments
    return (combine(c[0], fn, c[1], xn, c[2], dd_n), combine(c[6], ft, c[7], xt, c[8], dd_t),
            combine(c[12], mn, c[13], xw, c[14], dphi_n),
            combine(c[18], mt, c[19], xb, c[20], dphi_t),
            combine(c[3], fn, c[4], xn, c[5], dd_n), combine(c[9], ft, c[10], xt, c[11], dd_t),
            combine(c[16], xw, c[15], mn, c[17], dphi_n),
            combine(c[22], xb, c[21], mt, c[23], dphi_t))
