"""Kernel of systems/bond_kinematics.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from viscobond.systems.kernels.vector import (add, axpy, compose, dot, matrix, onto, put, regular,
                                              row, scale, sub, turn, vcross)


#: (cell matrix, images) of a scene without a periodic cell: the kernels that
#: take them then read no image (the systems' one copy; engine.timestep,
#: which imports no kernel module at import, has its own NO_IMAGES)
NO_CELL = (np.zeros((3, 3)), np.zeros((0, 3), dtype=np.int64))
#: below this (a / 2)^2, tan(a / 2) / (a / 2) is its Taylor series
SERIES_LIMIT = 1e-4


@numba.njit(cache=True, inline="always")
def half_tan_series(x2):
    """tan(x) / x for x^2 = x2 < SERIES_LIMIT: its Taylor series to x^6
    (truncation < 1e-17)."""
    return 1.0 + x2 * (1.0 / 3.0 + x2 * (2.0 / 15.0 + x2 * (17.0 / 315.0)))


@numba.njit(cache=True, inline="always")
def half_tan_ratio(a2):
    """tan(a / 2) / (a / 2) for a = sqrt(a2) (a < pi), its Taylor series to
    (a / 2)^6 below a / 2 = 0.01 (truncation < 1e-17)."""
    x2 = 0.25 * a2
    if x2 < SERIES_LIMIT:
        return half_tan_series(x2)
    x = math.sqrt(x2)
    return math.tan(x) / x


@numba.njit(cache=True, inline="always")
def bond_length(dist, r1, r2, rb):
    """L_b = d - sqrt(r1^2 - R_b^2) - sqrt(r2^2 - R_b^2) (SPEC.md) [m]."""
    return dist - math.sqrt(r1 ** 2 - rb * rb) - math.sqrt(r2 ** 2 - rb * rb)


@numba.njit(cache=True, inline="always")
def image_of(point, k, matrix, image):
    """``point`` (a tuple) plus H image[k] (matrix (3, 3) H, image (m, 3)
    int64): the image of a particle (or of its velocity, with Hdot)."""
    return (point[0] + (matrix[0, 0] * image[k, 0] + matrix[0, 1] * image[k, 1]
                        + matrix[0, 2] * image[k, 2]),
            point[1] + (matrix[1, 0] * image[k, 0] + matrix[1, 1] * image[k, 1]
                        + matrix[1, 2] * image[k, 2]),
            point[2] + (matrix[2, 0] * image[k, 0] + matrix[2, 1] * image[k, 1]
                        + matrix[2, 2] * image[k, 2]))


@numba.njit(cache=True, error_model="numpy")
def bond_lengths(position, particle_radius, i, j, bond_radius, intact, length, cell_matrix,
                 image):
    """bond_length of every intact bond from the positions, into length
    (nb,); in a periodic cell particle j at its image x_j + H image[b]
    (cell_matrix (3, 3) H, image (nb, 3) int64; (0, 3): no cell)."""
    periodic = image.shape[0] > 0
    for b in range(i.shape[0]):
        if intact[b]:
            p, q = i[b], j[b]
            xq = image_of(row(position, q), b, cell_matrix, image) if periodic else \
                row(position, q)
            rc = sub(xq, row(position, p))
            length[b] = bond_length(math.sqrt(dot(rc, rc)), particle_radius[p],
                                    particle_radius[q], bond_radius[b])


@numba.njit(cache=True, inline="always")
def motion(xp, xq, vp, vq, wp, wq, n_prev, dt, series=False):
    """One bond's kinematics over the step (the formulas of bond_kinematics),
    from its particles' positions and half-step velocities (tuples) and the
    previous unit normal. Returns (n, dist, dd_n, dd_t, dphi_n, dphi_t, w, q,
    ok): the current normal and centre distance, the four increments, T as
    the unit quaternion (w, q), and whether ``series`` was right. ``series``
    (a constant True): tan(a / 2) / (a / 2) by its series whatever a, and
    no half-turn branch in the frame's rotations, no branch and no libm call,
    so that a loop of it vectorises; the same bits as False where ``ok``:
    (a / 2)^2 < SERIES_LIMIT and neither rotation is a half turn."""
    rc = sub(xq, xp)
    disp = scale(dt, sub(vq, vp))
    mid = axpy(rc, -0.5, disp)
    phi = scale(0.5 * dt, add(wp, wq))
    wr = scale(dt, sub(wp, wq))
    dist = math.sqrt(dot(rc, rc))
    n = scale(1.0 / dist if dist < math.inf else math.nan, rc)  # overflow: non-finite
    a2 = dot(phi, phi)
    h = half_tan_series(0.25 * a2) if series else half_tan_ratio(a2)
    delta = axpy(disp, -h, vcross(phi, mid))
    m = scale(1.0 / math.sqrt(dot(mid, mid)), mid)
    sv = dot(m, delta)
    sw = dot(m, wr)
    wh, qh = onto(m, n, not series)
    dd_t = turn(wh, qh, axpy(delta, -sv, m))
    dphi_t = turn(wh, qh, axpy(wr, -sw, m))
    wm = 1.0 / math.sqrt(1.0 + 0.25 * h * h * a2)  # cos(a / 2) from tan(a / 2) = h a / 2
    qm = scale(0.5 * h * wm, phi)
    turned = turn(wm, qm, n_prev)
    wr_, qr = onto(turned, n, not series)
    w, q = compose(wr_, qr, wm, qm)
    ok = (0.25 * a2 < SERIES_LIMIT) & regular(dot(m, n)) & regular(dot(turned, n))
    return n, dist, scale(sv, n), dd_t, scale(sw, n), dphi_t, w, q, ok


@numba.njit(cache=True, error_model="numpy")
def bond_kinematics(position, velocity, angular_velocity, particle_radius, i, j, bond_radius,
                    intact, normal, length, frame_rotation, increment_normal,
                    increment_tangential, increment_twist, increment_bend, dt):
    """Per-bond kinematics of the step that led to the current positions (SPEC.md).

    position, velocity, angular_velocity : (n, 3) float64 [m, m/s, rad/s]; the
        velocities are the half-step ones that carried the particles over dt
    particle_radius : (n,) float64 [m]
    i, j : (nb,) int64; bond_radius : (nb,) float64 [m]; intact : (nb,) bool
    normal : (nb, 3) float64, in: the unit normal at the previous update,
        out: the current one
    length : (nb,) float64 [m], out: L_b
    frame_rotation : (nb, 3, 3) float64, out: T
    increment_normal, increment_tangential : (nb, 3) float64 [m], out
    increment_twist, increment_bend : (nb, 3) float64 [rad], out
    dt : float [s], the span of the motion (0 at the first state)

    SPEC's increments, v_rel dt with v_rel = v_j - v_i - (w_i + w_j) x r_c / 2
    and w_rel dt, are evaluated in the middle of the step, where the
    half-step velocities acted: with D = (v_j - v_i) dt the relative
    displacement of the centres over the step and r_m = r_c - D / 2 the
    mid-step centre vector,

        delta = D - g x r_m,   g = (2 tan(a / 2) / a) phi,   phi = (w_i + w_j) dt / 2,

    a = |phi| (g is phi to O(a^3): the Cayley form, which makes delta vanish
    exactly for a rigid rotation of the pair by phi, whose chord is
    D = g x r_m; a pure bending by opposite spins gives delta = 0 as in the
    continuous law). delta and w_rel dt are split into normal and tangential
    parts about the mid-step normal r_m / |r_m|, then turned with the bond
    onto the current normal n. (Splitting about the end-of-step normal
    instead stretches a bond turning by theta per step by |r_c| theta^2 / 2
    each step: a first-order drift.)

    T is the rotation by the two spheres' mean rotation vector phi (a turn
    about n by the mean axial spin and a turn of the axis), followed by the
    Rodrigues rotation taking the normal so turned onto n: an exact rotation
    that takes the previous normal onto n and equals the rigid rotation of
    the pair when the motion is rigid. Broken bonds are skipped.
    """
    return periodic_bond_kinematics(
        position, velocity, angular_velocity, particle_radius, i, j, bond_radius, intact,
        np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((0, 3), dtype=np.int64), normal, length,
        frame_rotation, increment_normal, increment_tangential, increment_twist,
        increment_bend, dt)


@numba.njit(cache=True, error_model="numpy")
def periodic_bond_kinematics(position, velocity, angular_velocity, particle_radius, i, j,
                             bond_radius, intact, cell_matrix, cell_velocity, image, normal,
                             length, frame_rotation, increment_normal, increment_tangential,
                             increment_twist, increment_bend, dt):
    """:func:`bond_kinematics` in a periodic cell: particle j of bond b is
    taken at its image x_j + H image[b], moving at v_j + Hdot image[b].

    cell_matrix (3, 3) [m] H; cell_velocity (3, 3) [m/s] Hdot, the rate of
    H over the step (so that Hdot dt is the image's share of the motion);
    image (nb, 3) int64, or (0, 3): no cell (:func:`bond_kinematics`, which
    is this with an empty image); the other arrays as for
    :func:`bond_kinematics`.
    """
    periodic = image.shape[0] > 0
    for b in range(i.shape[0]):
        if not intact[b]:
            continue
        p, q = i[b], j[b]
        if periodic:
            xq = image_of(row(position, q), b, cell_matrix, image)
            vq = image_of(row(velocity, q), b, cell_velocity, image)
        else:
            xq, vq = row(position, q), row(velocity, q)
        _store(b, row(position, p), xq, row(velocity, p), vq, row(angular_velocity, p),
               row(angular_velocity, q), particle_radius[p], particle_radius[q], bond_radius,
               normal, length, frame_rotation, increment_normal, increment_tangential,
               increment_twist, increment_bend, dt)


@numba.njit(cache=True, inline="always")
def _store(b, xp, xq, vp, vq, wp, wq, rp, rq, bond_radius, normal, length, frame_rotation,
           increment_normal, increment_tangential, increment_twist, increment_bend, dt):
    """Bond b's kinematics (:func:`motion`) from its particles' state
    (tuples), into the work columns."""
    n, dist, dd_n, dd_t, dphi_n, dphi_t, w, quat, _ = motion(xp, xq, vp, vq, wp, wq,
                                                             row(normal, b), dt)
    length[b] = bond_length(dist, rp, rq, bond_radius[b])
    put(normal, b, n)
    put(increment_normal, b, dd_n)
    put(increment_tangential, b, dd_t)
    put(increment_twist, b, dphi_n)
    put(increment_bend, b, dphi_t)
    T = matrix(w, quat)
    for r in range(3):
        for c in range(3):
            frame_rotation[b, r, c] = T[r][c]
