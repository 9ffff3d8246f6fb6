"""Kernels of systems/periodic.py: the cell's motion, the image pairs of the
neighbour search, the bonds' loads across the boundary and the Love-Weber
stress."""

from __future__ import annotations

import math

import numba
import numpy as np

from viscobond.systems.kernels.bond_kinematics import image_of
from viscobond.systems.kernels.leapfrog import leapfrog_step
from viscobond.systems.kernels.neighbour_search import (_match, bonded_partners, cell_order,
                                                        grown, sort_rows)
from viscobond.systems.kernels.vector import add, row, sub


@numba.njit(cache=True)
def periodic_leapfrog_step(step, time, dt, last_dt, parallel, position, velocity,
                           angular_velocity, force, torque, mass, inertia, fixed_translation,
                           fixed_rotation, matrix, gradient, applied, cell_velocity):
    """PeriodicLeapfrog's compiled step: the homogeneous velocity change,
    :func:`systems.kernels.leapfrog.leapfrog_step`, then the cell's step.

    The particle arrays as for leapfrog_step; matrix (1, 3, 3) [m] H,
    updated to H + dt L H; gradient (1, 3, 3) [1/s] L, the cell's velocity
    gradient for the step; applied (1, 3, 3) [1/s] L_a, the gradient the
    velocities carry, set to L; cell_velocity (1, 3, 3) [m/s], out: L H (the
    old H), the rate of H over the step.

    With kick = (last_dt + dt) / 2, each free particle first gets

        v += kick L_a v + (L - L_a) x

    (the affine field's own acceleration d(L x)/dt = L v, and the jump of
    the field where L changed), then the kick of its force and the drift.
    A lattice moving affinely, x = F X, then keeps x_{n+1} = (I + dt L) x_n,
    the rule of H, to round-off (for a constant dt). Returns the first
    particle gone non-finite, or -1.
    """
    kick = 0.5 * (last_dt + dt)
    L = gradient[0]
    La = applied[0]
    moving = False
    for r in range(3):
        for c in range(3):
            if L[r, c] != 0.0 or La[r, c] != 0.0:
                moving = True
    if moving:
        dv = np.empty(3)
        for p in range(position.shape[0]):
            if fixed_translation[p]:
                continue
            for r in range(3):
                s = 0.0
                for c in range(3):
                    s += kick * La[r, c] * velocity[p, c] + (L[r, c] - La[r, c]) * position[p, c]
                dv[r] = s
            for r in range(3):
                velocity[p, r] += dv[r]
    status = leapfrog_step(step, time, dt, last_dt, parallel, position, velocity,
                           angular_velocity, force, torque, mass, inertia, fixed_translation,
                           fixed_rotation)
    H = matrix[0]
    rate = np.zeros((3, 3))
    for r in range(3):
        for c in range(3):
            s = 0.0
            for m in range(3):
                s += L[r, m] * H[m, c]
            rate[r, c] = s
    for r in range(3):
        for c in range(3):
            cell_velocity[0, r, c] = rate[r, c]
            H[r, c] += dt * rate[r, c]
            applied[0, r, c] = L[r, c]
    return status


@numba.njit(cache=True, error_model="numpy")
def love_weber(position, matrix, bond_i, bond_j, bond_image, intact, force_normal,
               force_tangential, contact_i, contact_j, contact_image, contact_force, out):
    """The Love-Weber mean stress of the cell, tension positive, into out
    (3, 3) [Pa]:

        sigma = (1 / V) sum_c f_c (x) l_c,    V = det H,

    over the intact bonds (f_c = F_n + F_t, the bond's action on particle
    i) and the contacts (f_c = contacts.force, on particle i), l_c = x_j +
    H image - x_i the branch vector of the pair (its minimum image).

    position (n, 3) [m]; matrix (3, 3) [m]; bond_i, bond_j (nb,) int64,
    bond_image (nb, 3) int64, intact (nb,) bool, force_normal,
    force_tangential (nb, 3) [N]; contact_i, contact_j (nc,) int64,
    contact_image (nc, 3) int64, contact_force (nc, 3) [N].
    """
    s = np.zeros((3, 3))
    for b in range(bond_i.shape[0]):
        if not intact[b]:
            continue
        lb = sub(image_of(row(position, bond_j[b]), b, matrix, bond_image),
                 row(position, bond_i[b]))
        f = add(row(force_normal, b), row(force_tangential, b))
        for r in range(3):
            for c in range(3):
                s[r, c] += f[r] * lb[c]
    for k in range(contact_i.shape[0]):
        lc = sub(image_of(row(position, contact_j[k]), k, matrix, contact_image),
                 row(position, contact_i[k]))
        f = row(contact_force, k)
        for r in range(3):
            for c in range(3):
                s[r, c] += f[r] * lc[c]
    volume = (matrix[0, 0] * (matrix[1, 1] * matrix[2, 2] - matrix[1, 2] * matrix[2, 1])
              - matrix[0, 1] * (matrix[1, 0] * matrix[2, 2] - matrix[1, 2] * matrix[2, 0])
              + matrix[0, 2] * (matrix[1, 0] * matrix[2, 1] - matrix[1, 1] * matrix[2, 0]))
    for r in range(3):
        for c in range(3):
            out[r, c] = s[r, c] / volume


@numba.njit(cache=True)
def inverse(h):
    """H^-1 of a 3x3 matrix by its cofactors (3, 3)."""
    c = np.empty((3, 3))
    for r in range(3):
        for k in range(3):
            r1, r2 = (r + 1) % 3, (r + 2) % 3
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            c[k, r] = h[r1, k1] * h[r2, k2] - h[r1, k2] * h[r2, k1]  # transposed: adjugate
    det = h[0, 0] * c[0, 0] + h[0, 1] * c[1, 0] + h[0, 2] * c[2, 0]
    for r in range(3):
        for k in range(3):
            c[r, k] /= det
    return c


@numba.njit(cache=True)
def _reduced_grid(position, radius, skin, matrix, periodic):
    """The cell list of :func:`build_periodic_pairs` in reduced coordinates.

    Returns (k, cell_of, dims, start, order): each particle's wrap (n, 3)
    int64 (its unwrapped position is the wrapped one plus H k), its cell
    (3, n) int64, the grid's dimensions (3,), and the particles sorted by
    cell (``order``, ``start[c]:start[c + 1]`` the slice of cell c).
    """
    n = position.shape[0]
    inv = inverse(matrix)
    rmax = radius[0]
    for p in range(n):
        rmax = max(rmax, radius[p])
    reach = 2.0 * rmax + skin
    s = np.empty((n, 3))
    k = np.zeros((n, 3), dtype=np.int64)
    for p in range(n):
        for d in range(3):
            v = inv[d, 0] * position[p, 0] + inv[d, 1] * position[p, 1] \
                + inv[d, 2] * position[p, 2]
            if periodic[d]:
                f = math.floor(v)
                k[p, d] = int(f)
                v -= f
                if v >= 1.0:  # round-off of a value just below an integer
                    v = 0.0
                    k[p, d] += 1
            s[p, d] = v
    lo = np.zeros(3)
    width = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        thin = reach * math.sqrt(inv[d, 0] ** 2 + inv[d, 1] ** 2 + inv[d, 2] ** 2)
        if periodic[d]:
            dims[d] = max(1, int(1.0 / thin))
            width[d] = 1.0 / dims[d]
        else:
            a, b = s[0, d], s[0, d]
            for p in range(n):
                a = min(a, s[p, d])
                b = max(b, s[p, d])
            lo[d] = a
            # no more cells than particles along the axis
            width[d] = max(thin, (b - a) / n, 1e-300)
            dims[d] = int((b - a) / width[d]) + 1
    cell_of = np.empty((3, n), dtype=np.int64)
    for p in range(n):
        for d in range(3):
            cell_of[d, p] = min(max(int((s[p, d] - lo[d]) / width[d]), 0), dims[d] - 1)
    start, order = cell_order(cell_of, dims)
    return k, cell_of, dims, start, order


@numba.njit(cache=True)
def build_periodic_pairs(position, radius, skin, matrix, periodic, bond_i, bond_j, intact,
                         old_i, old_j, capacity):
    """The Verlet list of :func:`systems.kernels.neighbour_search.build_pairs`
    in a periodic cell: every pair p < q with an image gap
    |x_q + H k - x_p| - r_p - r_q <= skin [m] (k integer, 0 along the axes
    not ``periodic``), its image k and the bond joining it (-1: none).

    The particles are wrapped into the cell in reduced coordinates s = H^-1 x
    (s_d - floor(s_d) along a periodic axis) and binned into a grid of cells
    of the reduced coordinates no thinner (between their faces) than
    2 max(r) + skin; the neighbour cells of a border cell wrap around with
    an image shift. A cell at least twice that wide across every periodic
    axis (the caller checks) holds at most one image of a pair within
    reach, so each pair is listed once, at its minimum image.

    position (n, 3), radius (n,) float64; matrix (3, 3) [m]; periodic (3,)
    bool; bond_i, bond_j (nb,) int64, intact (nb,) bool; old_i, old_j (no,)
    int64; capacity: the initial size of the buffer.

    Returns (pairs (m, 2) int64, image (m, 3) int64, bond (m,) int64,
    source (m,) int64, capacity used).
    """
    n = position.shape[0]
    out = np.empty((max(capacity, 16), 6), dtype=np.int64)  # p, q, bond, image
    count = 0
    if n >= 2:
        k, cell_of, dims, start, order = _reduced_grid(position, radius, skin, matrix,
                                                       periodic)
        head, partner, joins = bonded_partners(n, bond_i, bond_j, intact)
        mark = np.full(n, -1, dtype=np.int64)  # mark[q] == p: bond[q] joins p and q
        bond = np.empty(n, dtype=np.int64)
        cc = np.empty(3, dtype=np.int64)
        sh = np.empty(3, dtype=np.int64)
        scratch = np.empty(6, dtype=np.int64)
        for p in range(n):
            for t in range(head[p], head[p + 1]):
                mark[partner[t]] = p
                bond[partner[t]] = joins[t]
            first = count
            for oz in range(-1, 2):
                for oy in range(-1, 2):
                    for ox in range(-1, 2):
                        inside = True
                        for d in range(3):
                            o = ox if d == 0 else (oy if d == 1 else oz)
                            c = cell_of[d, p] + o
                            sh[d] = 0
                            if c < 0 or c >= dims[d]:
                                if not periodic[d]:
                                    inside = False
                                    break
                                if c < 0:
                                    c += dims[d]
                                    sh[d] = -1
                                else:
                                    c -= dims[d]
                                    sh[d] = 1
                            cc[d] = c
                        if not inside:
                            continue
                        cell = cc[0] + dims[0] * (cc[1] + dims[1] * cc[2])
                        for t in range(start[cell], start[cell + 1]):
                            q = order[t]
                            if q <= p:
                                continue
                            # the image of the unwrapped positions
                            k0 = sh[0] - k[q, 0] + k[p, 0]
                            k1 = sh[1] - k[q, 1] + k[p, 1]
                            k2 = sh[2] - k[q, 2] + k[p, 2]
                            d2 = 0.0
                            for d in range(3):
                                e = (position[q, d] + (matrix[d, 0] * k0 + matrix[d, 1] * k1
                                                       + matrix[d, 2] * k2) - position[p, d])
                                d2 += e * e
                            if np.sqrt(d2) - radius[p] - radius[q] <= skin:
                                if count == out.shape[0]:
                                    out = grown(out, count, count)
                                out[count, 0] = p
                                out[count, 1] = q
                                out[count, 2] = bond[q] if mark[q] == p else -1
                                out[count, 3] = k0
                                out[count, 4] = k1
                                out[count, 5] = k2
                                count += 1
            sort_rows(out, first, count, scratch)
    pairs = out[:count, :2].copy()
    return (pairs, out[:count, 3:].copy(), out[:count, 2].copy(), _match(pairs, old_i, old_j),
            out.shape[0])


def pairs_within_gap_periodic(position, radius, tolerance, matrix, periodic):
    """All pairs (p, q), p < q, with an image within surface gap
    ``tolerance`` [m] in the cell (matrix (3, 3), periodic (3,) bool), and
    their images: ((m, 2) int64 sorted, (m, 3) int64)."""
    empty = np.empty(0, dtype=np.int64)
    pairs, image, _, _, _ = build_periodic_pairs(
        np.ascontiguousarray(position, dtype=np.float64),
        np.ascontiguousarray(radius, dtype=np.float64), float(tolerance),
        np.ascontiguousarray(matrix, dtype=np.float64), np.asarray(periodic, dtype=np.bool_),
        empty, empty, np.empty(0, dtype=np.bool_), empty, empty, 8 * len(radius))
    return pairs, image
