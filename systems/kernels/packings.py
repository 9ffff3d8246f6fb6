"""Kernels of studies/packings.py: region geometry and the relaxation of
overlapping spheres."""

import math

import numba
import numpy as np

#: Region kinds, and the layout of each kind's ``shape`` array [m]:
#: BOX (lo_x, lo_y, lo_z, hi_x, hi_y, hi_z); SPHERE (c_x, c_y, c_z, R);
#: CYLINDER (c_x, c_y, c_z, u_x, u_y, u_z, R, h), c the centre, u the unit axis.
BOX, SPHERE, CYLINDER = 0, 1, 2

#: Status codes of :func:`fire_relax`.
CONVERGED, REBUILD, STEP_LIMIT = 0, 1, 2

# FIRE (Bitzek et al., PRL 97, 170201, 2006) in its 2.0 form (Guenole et al.,
# Comput. Mater. Sci. 175, 109584, 2020), with unit masses and unit contact
# stiffness, so time is dimensionless and these hold for any length scale.
# DT_MAX is below the explicit stability limit 2 / sqrt(2 z) for up to z = 12
# contacts (equal spheres' kissing number); FIRE's step cutback copes with more.
_N_DELAY, _F_INC, _F_DEC, _ALPHA_0, _F_ALPHA = 5, 1.1, 0.5, 0.1, 0.99
_DT_MAX, _DT_MIN = 0.3, 1e-3
#: Initial FIRE state: time step, mixing coefficient, steps since the power was <= 0.
FIRE_START = (0.1, _ALPHA_0, 0.0)


@numba.njit(cache=True, inline="always")
def _beyond(v, lo, hi):
    """v - clip(v, lo, hi), nonzero whenever lo > hi."""
    if v < lo:
        return v - lo
    if v > hi:
        return v - hi
    return 0.0


@numba.njit(cache=True)
def outward(kind, shape, x0, x1, x2, r, push):
    """How far a sphere reaches outside a region.

    kind : int, BOX, SPHERE or CYLINDER; shape : float64 array [m] (see above)
    x0, x1, x2 : float [m], the centre x; r : float [m], the radius
    push : (3,) float64 [m], output: x - P(x), P(x) the nearest centre at which
        the sphere lies fully inside (zero when it does; the admissible set is
        convex, so this is the gradient of half its squared distance)

    Returns |x - P(x)| [m], or a positive value with ``push`` zero when no
    centre admits the sphere and x sits on the admissible set's degenerate core.
    """
    for d in range(3):
        push[d] = 0.0
    if kind == BOX:
        push[0] = _beyond(x0, shape[0] + r, shape[3] - r)
        push[1] = _beyond(x1, shape[1] + r, shape[4] - r)
        push[2] = _beyond(x2, shape[2] + r, shape[5] - r)
        return math.sqrt(push[0] * push[0] + push[1] * push[1] + push[2] * push[2])
    if kind == SPHERE:
        e0, e1, e2 = x0 - shape[0], x1 - shape[1], x2 - shape[2]
        dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        reach = shape[3] - r
        if dist <= reach:
            return 0.0
        if dist > 0.0:
            f = 1.0 - reach / dist
            push[0], push[1], push[2] = f * e0, f * e1, f * e2
        return dist - reach
    # CYLINDER
    e0, e1, e2 = x0 - shape[0], x1 - shape[1], x2 - shape[2]
    u0, u1, u2 = shape[3], shape[4], shape[5]
    a = e0 * u0 + e1 * u1 + e2 * u2
    half = 0.5 * shape[7] - r
    da = 0.0
    if a > half:
        da = a - half
    elif a < -half:
        da = a + half
    p0, p1, p2 = e0 - a * u0, e1 - a * u1, e2 - a * u2
    rho = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2)
    reach = shape[6] - r
    dr = 0.0
    if rho > reach:
        dr = rho - reach
        if rho > 0.0:
            f = dr / rho
            push[0], push[1], push[2] = f * p0, f * p1, f * p2
    push[0] += da * u0
    push[1] += da * u1
    push[2] += da * u2
    return math.sqrt(da * da + dr * dr)


@numba.njit(cache=True)
def region_excess(kind, shape, position, radius, out):
    """:func:`outward`'s distance for every sphere.

    position : (n, 3) float64 [m]; radius : (n,) float64 [m]
    out : (n,) float64 [m], output: how far each sphere reaches outside (0: inside)
    """
    push = np.empty(3)
    for p in range(position.shape[0]):
        out[p] = outward(kind, shape, position[p, 0], position[p, 1], position[p, 2], radius[p],
                         push)


@numba.njit(cache=True)
def fire_relax(position, velocity, radius, pairs, reference, kind, shape, margin, skin,
               tolerance, fire, max_steps):
    """Minimise the overlap energy of spheres in a region with FIRE 2.0.

    E = sum over pairs of (r_p + r_q - |x_q - x_p|)_+^2 / 2 + sum over spheres of
    |x_p - P_p(x_p)|^2 / 2, P_p the projection onto the centres at which a
    sphere of radius r_p + margin lies inside the region (:func:`outward`).
    Stops as soon as every pair overlap and every wall excess is below
    ``tolerance``: the spheres then overlap by less than ``tolerance`` and lie
    inside the region if ``margin >= tolerance``.

    position : (n, 3) float64 [m], updated in place
    velocity : (n, 3) float64 [m per unit time], FIRE velocities, updated in place
    radius : (n,) float64 [m]
    pairs : (npairs, 2) int64, every pair whose surface gap was at most ``skin``
        at ``reference``
    reference : (n, 3) float64 [m], the positions ``pairs`` were found at
    kind, shape : the region, as for :func:`outward`
    margin, skin, tolerance : float [m]
    fire : (3,) float64, FIRE state (time step, mixing coefficient, steps since
        the power was <= 0; start from FIRE_START), updated in place
    max_steps : int

    Returns (status, steps, worst): CONVERGED; REBUILD when a sphere has moved
    more than skin / 2 from ``reference`` (``pairs`` may then miss a contact:
    find them again and call again); STEP_LIMIT after ``max_steps`` steps. worst
    [m] is the largest overlap or wall excess at the last force evaluation.
    """
    n = position.shape[0]
    force = np.empty((n, 3))
    push = np.empty(3)
    limit = (0.5 * skin) ** 2
    dt, alpha, positive = fire[0], fire[1], fire[2]
    worst = np.inf
    status = STEP_LIMIT
    steps = 0
    while steps < max_steps:
        moved = False
        for p in range(n):
            s = 0.0
            for d in range(3):
                e = position[p, d] - reference[p, d]
                s += e * e
            if s > limit:
                moved = True
                break
        if moved:
            status = REBUILD
            break
        force[:] = 0.0
        worst = 0.0
        for b in range(pairs.shape[0]):
            p, q = pairs[b, 0], pairs[b, 1]
            e0 = position[q, 0] - position[p, 0]
            e1 = position[q, 1] - position[p, 1]
            e2 = position[q, 2] - position[p, 2]
            dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            overlap = radius[p] + radius[q] - dist
            if overlap > 0.0:
                worst = max(worst, overlap)
                if dist > 0.0:
                    e0, e1, e2 = e0 / dist, e1 / dist, e2 / dist
                else:  # coincident centres: any fixed direction separates them
                    e0, e1, e2 = 1.0, 0.0, 0.0
                force[p, 0] -= overlap * e0
                force[p, 1] -= overlap * e1
                force[p, 2] -= overlap * e2
                force[q, 0] += overlap * e0
                force[q, 1] += overlap * e1
                force[q, 2] += overlap * e2
        for p in range(n):
            excess = outward(kind, shape, position[p, 0], position[p, 1], position[p, 2],
                             radius[p] + margin, push)
            worst = max(worst, excess)
            for d in range(3):
                force[p, d] -= push[d]
        if worst < tolerance:
            status = CONVERGED
            break
        power = 0.0
        for p in range(n):
            for d in range(3):
                power += force[p, d] * velocity[p, d]
        if power > 0.0:
            positive += 1.0
            if positive > _N_DELAY:
                dt = min(dt * _F_INC, _DT_MAX)
                alpha *= _F_ALPHA
        else:
            positive = 0.0
            dt = max(dt * _F_DEC, _DT_MIN)
            alpha = _ALPHA_0
            for p in range(n):
                for d in range(3):
                    position[p, d] -= 0.5 * dt * velocity[p, d]
                    velocity[p, d] = 0.0
        v2 = 0.0
        f2 = 0.0
        for p in range(n):
            for d in range(3):
                velocity[p, d] += dt * force[p, d]
                v2 += velocity[p, d] * velocity[p, d]
                f2 += force[p, d] * force[p, d]
        mix = alpha * math.sqrt(v2 / f2) if f2 > 0.0 else 0.0
        for p in range(n):
            for d in range(3):
                velocity[p, d] = (1.0 - alpha) * velocity[p, d] + mix * force[p, d]
                position[p, d] += dt * velocity[p, d]
        steps += 1
    fire[0], fire[1], fire[2] = dt, alpha, positive
    return status, steps, worst
