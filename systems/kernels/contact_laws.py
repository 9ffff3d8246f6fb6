"""Kernels of the unbonded contact laws (systems/contact_laws.py)."""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _impact_acc(x, u, gamma, a, b):
    """x'' of the dimensionless impact, the contact force clamped at >= 0
    (at x = 0 the linear dashpot already acts: its force jumps on at impact)."""
    if x < 0.0:
        return 0.0
    return min(0.0, -(x**a) - gamma * x**b * u)


@numba.njit(cache=True)
def impact_restitution(gamma, a):
    """Coefficient of restitution of the dimensionless impact

        x'' = -x^a - gamma x^((a - 1) / 2) x',  x(0) = 0, x'(0) = 1,

    the model of a spring force K d^a with a dashpot gamma / sqrt(a)
    sqrt(m S), S = dF/dd the contact stiffness (Hertz a = 3/2, linear a = 1),
    whose restitution is independent of the impact velocity. The force is
    clamped at zero (no attraction), so the spheres part when it vanishes.
    Classical RK4 with about 1/30000 of the undamped contact duration per
    step, and 100 times finer while x < 1e-3, where the Hertz dashpot's
    x^(1/4) is singular: the restitution is good to about 1e-9.
    """
    b = 0.5 * (a - 1.0)
    x, u = 0.0, 1.0
    for _ in range(10_000_000):
        h = 1e-6 if x < 1e-3 else 1e-4
        k1x, k1u = u, _impact_acc(x, u, gamma, a, b)
        k2x = u + 0.5 * h * k1u
        k2u = _impact_acc(x + 0.5 * h * k1x, k2x, gamma, a, b)
        k3x = u + 0.5 * h * k2u
        k3u = _impact_acc(x + 0.5 * h * k2x, k3x, gamma, a, b)
        k4x = u + h * k3u
        k4u = _impact_acc(x + h * k3x, k4x, gamma, a, b)
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
        u += h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
        if u < 0.0 and (x < 0.0 or _impact_acc(x, u, gamma, a, b) == 0.0):
            return -u
    return -u


@numba.njit(cache=True)
def impact_damping(restitution, a):
    """The gamma of :func:`impact_restitution` that gives ``restitution``
    (bisection; restitution decreases monotonically with gamma)."""
    if restitution >= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0
    while impact_restitution(hi, a) > restitution:
        hi *= 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if impact_restitution(mid, a) > restitution:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@numba.njit(cache=True, inline="always")
def _normal_law(overlap, r_eff, kind, stiffness):
    """(elastic force [N], contact stiffness dF/d overlap [N/m]).
    Hertz: K = 4/3 E* sqrt(R*), F = K d^1.5; linear: F = k d."""
    if kind == 0:
        root = math.sqrt(r_eff * overlap)
        return 4.0 / 3.0 * stiffness * root * overlap, 2.0 * stiffness * root
    return stiffness * overlap, stiffness


@numba.njit(cache=True, inline="always")
def _tangential_stiffness(overlap, r_eff, kind, stiffness):
    """Mindlin: 8 G* sqrt(R* d); linear: k_t."""
    if kind == 0:
        return 8.0 * stiffness * math.sqrt(r_eff * overlap)
    return stiffness


@numba.njit(cache=True)
def contact_pair(n, overlap, v_rel, w_i, w_j, lever_i, lever_j, m_eff, r_eff, spring, dt,
                 kind, k_n, k_t, damping, friction, rolling, out_force, out_torque_i,
                 out_torque_j, scratch):
    """One contact: the force on sphere i and the torques on both.

    n : (3,) unit normal from i to j; overlap > 0 [m]
    v_rel : (3,) velocity of j's contact point relative to i's [m/s]
    w_i, w_j : (3,) angular velocities [rad/s]; lever_i, lever_j [m]: centre
        to contact point distances; m_eff [kg], r_eff [m]: reduced mass, radius
    spring : (3,) tangential spring force on i [N], updated (history)
    dt : motion span of the step [s]; kind : 0 Hertz-Mindlin, 1 linear
    k_n, k_t : E*, G* [Pa] (Hertz) or spring constants [N/m] (linear)
    damping : gamma / sqrt(a) of impact_damping; friction, rolling : coefficients
    out_force (3,), out_torque_i (3,), out_torque_j (3,) are written;
    scratch : (4, 3) float64 work space (no allocation per contact).
    """
    elastic, s_n = _normal_law(overlap, r_eff, kind, k_n)
    vn = v_rel[0] * n[0] + v_rel[1] * n[1] + v_rel[2] * n[2]
    # approaching (vn < 0) adds to the repulsion; never attract
    f_n = max(0.0, elastic - damping * math.sqrt(m_eff * s_n) * vn)
    s_t = _tangential_stiffness(overlap, r_eff, kind, k_t)
    eta_t = damping * math.sqrt(m_eff * s_t)
    # keep the history in the current tangent plane, at its length
    old = math.sqrt(spring[0] ** 2 + spring[1] ** 2 + spring[2] ** 2)
    sn = spring[0] * n[0] + spring[1] * n[1] + spring[2] * n[2]
    for d in range(3):
        spring[d] -= sn * n[d]
    new = math.sqrt(spring[0] ** 2 + spring[1] ** 2 + spring[2] ** 2)
    if new > 0.0:
        for d in range(3):
            spring[d] *= old / new
    vt, ft, nxf, wr = scratch[0], scratch[1], scratch[2], scratch[3]
    for d in range(3):
        vt[d] = v_rel[d] - vn * n[d]
        spring[d] += s_t * vt[d] * dt
    size = math.sqrt(spring[0] ** 2 + spring[1] ** 2 + spring[2] ** 2)
    limit = friction * f_n
    if size > limit:  # sliding: the spring carries the Coulomb force, no dashpot
        scale = limit / size if size > 0.0 else 0.0
        for d in range(3):
            spring[d] *= scale
            ft[d] = spring[d]
    else:
        for d in range(3):
            ft[d] = spring[d] + eta_t * vt[d]
    for d in range(3):
        out_force[d] = -f_n * n[d] + ft[d]
    # torques of the tangential force at the contact point: i's arm is
    # lever_i n, j's is -lever_j n and j feels -ft
    nxf[0] = n[1] * ft[2] - n[2] * ft[1]
    nxf[1] = n[2] * ft[0] - n[0] * ft[2]
    nxf[2] = n[0] * ft[1] - n[1] * ft[0]
    for d in range(3):
        out_torque_i[d] = lever_i * nxf[d]
        out_torque_j[d] = lever_j * nxf[d]
    if rolling > 0.0:  # constant directional rolling resistance, as MUSEN
        for d in range(3):
            wr[d] = w_i[d] - w_j[d]
        size = math.sqrt(wr[0] ** 2 + wr[1] ** 2 + wr[2] ** 2)
        if size > 0.0:
            for d in range(3):
                out_torque_i[d] -= rolling * f_n * lever_i * wr[d] / size
                out_torque_j[d] += rolling * f_n * lever_j * wr[d] / size


@numba.njit(cache=True)
def particle_contacts(position, velocity, angular_velocity, radius, mass, i, j, bond, intact,
                      image, matrix, cell_velocity, spring, overlap, pair_force, force, torque,
                      dt, kind, k_n, k_t, damping, friction, rolling):
    """All particle-particle contacts of the list; loads added to the particles.

    position, velocity, angular_velocity : (n, 3) float64 [m, m/s, rad/s]
    radius, mass : (n,) float64 [m, kg]
    i, j : (nc,) int64 pairs
    bond, intact : (nc,) int64 the bond joining each pair (-1: none) and
        (nb,) bool the bonds' intact flags: a pair whose bond is intact is
        masked (no force; its overlap, spring and force are 0); (0,) both:
        no pair is masked
    image : (nc, 3) int64, or (0, 3) outside a periodic cell: particle j is
        taken at its image x_j + H image, moving at v_j + Hdot image
        (matrix (3, 3) [m] H and cell_velocity (3, 3) [m/s] Hdot of the
        cell; unused for (0, 3))
    spring : (nc, 3) [N] history, updated
    overlap : (nc,) [m], out; pair_force : (nc, 3) [N], out: force on i
    force, torque : (n, 3) [N, N m], += ; dt : motion span [s]
    kind, k_n, k_t, damping, friction, rolling : the law (see contact_pair)
    Serial: race-free and deterministic.
    """
    n = np.empty(3)
    v_rel = np.empty(3)
    f = np.empty(3)
    t_i = np.empty(3)
    t_j = np.empty(3)
    scratch = np.empty((4, 3))
    vq = np.empty(3)
    periodic = image.shape[0] > 0
    masked = bond.shape[0] > 0
    for c in range(i.shape[0]):
        if masked and bond[c] >= 0 and intact[bond[c]]:
            overlap[c] = 0.0
            spring[c] = 0.0
            pair_force[c] = 0.0
            continue
        p, q = i[c], j[c]
        d2 = 0.0
        for d in range(3):
            vq[d] = velocity[q, d]
            if periodic:
                n[d] = position[q, d] + (matrix[d, 0] * image[c, 0] + matrix[d, 1] * image[c, 1]
                                         + matrix[d, 2] * image[c, 2]) - position[p, d]
                vq[d] += (cell_velocity[d, 0] * image[c, 0] + cell_velocity[d, 1] * image[c, 1]
                          + cell_velocity[d, 2] * image[c, 2])
            else:
                n[d] = position[q, d] - position[p, d]
            d2 += n[d] * n[d]
        dist = math.sqrt(d2)
        delta = radius[p] + radius[q] - dist
        overlap[c] = delta
        if delta <= 0.0:
            spring[c] = 0.0
            pair_force[c] = 0.0
            continue
        for d in range(3):
            n[d] /= dist
        lp, lq = radius[p] - 0.5 * delta, radius[q] - 0.5 * delta
        _contact_velocity(vq, angular_velocity[q], -lq, velocity[p],
                          angular_velocity[p], lp, n, v_rel)
        contact_pair(n, delta, v_rel, angular_velocity[p], angular_velocity[q], lp, lq,
                     mass[p] * mass[q] / (mass[p] + mass[q]),
                     radius[p] * radius[q] / (radius[p] + radius[q]), spring[c], dt, kind,
                     k_n, k_t, damping, friction, rolling, f, t_i, t_j, scratch)
        for d in range(3):
            pair_force[c, d] = f[d]
            force[p, d] += f[d]
            force[q, d] -= f[d]
            torque[p, d] += t_i[d]
            torque[q, d] += t_j[d]


@numba.njit(cache=True, inline="always")
def _contact_velocity(v_a, w_a, lever_a, v_b, w_b, lever_b, n, out):
    """out = (v_a + w_a x (lever_a n)) - (v_b + w_b x (lever_b n))."""
    out[0] = (v_a[0] + lever_a * (w_a[1] * n[2] - w_a[2] * n[1])
              - v_b[0] - lever_b * (w_b[1] * n[2] - w_b[2] * n[1]))
    out[1] = (v_a[1] + lever_a * (w_a[2] * n[0] - w_a[0] * n[2])
              - v_b[1] - lever_b * (w_b[2] * n[0] - w_b[0] * n[2]))
    out[2] = (v_a[2] + lever_a * (w_a[0] * n[1] - w_a[1] * n[0])
              - v_b[2] - lever_b * (w_b[0] * n[1] - w_b[1] * n[0]))


@numba.njit(cache=True)
def wall_contacts(position, velocity, angular_velocity, radius, mass, point, normal,
                  wall_velocity, wall, particle, spring, overlap, pair_force, force, torque,
                  wall_force, dt, kind, k_n, k_t, damping, friction, rolling):
    """All particle-wall contacts of the list (the wall is rigid, of infinite
    mass, and of the particles' material: R* = r, m* = m).

    point, normal, wall_velocity : (nw, 3) [m, 1, m/s]
    wall, particle : (nc,) int64; spring (nc, 3) [N], updated; overlap (nc,)
    [m] and pair_force (nc, 3) [N] (on the particle), out
    force, torque : (n, 3), += ; wall_force : (nw, 3) [N], += the reaction
    Other arguments as for particle_contacts.
    """
    n = np.empty(3)
    v_rel = np.empty(3)
    f = np.empty(3)
    t_i = np.empty(3)
    t_j = np.empty(3)
    still = np.zeros(3)
    scratch = np.empty((4, 3))
    for c in range(wall.shape[0]):
        w, p = wall[c], particle[c]
        h = 0.0
        for d in range(3):
            h += (position[p, d] - point[w, d]) * normal[w, d]
        delta = radius[p] - h
        overlap[c] = delta
        if delta <= 0.0:
            spring[c] = 0.0
            pair_force[c] = 0.0
            continue
        for d in range(3):
            n[d] = -normal[w, d]  # from the particle towards the wall
        lp = radius[p] - 0.5 * delta
        _contact_velocity(wall_velocity[w], still, 0.0, velocity[p], angular_velocity[p], lp,
                          n, v_rel)
        contact_pair(n, delta, v_rel, angular_velocity[p], still, lp, 0.0, mass[p], radius[p],
                     spring[c], dt, kind, k_n, k_t, damping, friction, rolling, f, t_i, t_j,
                     scratch)
        for d in range(3):
            pair_force[c, d] = f[d]
            force[p, d] += f[d]
            torque[p, d] += t_i[d]
            wall_force[w, d] -= f[d]


@numba.njit(cache=True)
def contact_step(step, time, dt, last_dt, position, velocity, angular_velocity, radius, mass, i,
                 j, bond, intact, image, matrix, cell_velocity, spring, overlap, pair_force, force, torque,
                 walls, point, normal, wall_velocity, wall, particle, wall_spring, wall_overlap,
                 wall_pair_force, wall_force, kind, k_n, k_t, damping, friction, rolling):
    """The compiled step of ContactForce without meshes: :func:`particle_contacts`,
    then with ``walls`` :func:`wall_contacts` (the arguments of both, in order)."""
    particle_contacts(position, velocity, angular_velocity, radius, mass, i, j, bond, intact,
                      image, matrix, cell_velocity, spring, overlap, pair_force, force, torque,
                      last_dt, kind, k_n, k_t, damping, friction, rolling)
    if walls:
        wall_contacts(position, velocity, angular_velocity, radius, mass, point, normal,
                      wall_velocity, wall, particle, wall_spring, wall_overlap, wall_pair_force,
                      force, torque, wall_force, last_dt, kind, k_n, k_t, damping, friction,
                      rolling)
    return -1
