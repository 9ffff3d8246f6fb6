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


@numba.njit(cache=True, inline="always")
def contact_loads(n0, n1, n2, overlap, v0, v1, v2, wi0, wi1, wi2, wj0, wj1, wj2, lever_i,
                  lever_j, m_eff, r_eff, sp0, sp1, sp2, dt, kind, k_n, k_t, damping, friction,
                  rolling):
    """One contact, in scalars (the law of :func:`contact_pair`, whose
    arguments these are, 3-vectors by component): returns the force on
    sphere i, the torques on i and on j and the updated tangential spring,
    each a 3-tuple. Scalars throughout: a contact costs half of what it
    costs through (3,) arrays, with the same operations in the same order
    (the same bits)."""
    elastic, s_n = _normal_law(overlap, r_eff, kind, k_n)
    vn = v0 * n0 + v1 * n1 + v2 * n2
    # approaching (vn < 0) adds to the repulsion; never attract
    f_n = max(0.0, elastic - damping * math.sqrt(m_eff * s_n) * vn)
    s_t = _tangential_stiffness(overlap, r_eff, kind, k_t)
    eta_t = damping * math.sqrt(m_eff * s_t)
    # keep the history in the current tangent plane, at its length
    old = math.sqrt(sp0 ** 2 + sp1 ** 2 + sp2 ** 2)
    sn = sp0 * n0 + sp1 * n1 + sp2 * n2
    sp0 -= sn * n0
    sp1 -= sn * n1
    sp2 -= sn * n2
    new = math.sqrt(sp0 ** 2 + sp1 ** 2 + sp2 ** 2)
    if new > 0.0:
        sp0 *= old / new
        sp1 *= old / new
        sp2 *= old / new
    vt0, vt1, vt2 = v0 - vn * n0, v1 - vn * n1, v2 - vn * n2
    sp0 += s_t * vt0 * dt
    sp1 += s_t * vt1 * dt
    sp2 += s_t * vt2 * dt
    size = math.sqrt(sp0 ** 2 + sp1 ** 2 + sp2 ** 2)
    limit = friction * f_n
    if size > limit:  # sliding: the spring carries the Coulomb force, no dashpot
        scale = limit / size if size > 0.0 else 0.0
        sp0 *= scale
        sp1 *= scale
        sp2 *= scale
        ft0, ft1, ft2 = sp0, sp1, sp2
    else:
        ft0, ft1, ft2 = sp0 + eta_t * vt0, sp1 + eta_t * vt1, sp2 + eta_t * vt2
    f0, f1, f2 = -f_n * n0 + ft0, -f_n * n1 + ft1, -f_n * n2 + ft2
    # torques of the tangential force at the contact point: i's arm is
    # lever_i n, j's is -lever_j n and j feels -ft
    x0 = n1 * ft2 - n2 * ft1
    x1 = n2 * ft0 - n0 * ft2
    x2 = n0 * ft1 - n1 * ft0
    ti0, ti1, ti2 = lever_i * x0, lever_i * x1, lever_i * x2
    tj0, tj1, tj2 = lever_j * x0, lever_j * x1, lever_j * x2
    if rolling > 0.0:  # constant directional rolling resistance, as MUSEN
        wr0, wr1, wr2 = wi0 - wj0, wi1 - wj1, wi2 - wj2
        size = math.sqrt(wr0 ** 2 + wr1 ** 2 + wr2 ** 2)
        if size > 0.0:
            ti0 -= rolling * f_n * lever_i * wr0 / size
            ti1 -= rolling * f_n * lever_i * wr1 / size
            ti2 -= rolling * f_n * lever_i * wr2 / size
            tj0 += rolling * f_n * lever_j * wr0 / size
            tj1 += rolling * f_n * lever_j * wr1 / size
            tj2 += rolling * f_n * lever_j * wr2 / size
    return (f0, f1, f2), (ti0, ti1, ti2), (tj0, tj1, tj2), (sp0, sp1, sp2)


@numba.njit(cache=True)
def contact_pair(n, overlap, v_rel, w_i, w_j, lever_i, lever_j, m_eff, r_eff, spring, dt,
                 kind, k_n, k_t, damping, friction, rolling, out_force, out_torque_i,
                 out_torque_j):
    """One contact: the force on sphere i and the torques on both.

    n : (3,) unit normal from i to j; overlap > 0 [m]
    v_rel : (3,) velocity of j's contact point relative to i's [m/s]
    w_i, w_j : (3,) angular velocities [rad/s]; lever_i, lever_j [m]: centre
        to contact point distances; m_eff [kg], r_eff [m]: reduced mass, radius
    spring : (3,) tangential spring force on i [N], updated (history)
    dt : motion span of the step [s]; kind : 0 Hertz-Mindlin, 1 linear
    k_n, k_t : E*, G* [Pa] (Hertz) or spring constants [N/m] (linear)
    damping : gamma / sqrt(a) of impact_damping; friction, rolling : coefficients
    out_force (3,), out_torque_i (3,), out_torque_j (3,) are written.

    The law (:func:`contact_loads`): F_n = max(0, K d^a + damping sqrt(m* S_n)
    (-v_n)); the tangential spring turned into the tangent plane at its
    length, then += S_t v_t dt; sliding when |spring| > friction F_n (the
    spring cut to the Coulomb force, no dashpot), else F_t = spring +
    damping sqrt(m* S_t) v_t; the torques of F_t at the levers; with
    ``rolling`` MUSEN's constant directional rolling resistance.
    """
    f, t_i, t_j, sp = contact_loads(
        n[0], n[1], n[2], overlap, v_rel[0], v_rel[1], v_rel[2], w_i[0], w_i[1], w_i[2],
        w_j[0], w_j[1], w_j[2], lever_i, lever_j, m_eff, r_eff, spring[0], spring[1],
        spring[2], dt, kind, k_n, k_t, damping, friction, rolling)
    for d in range(3):
        spring[d] = sp[d]
        out_force[d] = f[d]
        out_torque_i[d] = t_i[d]
        out_torque_j[d] = t_j[d]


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
    Serial: race-free and deterministic. In scalars (contact_velocity,
    contact_loads: the arithmetic of _contact_velocity and contact_pair).
    """
    periodic = image.shape[0] > 0
    masked = bond.shape[0] > 0
    for c in range(i.shape[0]):
        if masked and bond[c] >= 0 and intact[bond[c]]:
            overlap[c] = 0.0
            spring[c] = 0.0
            pair_force[c] = 0.0
            continue
        p, q = i[c], j[c]
        vq0, vq1, vq2 = velocity[q, 0], velocity[q, 1], velocity[q, 2]
        if periodic:  # particle j at its image x_j + H k, moving at v_j + Hdot k
            k0, k1, k2 = image[c, 0], image[c, 1], image[c, 2]
            a0 = position[q, 0] + _shift(matrix, 0, k0, k1, k2) - position[p, 0]
            a1 = position[q, 1] + _shift(matrix, 1, k0, k1, k2) - position[p, 1]
            a2 = position[q, 2] + _shift(matrix, 2, k0, k1, k2) - position[p, 2]
            vq0 += _shift(cell_velocity, 0, k0, k1, k2)
            vq1 += _shift(cell_velocity, 1, k0, k1, k2)
            vq2 += _shift(cell_velocity, 2, k0, k1, k2)
        else:
            a0 = position[q, 0] - position[p, 0]
            a1 = position[q, 1] - position[p, 1]
            a2 = position[q, 2] - position[p, 2]
        d2 = 0.0  # in the order of the sum over d
        d2 += a0 * a0
        d2 += a1 * a1
        d2 += a2 * a2
        dist = math.sqrt(d2)
        delta = radius[p] + radius[q] - dist
        overlap[c] = delta
        if delta <= 0.0:
            spring[c] = 0.0
            pair_force[c] = 0.0
            continue
        n0, n1, n2 = a0 / dist, a1 / dist, a2 / dist
        lp, lq = radius[p] - 0.5 * delta, radius[q] - 0.5 * delta
        wq0, wq1, wq2 = angular_velocity[q, 0], angular_velocity[q, 1], angular_velocity[q, 2]
        wp0, wp1, wp2 = angular_velocity[p, 0], angular_velocity[p, 1], angular_velocity[p, 2]
        # j's contact point relative to i's
        r0, r1, r2 = contact_velocity(vq0, vq1, vq2, wq0, wq1, wq2, -lq, velocity[p, 0],
                                      velocity[p, 1], velocity[p, 2], wp0, wp1, wp2, lp, n0, n1,
                                      n2)
        f, ti, tj, sp = contact_loads(n0, n1, n2, delta, r0, r1, r2, wp0, wp1, wp2, wq0, wq1, wq2,
                                      lp, lq,
                                      mass[p] * mass[q] / (mass[p] + mass[q]),
                                      radius[p] * radius[q] / (radius[p] + radius[q]),
                                      spring[c, 0], spring[c, 1], spring[c, 2], dt, kind, k_n,
                                      k_t, damping, friction, rolling)
        for d in range(3):
            spring[c, d] = sp[d]
            pair_force[c, d] = f[d]
            force[p, d] += f[d]
            force[q, d] -= f[d]
            torque[p, d] += ti[d]
            torque[q, d] += tj[d]


@numba.njit(cache=True, inline="always")
def _shift(matrix, d, k0, k1, k2):
    """Component d of matrix @ (k0, k1, k2), summed as the periodic kernels do."""
    return matrix[d, 0] * k0 + matrix[d, 1] * k1 + matrix[d, 2] * k2


@numba.njit(cache=True, inline="always")
def contact_velocity(va0, va1, va2, wa0, wa1, wa2, lever_a, vb0, vb1, vb2, wb0, wb1, wb2,
                     lever_b, n0, n1, n2):
    """(v_a + w_a x (lever_a n)) - (v_b + w_b x (lever_b n)), in scalars: a 3-tuple."""
    return ((va0 + lever_a * (wa1 * n2 - wa2 * n1) - vb0 - lever_b * (wb1 * n2 - wb2 * n1)),
            (va1 + lever_a * (wa2 * n0 - wa0 * n2) - vb1 - lever_b * (wb2 * n0 - wb0 * n2)),
            (va2 + lever_a * (wa0 * n1 - wa1 * n0) - vb2 - lever_b * (wb0 * n1 - wb1 * n0)))


@numba.njit(cache=True, inline="always")
def _contact_velocity(v_a, w_a, lever_a, v_b, w_b, lever_b, n, out):
    """out = (v_a + w_a x (lever_a n)) - (v_b + w_b x (lever_b n)) (:func:`contact_velocity`
    of (3,) arrays)."""
    out[0], out[1], out[2] = contact_velocity(v_a[0], v_a[1], v_a[2], w_a[0], w_a[1], w_a[2],
                                              lever_a, v_b[0], v_b[1], v_b[2], w_b[0], w_b[1],
                                              w_b[2], lever_b, n[0], n[1], n[2])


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
                     spring[c], dt, kind, k_n, k_t, damping, friction, rolling, f, t_i, t_j)
        for d in range(3):
            pair_force[c, d] = f[d]
            force[p, d] += f[d]
            torque[p, d] += t_i[d]
            wall_force[w, d] -= f[d]


@numba.njit(cache=True)
def contact_step(step, time, dt, last_dt, position, velocity, angular_velocity, radius, mass, i,
                 j, bond, intact, image, matrix, cell_velocity, spring, overlap, pair_force, force,
                 torque, walls, point, normal, wall_velocity, wall, particle, wall_spring,
                 wall_overlap, wall_pair_force, wall_force, kind, k_n, k_t, damping, friction,
                 rolling):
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
