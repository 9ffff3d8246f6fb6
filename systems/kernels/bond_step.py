"""Kernels of systems/bond_step.py: the fused, parallel Maxwell bond step and the
block colouring that makes its force accumulation race-free and deterministic."""

from __future__ import annotations

import numba
import numpy as np

from viscobond.systems.kernels.bond_breakage import breaks
from viscobond.systems.kernels.bond_force import loads
from viscobond.systems.kernels.bond_kinematics import motion
from viscobond.systems.kernels.bond_laws.common import finite
from viscobond.systems.kernels.bond_laws.maxwell import maxwell_apply, maxwell_coefficient_table
from viscobond.systems.kernels.vector import matrix, renamed, rotated, split, sub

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
#: doubles from one scratch row to the next: a chunk plus padding (rows 1 KiB
#: apart would share few cache sets: the gather then thrashes L1)
STRIDE = CHUNK + 8
#: scratch rows of a chunk's inputs: positions, velocities and spins of both
#: particles, the previous normal, the four state vectors (3 rows each), the
#: law's 8 coefficients, the bond radius and the two strengths
XP, XQ, VP, VQ, WP, WQ, NPREV, FN, FT, MN, MT = range(0, 33, 3)
COEF, RB, SMAX, TMAX = 33, 41, 42, 43
#: then of its outputs: the new normal and state, the loads F, M_i, M_j, and
#: per bond the flags finite, breaks, and redo (not covered by the
#: vectorised formulas: see motion)
ON, OFN, OFT, OMN, OMT, OF, OMP, OMQ = range(44, 68, 3)
OK, BREAKS, REDO = 68, 69, 70
ROWS = 71
#: A chunk's scratch is one flat array of ROWS rows of STRIDE doubles, row r
#: at r * STRIDE: every access is a compile-time offset from one base, so
#: the compiler sees that rows never overlap and vectorises the chunk's loop
#: with no run-time overlap checks.


@numba.njit(cache=True, inline="always")
def _at(s, r, k):
    return (s[r * STRIDE + k], s[(r + 1) * STRIDE + k], s[(r + 2) * STRIDE + k])


@numba.njit(cache=True, inline="always")
def _put(s, r, k, v):
    s[r * STRIDE + k], s[(r + 1) * STRIDE + k], s[(r + 2) * STRIDE + k] = v[0], v[1], v[2]


@numba.njit(cache=True, inline="always")
def bond_update(s, k, dt, breakage, series):
    """One bond of a chunk, from its gathered inputs in the scratch ``s`` to
    its outputs there: kinematics, Maxwell update, breakage check and loads
    (the formulas of bond_kinematics, maxwell, breakage and apply_bond_loads,
    through the same per-bond functions). ``series``: see motion; the flag
    REDO marks the bonds it does not cover, and is returned (1 or 0)."""
    xp, xq = _at(s, XP, k), _at(s, XQ, k)
    n, dist, dd_n, dd_t, dphi_n, dphi_t, w, quat, ok = motion(
        xp, xq, _at(s, VP, k), _at(s, VQ, k), _at(s, WP, k), _at(s, WQ, k), _at(s, NPREV, k), dt,
        series)
    redo = 0 if ok else 1
    s[REDO * STRIDE + k] = redo
    T = matrix(w, quat)  # as bond_kinematics stores it: the same arithmetic as unfused
    c = COEF * STRIDE + k
    fn, ft, mn, mt = maxwell_apply(
        split(rotated(T, _at(s, FN, k)), n, True), split(rotated(T, _at(s, FT, k)), n, False),
        split(rotated(T, _at(s, MN, k)), n, True), split(rotated(T, _at(s, MT, k)), n, False),
        dd_n, dd_t, dphi_n, dphi_t,
        (s[c], s[c + STRIDE], s[c + 2 * STRIDE], s[c + 3 * STRIDE], s[c + 4 * STRIDE],
         s[c + 5 * STRIDE], s[c + 6 * STRIDE], s[c + 7 * STRIDE]))
    _put(s, ON, k, n)
    _put(s, OFN, k, fn)
    _put(s, OFT, k, ft)
    _put(s, OMN, k, mn)
    _put(s, OMT, k, mt)
    s[OK * STRIDE + k] = 1.0 if finite(fn, ft, mn, mt) else 0.0
    hit = breaks(n, fn, ft, mn, mt, s[RB * STRIDE + k], s[SMAX * STRIDE + k],
                 s[TMAX * STRIDE + k])
    s[BREAKS * STRIDE + k] = 1.0 if breakage & hit else 0.0  # no short circuit: no branch, SIMD
    f, mp, mq = loads(sub(xq, xp), fn, ft, mn, mt)
    _put(s, OF, k, f)
    _put(s, OMP, k, mp)
    _put(s, OMQ, k, mq)
    return redo


@numba.njit(cache=True, error_model="numpy")
def chunk_update(m, s, dt, breakage):
    """bond_update of the first m bonds of a chunk: one loop without branches
    or calls, which the compiler vectorises (SIMD over bonds), then the rare
    bonds it does not cover (turning by more than a / 2 = 0.01 rad in the
    step, or by a half turn) again with the general formulas."""
    redo = 0
    for k in range(m):
        redo += bond_update(s, k, dt, breakage, True)
    if redo:  # (skipped, not only masked, when none: the compiler vectorises this loop too)
        for k in range(m):
            if s[REDO * STRIDE + k] != 0.0:
                bond_update(s, k, dt, breakage, False)


@numba.njit(cache=True, inline="always")
def _row3(k):
    """The flat index of row k of an (n, 3) array, unsigned: an index the
    compiler need not check for negative values (the tables' validation
    refuses negative particle indices)."""
    return np.uint64(3) * np.uint64(k)


@numba.njit(cache=True, inline="always")
def _flat(a):
    """A C-contiguous array as a flat view (reshape, unlike ravel, never copies)."""
    return a.reshape(a.size)


@numba.njit(cache=True, error_model="numpy")
def maxwell_block(lo, hi, visit, position, velocity, angular_velocity, force, torque, i, j, radius,
                  coefficients, sigma_max, tau_max, intact, broke, normal, force_normal,
                  force_tangential, moment_normal, moment_tangential, dt, breakage, s, ids):
    """Kinematics, Maxwell update, breakage check and loads of the intact bonds
    visit[lo:hi], in chunks of CHUNK: gather the chunk's inputs into the
    scratch ``s`` (ROWS * STRIDE,), update them all (chunk_update, SIMD),
    then in visit order write the new state back and add each bond's loads
    into its particles (the order of the unvectorised pass: the same bits).
    The (n, 3) particle and bond columns come flat (3 n,), the law's
    coefficients of each bond for this dt (maxwell_coefficient_table) flat
    (8 nb,). ``ids`` (CHUNK,) int64 is scratch. Returns (the first bond that
    went non-finite or -1, the number that broke)."""
    bad, broken = -1, 0
    t = lo
    while t < hi:
        m = 0
        while t < hi and m < CHUNK:
            b = visit[t]
            t += 1
            if intact[b]:
                ids[m] = b
                m += 1
        for k in range(m):
            b = np.uint64(ids[k])
            p, q, r = _row3(i[b]), _row3(j[b]), _row3(b)
            for d in range(3):
                u = np.uint64(d)
                s[(XP + d) * STRIDE + k] = position[p + u]
                s[(XQ + d) * STRIDE + k] = position[q + u]
                s[(VP + d) * STRIDE + k] = velocity[p + u]
                s[(VQ + d) * STRIDE + k] = velocity[q + u]
                s[(WP + d) * STRIDE + k] = angular_velocity[p + u]
                s[(WQ + d) * STRIDE + k] = angular_velocity[q + u]
                s[(NPREV + d) * STRIDE + k] = normal[r + u]
                s[(FN + d) * STRIDE + k] = force_normal[r + u]
                s[(FT + d) * STRIDE + k] = force_tangential[r + u]
                s[(MN + d) * STRIDE + k] = moment_normal[r + u]
                s[(MT + d) * STRIDE + k] = moment_tangential[r + u]
            for c in range(8):
                s[(COEF + c) * STRIDE + k] = coefficients[np.uint64(8) * b + np.uint64(c)]
            s[RB * STRIDE + k] = radius[b]
            s[SMAX * STRIDE + k] = sigma_max[b]
            s[TMAX * STRIDE + k] = tau_max[b]
        chunk_update(m, s, dt, breakage)
        for k in range(m):
            b = np.uint64(ids[k])
            p, q, r = _row3(i[b]), _row3(j[b]), _row3(b)
            for d in range(3):
                u = np.uint64(d)
                normal[r + u] = s[(ON + d) * STRIDE + k]
                force_normal[r + u] = s[(OFN + d) * STRIDE + k]
                force_tangential[r + u] = s[(OFT + d) * STRIDE + k]
                moment_normal[r + u] = s[(OMN + d) * STRIDE + k]
                moment_tangential[r + u] = s[(OMT + d) * STRIDE + k]
            if bad < 0 and s[OK * STRIDE + k] == 0.0:
                bad = ids[k]
            if s[BREAKS * STRIDE + k] != 0.0:
                broke[b] = True
                broken += 1
                continue
            for d in range(3):
                u = np.uint64(d)
                force[p + u] += s[(OF + d) * STRIDE + k]
                force[q + u] -= s[(OF + d) * STRIDE + k]
                torque[p + u] += s[(OMP + d) * STRIDE + k]
                torque[q + u] += s[(OMQ + d) * STRIDE + k]
    return bad, broken


def _maxwell_step(position, velocity, angular_velocity, force, torque, i, j, radius, coefficients,
                  sigma_max, tau_max, intact, broke, normal, force_normal, force_tangential,
                  moment_normal, moment_tangential, dt, breakage, visit, block, order,
                  colour_start, status, scratch, ids):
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
    scratch, ids : scratch of maxwell_block per worker, (workers, ROWS *
        STRIDE) float64 and (workers, CHUNK) int64:
        worker w runs the blocks w, w + workers, ... of each colour with its
        own scratch (one worker per thread; the results do not depend on the
        number of workers)
    """
    nb = i.shape[0]
    workers = min(scratch.shape[0], max(1, order.shape[0]))
    flat = (_flat(position), _flat(velocity), _flat(angular_velocity), _flat(force),
            _flat(torque), _flat(coefficients), _flat(normal), _flat(force_normal),
            _flat(force_tangential), _flat(moment_normal), _flat(moment_tangential))
    for c in range(colour_start.shape[0] - 1):
        for w in numba.prange(workers):  # worker w: every workers-th block of the colour
            for t in range(colour_start[c] + w, colour_start[c + 1], workers):
                k = order[t]
                status[k, 0], status[k, 1] = maxwell_block(
                    k * block, min((k + 1) * block, nb), visit, flat[0], flat[1], flat[2],
                    flat[3], flat[4], i, j, radius, flat[5], sigma_max, tau_max, intact, broke,
                    flat[6], flat[7], flat[8], flat[9], flat[10], dt, breakage, scratch[w],
                    ids[w])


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


@numba.njit(cache=True)
def maxwell_pass(step, time, dt, last_dt, parallel, position, velocity, angular_velocity, force,
                 torque, i, j, radius, young, poisson, viscosity, length_init, mode,
                 relax_moments, coefficients, at, varying, sigma_max, tau_max, intact,
                 intact_out, broke, broken_time, normal, force_normal, force_tangential,
                 moment_normal, moment_tangential, breakage, visit, block, order, colour_start,
                 status, scratch, ids):
    """BondStep's compiled step (engine.system.System.step_kernel): the
    Maxwell coefficients refreshed when the span ``last_dt`` differs from
    ``at[0]`` (the span they were made for; NaN: never) or every step if
    ``varying``; the fused pass over ``last_dt``; the bonds that broke
    flagged (``intact`` False, ``broken_time`` = ``time``). Returns the first
    bond gone non-finite, or -1. Arguments as :func:`_maxwell_step` and
    systems.kernels.bond_laws.maxwell.maxwell_coefficient_table; ``intact_out``
    is ``intact`` where breakage writes it, and with ``broken_time`` any
    writable array of its type otherwise (never written then)."""
    if at[0] != last_dt or varying:
        maxwell_coefficient_table(radius, young, poisson, viscosity, length_init, last_dt, mode,
                                  relax_moments, coefficients)
        at[0] = last_dt
    if parallel:
        maxwell_step_parallel(position, velocity, angular_velocity, force, torque, i, j, radius,
                              coefficients, sigma_max, tau_max, intact, broke, normal,
                              force_normal, force_tangential, moment_normal, moment_tangential,
                              last_dt, breakage, visit, block, order, colour_start, status,
                              scratch, ids)
    else:
        maxwell_step(position, velocity, angular_velocity, force, torque, i, j, radius,
                     coefficients, sigma_max, tau_max, intact, broke, normal, force_normal,
                     force_tangential, moment_normal, moment_tangential, last_dt, breakage,
                     visit, block, order, colour_start, status, scratch, ids)
    if breakage:
        broken = 0
        for k in range(status.shape[0]):
            broken += status[k, 1]
        if broken:
            for b in range(broke.shape[0]):
                if broke[b]:
                    intact_out[b] = False
                    broken_time[b] = time
                    broke[b] = False
    first = -1
    for k in range(status.shape[0]):
        if status[k, 0] >= 0 and (first < 0 or status[k, 0] < first):
            first = status[k, 0]
    return first
