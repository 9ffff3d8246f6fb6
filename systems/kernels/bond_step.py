"""Kernels of systems/bond_step.py: the fused, parallel Maxwell bond step and the
block colouring that makes its force accumulation race-free and deterministic."""

from __future__ import annotations

import numba
import numpy as np

from systems.kernels.bond_breakage import breaks
from systems.kernels.bond_force import loads
from systems.kernels.bond_kinematics import motion
from systems.kernels.bond_laws.common import finite
from systems.kernels.bond_laws.maxwell import maxwell_bond
from systems.kernels.vector import matrix, put, renamed, rotated, row, split, sub

#: most colours a colouring may use (one bit each of an int64 mask)
MAX_COLOURS = 63


@numba.njit(cache=True)
def colour_blocks(i, j, n_particles, block):
    """Greedy colouring of the blocks of ``block`` consecutive bonds so that no
    two blocks of one colour share a particle.

    Returns (colour of each block, number of colours), or (.., -1) when more
    than MAX_COLOURS would be needed (use smaller blocks).
    """
    nb = i.shape[0]
    blocks = (nb + block - 1) // block
    used = np.zeros(n_particles, dtype=np.int64)  # bit c: a block of colour c touches it
    colour = np.empty(blocks, dtype=np.int64)
    count = 0
    for k in range(blocks):
        lo, hi = k * block, min((k + 1) * block, nb)
        mask = np.int64(0)
        for b in range(lo, hi):
            mask |= used[i[b]] | used[j[b]]
        c = 0
        while c < MAX_COLOURS and (mask >> c) & 1:
            c += 1
        if c == MAX_COLOURS:
            return colour, -1
        colour[k] = c
        count = max(count, c + 1)
        bit = np.int64(1) << c
        for b in range(lo, hi):
            used[i[b]] |= bit
            used[j[b]] |= bit
    return colour, count


@numba.njit(cache=True, error_model="numpy")
def maxwell_block(lo, hi, visit, position, velocity, angular_velocity, force, torque, i, j, radius,
                  young, poisson, viscosity, length_init, sigma_max, tau_max, intact, broke,
                  normal, force_normal, force_tangential, moment_normal, moment_tangential, dt,
                  mode, relax_moments, breakage):
    """Kinematics, Maxwell update, breakage check and loads of the intact bonds
    visit[lo:hi], in that order (the formulas of bond_kinematics, maxwell,
    breakage and apply_bond_loads, through the same per-bond functions).
    Returns (the first bond that went non-finite or -1, the number that broke)."""
    bad, broken = -1, 0
    for t in range(lo, hi):
        b = visit[t]
        if not intact[b]:
            continue
        p, q = i[b], j[b]
        xp, xq = row(position, p), row(position, q)
        n, dist, dd_n, dd_t, dphi_n, dphi_t, w, quat = motion(
            xp, xq, row(velocity, p), row(velocity, q), row(angular_velocity, p),
            row(angular_velocity, q), row(normal, b), dt)
        T = matrix(w, quat)  # as bond_kinematics stores it: the same arithmetic as unfused
        fn, ft, mn, mt = maxwell_bond(
            split(rotated(T, row(force_normal, b)), n, True),
            split(rotated(T, row(force_tangential, b)), n, False),
            split(rotated(T, row(moment_normal, b)), n, True),
            split(rotated(T, row(moment_tangential, b)), n, False),
            dd_n, dd_t, dphi_n, dphi_t, radius[b], young[b], poisson[b], viscosity[b],
            length_init[b], dt, mode, relax_moments)
        put(normal, b, n)
        put(force_normal, b, fn)
        put(force_tangential, b, ft)
        put(moment_normal, b, mn)
        put(moment_tangential, b, mt)
        if bad < 0 and not finite(fn, ft, mn, mt):
            bad = b
        if breakage and breaks(n, fn, ft, mn, mt, radius[b], sigma_max[b], tau_max[b]):
            broke[b] = True
            broken += 1
            continue
        f, mp, mq = loads(sub(xq, xp), fn, ft, mn, mt)
        for d in range(3):
            force[p, d] += f[d]
            force[q, d] -= f[d]
            torque[p, d] += mp[d]
            torque[q, d] += mq[d]
    return bad, broken


def _maxwell_step(position, velocity, angular_velocity, force, torque, i, j, radius, young,
                  poisson, viscosity, length_init, sigma_max, tau_max, intact, broke,
                  normal, force_normal, force_tangential, moment_normal, moment_tangential,
                  dt, mode, relax_moments, breakage, visit, block, order, colour_start, status):
    """The fused bond pass (maxwell_block) over every block of ``block``
    consecutive bonds of the visiting order ``visit`` (a permutation).

    position, velocity, angular_velocity, force, torque : (n, 3) particle columns;
        force and torque are added into
    i .. moment_tangential : the bond columns of the four kernels
    dt : float [s], the span of the motion; mode, relax_moments : the law's
    breakage : bool, check the strengths; broke : (nb,) bool, set True where a
        bond breaks now (its loads are not applied; the caller flags it)
    order : (blocks,) int64, the blocks sorted by colour; colour_start :
        (colours + 1,) int64, where each colour begins in order; blocks of one
        colour share no particle, so they run in parallel and every particle
        receives its loads in the same order whatever the thread count
        (deterministic, race-free)
    status : (blocks, 2) int64, out: per block the first non-finite bond (-1:
        none) and the number of bonds that broke
    """
    nb = i.shape[0]
    for c in range(colour_start.shape[0] - 1):
        for t in numba.prange(colour_start[c], colour_start[c + 1]):
            k = order[t]
            status[k, 0], status[k, 1] = maxwell_block(
                k * block, min((k + 1) * block, nb), visit, position, velocity, angular_velocity,
                force, torque, i, j, radius, young, poisson, viscosity, length_init, sigma_max,
                tau_max, intact, broke, normal, force_normal, force_tangential, moment_normal,
                moment_tangential, dt, mode, relax_moments, breakage)


@numba.njit(cache=True)
def morton_codes(points, lo, cell):
    """Z-order (Morton) codes of points (n, 3) on a grid of ``cell`` from
    ``lo``, 21 bits per axis: sorting by them visits space cell by cell."""
    out = np.empty(points.shape[0], dtype=np.uint64)
    for k in range(points.shape[0]):
        code = np.uint64(0)
        for d in range(3):
            q = np.uint64(min(max(int((points[k, d] - lo[d]) / cell), 0), (1 << 21) - 1))
            q = (q | (q << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
            q = (q | (q << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
            q = (q | (q << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
            q = (q | (q << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
            q = (q | (q << np.uint64(2))) & np.uint64(0x1249249249249249)
            code |= q << np.uint64(d)
        out[k] = code
    return out


#: the same pass, serial (small scenes: no thread start-up) and parallel
maxwell_step = numba.njit(cache=True, error_model="numpy")(_maxwell_step)
maxwell_step_parallel = numba.njit(cache=True, error_model="numpy", parallel=True)(
    renamed(_maxwell_step, "maxwell_step_parallel"))
