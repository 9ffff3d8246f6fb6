"""Kernels of systems/bond_step.py: the fused, parallel Maxwell bond step and the
block colouring that makes its force accumulation race-free and deterministic."""

from __future__ import annotations

import numba
import numpy as np

from systems.kernels.bond_breakage import breaks
from systems.kernels.bond_force import loads
from systems.kernels.bond_kinematics import SERIES_LIMIT, motion
from systems.kernels.bond_laws.common import finite
from systems.kernels.bond_laws.maxwell import maxwell_apply
from systems.kernels.vector import add, dot, matrix, renamed, rotated, scale, split, sub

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


#: bonds per chunk of the vectorised pass: its scratch rows stay in cache
CHUNK = 128
#: doubles of padding after each scratch row: rows 1 KiB apart would share
#: few cache sets (the gather then thrashes L1)
PAD = 8
#: scratch rows of a chunk's inputs: positions, velocities and spins of both
#: particles, the previous normal, the four state vectors (3 rows each), the
#: law's 8 coefficients, the bond radius and the two strengths
XP, XQ, VP, VQ, WP, WQ, NPREV, FN, FT, MN, MT = range(0, 33, 3)
COEF, RB, SMAX, TMAX = 33, 41, 42, 43
IN_ROWS = 44
#: scratch rows of its outputs: the new normal and state, the loads F, M_i,
#: M_j, and per bond the flags finite, breaks, large rotation
ON, OFN, OFT, OMN, OMT, OF, OMP, OMQ = range(0, 24, 3)
OK, BREAKS, LARGE = 24, 25, 26
OUT_ROWS = 27


@numba.njit(cache=True, inline="always")
def _at(s, r, k):
    return (s[r, k], s[r + 1, k], s[r + 2, k])


@numba.njit(cache=True, inline="always")
def _put(s, r, k, v):
    s[r, k], s[r + 1, k], s[r + 2, k] = v[0], v[1], v[2]


@numba.njit(cache=True, inline="always")
def bond_update(inp, out, k, dt, breakage, series):
    """One bond of a chunk, from its gathered inputs inp[:, k] to its outputs
    out[:, k]: kinematics, Maxwell update, breakage check and loads (the
    formulas of bond_kinematics, maxwell, breakage and apply_bond_loads,
    through the same per-bond functions). ``series``: see motion; the flag
    LARGE marks the bonds it does not cover."""
    xp, xq, wp, wq = _at(inp, XP, k), _at(inp, XQ, k), _at(inp, WP, k), _at(inp, WQ, k)
    phi = scale(0.5 * dt, add(wp, wq))  # as motion computes it
    out[LARGE, k] = 1.0 if 0.25 * dot(phi, phi) >= SERIES_LIMIT else 0.0
    n, dist, dd_n, dd_t, dphi_n, dphi_t, w, quat = motion(
        xp, xq, _at(inp, VP, k), _at(inp, VQ, k), wp, wq, _at(inp, NPREV, k), dt, series)
    T = matrix(w, quat)  # as bond_kinematics stores it: the same arithmetic as unfused
    c = COEF
    fn, ft, mn, mt = maxwell_apply(
        split(rotated(T, _at(inp, FN, k)), n, True), split(rotated(T, _at(inp, FT, k)), n, False),
        split(rotated(T, _at(inp, MN, k)), n, True), split(rotated(T, _at(inp, MT, k)), n, False),
        dd_n, dd_t, dphi_n, dphi_t, (inp[c, k], inp[c + 1, k], inp[c + 2, k], inp[c + 3, k],
                                     inp[c + 4, k], inp[c + 5, k], inp[c + 6, k], inp[c + 7, k]))
    _put(out, ON, k, n)
    _put(out, OFN, k, fn)
    _put(out, OFT, k, ft)
    _put(out, OMN, k, mn)
    _put(out, OMT, k, mt)
    out[OK, k] = 1.0 if finite(fn, ft, mn, mt) else 0.0
    hit = breaks(n, fn, ft, mn, mt, inp[RB, k], inp[SMAX, k], inp[TMAX, k])
    out[BREAKS, k] = 1.0 if breakage & hit else 0.0  # no short circuit: no branch, SIMD
    f, mp, mq = loads(sub(xq, xp), fn, ft, mn, mt)
    _put(out, OF, k, f)
    _put(out, OMP, k, mp)
    _put(out, OMQ, k, mq)


@numba.njit(cache=True, error_model="numpy")
def chunk_update(m, inp, out, dt, breakage):
    """bond_update of the first m bonds of a chunk: one loop without branches
    or calls, which the compiler vectorises (SIMD over bonds), then the rare
    bonds turning by more than a / 2 = 0.01 rad in the step again with tan."""
    for k in range(m):
        bond_update(inp, out, k, dt, breakage, True)
    for k in range(m):
        if out[LARGE, k] != 0.0:
            bond_update(inp, out, k, dt, breakage, False)


@numba.njit(cache=True, error_model="numpy")
def maxwell_block(lo, hi, visit, position, velocity, angular_velocity, force, torque, i, j, radius,
                  coefficients, sigma_max, tau_max, intact, broke, normal, force_normal,
                  force_tangential, moment_normal, moment_tangential, dt, breakage, inp, out,
                  ids):
    """Kinematics, Maxwell update, breakage check and loads of the intact bonds
    visit[lo:hi], in chunks of CHUNK: gather the chunk's inputs into the
    scratch ``inp`` (IN_ROWS, CHUNK + PAD), update them all (chunk_update, SIMD),
    then in visit order write the new state back and add each bond's loads
    into its particles (the order of the unvectorised pass: the same bits).
    The law's coefficients of each bond for this dt are precomputed
    (maxwell_coefficient_table). ``out`` (OUT_ROWS, CHUNK + PAD) and ``ids``
    (CHUNK,) int64 are scratch. Returns (the first bond that went non-finite
    or -1, the number that broke)."""
    bad, broken = -1, 0
    t = lo
    while t < hi:
        m = 0
        while t < hi and m < CHUNK:
            b = visit[t]
            t += 1
            if not intact[b]:
                continue
            p, q = i[b], j[b]
            ids[m] = b
            for d in range(3):
                inp[XP + d, m] = position[p, d]
                inp[XQ + d, m] = position[q, d]
                inp[VP + d, m] = velocity[p, d]
                inp[VQ + d, m] = velocity[q, d]
                inp[WP + d, m] = angular_velocity[p, d]
                inp[WQ + d, m] = angular_velocity[q, d]
                inp[NPREV + d, m] = normal[b, d]
                inp[FN + d, m] = force_normal[b, d]
                inp[FT + d, m] = force_tangential[b, d]
                inp[MN + d, m] = moment_normal[b, d]
                inp[MT + d, m] = moment_tangential[b, d]
            for c in range(8):
                inp[COEF + c, m] = coefficients[b, c]
            inp[RB, m], inp[SMAX, m], inp[TMAX, m] = radius[b], sigma_max[b], tau_max[b]
            m += 1
        chunk_update(m, inp, out, dt, breakage)
        for k in range(m):
            b = ids[k]
            p, q = i[b], j[b]
            for d in range(3):
                normal[b, d] = out[ON + d, k]
                force_normal[b, d] = out[OFN + d, k]
                force_tangential[b, d] = out[OFT + d, k]
                moment_normal[b, d] = out[OMN + d, k]
                moment_tangential[b, d] = out[OMT + d, k]
            if bad < 0 and out[OK, k] == 0.0:
                bad = b
            if out[BREAKS, k] != 0.0:
                broke[b] = True
                broken += 1
                continue
            for d in range(3):
                force[p, d] += out[OF + d, k]
                force[q, d] -= out[OF + d, k]
                torque[p, d] += out[OMP + d, k]
                torque[q, d] += out[OMQ + d, k]
    return bad, broken


def _maxwell_step(position, velocity, angular_velocity, force, torque, i, j, radius, coefficients,
                  sigma_max, tau_max, intact, broke, normal, force_normal, force_tangential,
                  moment_normal, moment_tangential, dt, breakage, visit, block, order,
                  colour_start, status, inp, out, ids):
    """The fused bond pass (maxwell_block) over every block of ``block``
    consecutive bonds of the visiting order ``visit`` (a permutation).

    position, velocity, angular_velocity, force, torque : (n, 3) particle columns;
        force and torque are added into
    i .. moment_tangential : the bond columns of the four kernels
    coefficients : (nb, 8) float64, each bond's maxwell_coefficients for dt
    dt : float [s], the span of the motion
    breakage : bool, check the strengths; broke : (nb,) bool, set True where a
        bond breaks now (its loads are not applied; the caller flags it)
    order : (blocks,) int64, the blocks sorted by colour; colour_start :
        (colours + 1,) int64, where each colour begins in order; blocks of one
        colour share no particle, so they run in parallel and every particle
        receives its loads in the same order whatever the thread count
        (deterministic, race-free)
    status : (blocks, 2) int64, out: per block the first non-finite bond (-1:
        none) and the number of bonds that broke
    inp, out, ids : scratch of maxwell_block per worker, (workers, IN_ROWS,
        CHUNK + PAD), (workers, OUT_ROWS, CHUNK + PAD) float64 and (workers,
        CHUNK) int64:
        worker w runs the blocks w, w + workers, ... of each colour with its
        own scratch (one worker per thread; the results do not depend on the
        number of workers)
    """
    nb = i.shape[0]
    workers = min(inp.shape[0], max(1, order.shape[0]))
    for c in range(colour_start.shape[0] - 1):
        for w in numba.prange(workers):  # worker w: every workers-th block of the colour
            for t in range(colour_start[c] + w, colour_start[c + 1], workers):
                k = order[t]
                status[k, 0], status[k, 1] = maxwell_block(
                    k * block, min((k + 1) * block, nb), visit, position, velocity,
                    angular_velocity, force, torque, i, j, radius, coefficients, sigma_max,
                    tau_max, intact, broke, normal, force_normal, force_tangential, moment_normal,
                    moment_tangential, dt, breakage, inp[w], out[w], ids[w])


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
