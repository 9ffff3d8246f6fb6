"""Kernels of systems/bond_step.py: the fused, parallel bond pass of any bond
law with a per-bond kernel (:class:`systems.bond_laws.BondKernel`), generated
once per kernel, and the block colouring that makes its force accumulation
race-free and deterministic."""

from __future__ import annotations

import numba
import numpy as np

from viscobond.engine.stretch import generated
from viscobond.systems.kernels.bond_breakage import breaks
from viscobond.systems.kernels.bond_force import loads
from viscobond.systems.kernels.bond_kinematics import motion
from viscobond.systems.kernels.vector import sub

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


@numba.njit(cache=True, inline="always")
def at(s, r, k):
    """The 3-vector of bond k of a chunk in the scratch rows r, r + 1, r + 2."""
    return (s[r * STRIDE + k], s[(r + 1) * STRIDE + k], s[(r + 2) * STRIDE + k])


@numba.njit(cache=True, inline="always")
def put(s, r, k, v):
    """Store the 3-vector v of bond k of a chunk in the scratch rows r .. r + 2."""
    s[r * STRIDE + k], s[(r + 1) * STRIDE + k], s[(r + 2) * STRIDE + k] = v[0], v[1], v[2]


@numba.njit(cache=True, inline="always")
def row3(k):
    """The flat index of row k of an (n, 3) array, unsigned: an index the
    compiler need not check for negative values (the tables' validation
    refuses negative particle indices)."""
    return np.uint64(3) * np.uint64(k)


#: the scratch rows every law's chunk shares (see :class:`Layout`): the
#: inputs (positions, velocities and spins of both particles, the previous
#: normal, the bond radius and strengths), the kinematics' results (the
#: normal, the distance, the four increments, T as the quaternion (w, q), the
#: redo flag), the first four state vectors after the law (F_n, F_t, M_n,
#: M_t: what breakage and the loads read) and the loads with their flags
XP, XQ, VP, VQ, WP, WQ, NPREV = range(0, 21, 3)
RB, SMAX, TMAX = 21, 22, 23
NORMAL, DIST, DD_N, DD_T, DPHI_N, DPHI_T, QW, QV, REDO = 24, 27, 28, 31, 34, 37, 40, 41, 44
NEW = (45, 48, 51, 54)
FORCE, TORQUE_I, TORQUE_J, OK, BREAKS = 57, 60, 63, 66, 67
SHARED_ROWS = 68


class Layout:
    """The scratch rows of a chunk of the pass of a kernel with ``n_state``
    state vectors and ``n_coefficients`` coefficients: the shared rows above
    (SHARED_ROWS), then the law's own: its state vectors before the step,
    its coefficients, and its state vectors after the step beyond the first
    four. A chunk's scratch is one flat array of ``rows`` rows of STRIDE
    doubles, row r at r * STRIDE; the code addresses them at literal offsets
    from one base, so the compiler sees that rows never overlap and
    vectorises the chunk's loops with no run-time overlap checks."""

    def __init__(self, n_state, n_coefficients):
        self.state = [SHARED_ROWS + 3 * q for q in range(n_state)]
        self.coefficients = SHARED_ROWS + 3 * n_state
        extra = self.coefficients + n_coefficients
        self.out = [*NEW, *(extra + 3 * q for q in range(n_state - 4))]
        self.rows = extra + 3 * max(n_state - 4, 0)


@numba.njit(cache=True, inline="always")
def kinematics(s, k, dt, series):
    """Bond k's motion over the step (bond_kinematics.motion) from its rows
    into the kinematics' rows; returns 1 where ``series`` was not right."""
    n, dist, dd_n, dd_t, dphi_n, dphi_t, w, quat, ok = motion(
        at(s, XP, k), at(s, XQ, k), at(s, VP, k), at(s, VQ, k), at(s, WP, k), at(s, WQ, k),
        at(s, NPREV, k), dt, series)
    put(s, NORMAL, k, n)
    s[DIST * STRIDE + k] = dist
    put(s, DD_N, k, dd_n)
    put(s, DD_T, k, dd_t)
    put(s, DPHI_N, k, dphi_n)
    put(s, DPHI_T, k, dphi_t)
    s[QW * STRIDE + k] = w
    put(s, QV, k, quat)
    redo = 0 if ok else 1
    s[REDO * STRIDE + k] = redo
    return redo


@numba.njit(cache=True, error_model="numpy")
def chunk_kinematics(m, s, dt):
    """The kinematics of a chunk's m bonds: one loop without branches or
    calls (the series, SIMD over bonds), then the general formulas for the
    rare bonds the series does not cover. Law-independent: compiled once,
    whatever the laws."""
    redo = 0
    for k in range(m):
        redo += kinematics(s, k, dt, True)
    if redo:  # skipped, not only masked, when none: the loop above vectorises
        for k in range(m):
            if s[REDO * STRIDE + k] != 0.0:
                kinematics(s, k, dt, False)


@numba.njit(cache=True, error_model="numpy")
def chunk_loads(m, s, breakage):
    """The breakage check and the loads of a chunk's m bonds from their
    state after the law (one loop, SIMD over bonds). Law-independent."""
    for k in range(m):
        n = at(s, NORMAL, k)
        fn, ft, mn, mt = at(s, NEW[0], k), at(s, NEW[1], k), at(s, NEW[2], k), at(s, NEW[3], k)
        hit = breaks(n, fn, ft, mn, mt, s[RB * STRIDE + k], s[SMAX * STRIDE + k],
                     s[TMAX * STRIDE + k])
        s[BREAKS * STRIDE + k] = 1.0 if breakage & hit else 0.0  # no short circuit: SIMD
        f, mp, mq = loads(sub(at(s, XQ, k), at(s, XP, k)), fn, ft, mn, mt)
        put(s, FORCE, k, f)
        put(s, TORQUE_I, k, mp)
        put(s, TORQUE_J, k, mq)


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



def _finite_all(names):
    """The generated test that every 3-vector of ``names`` is finite (finite()
    takes four: the last is repeated to fill a group)."""
    groups = [names[k:k + 4] for k in range(0, len(names), 4)]
    return " & ".join(f"finite({', '.join(g + [g[-1]] * (4 - len(g)))})" for g in groups)


def pass_source(kernel, n_options, n_coefficients, periodic=False) -> str:
    """The generated module of ``kernel``'s fused pass (see :func:`law_pass`)."""
    L = Layout(len(kernel.along), n_coefficients)
    ns, nc = len(kernel.along), n_coefficients
    mat = [f"m_{q}" for q in range(len(kernel.material))]
    opt = [f"o_{q}" for q in range(n_options)]
    st = [f"st_{q}" for q in range(ns)]
    new = [f"new[{q}]" for q in range(ns)]
    S = lambda r: f"s[{r} * STRIDE + k]"  # noqa: E731
    carried = ", ".join("(0.0, 0.0, 0.0)" if kernel.along[q] is None else
                        f"split(rotated(T, at(s, {L.state[q]}, k)), n, {kernel.along[q]})"
                        for q in range(ns))
    coef = ", ".join(S(L.coefficients + c) for c in range(nc))
    co, ap = kernel.coefficients.py_func, kernel.apply.py_func
    lines = [
        f'"""Generated by viscobond.systems.kernels.bond_step: the fused bond pass of '
        f'{co.__module__}.{ap.__name__}."""',
        "import math", "", "import numba", "import numpy as np", "",
        "from viscobond.systems.kernels.bond_laws.common import finite",
        "from viscobond.systems.kernels.bond_step import (CHUNK, STRIDE, at, chunk_kinematics,",
        "                                                 chunk_loads, put, row3)",
        "from viscobond.systems.kernels.vector import dot, matrix, rotated, row, split, sub",
        "from viscobond.systems.kernels.vector import put as put_row",
        f"from {co.__module__} import {co.__name__} as law_coefficients",
        f"from {ap.__module__} import {ap.__name__} as law_apply",
        f"ROWS = {L.rows}", "", "",
        "@numba.njit(cache=True, error_model=\"numpy\")",
        "def law_chunk(m, s):",
        "    for k in range(m):",
        f"        n, T = at(s, {NORMAL}, k), matrix({S(QW)}, at(s, {QV}, k))",
        f"        new = law_apply(n, {S(DIST)}, ({carried},), (at(s, {DD_N}, k), at(s, {DD_T}, k), "
        f"at(s, {DPHI_N}, k), at(s, {DPHI_T}, k)), ({coef},))",
        *[f"        put(s, {L.out[q]}, k, new[{q}])" for q in range(ns)],
        f"        {S(OK)} = 1.0 if {_finite_all(new)} else 0.0", "", "",
        "@numba.njit(cache=True, error_model=\"numpy\")",
        "def chunk_update(m, s, dt, breakage):",
        "    chunk_kinematics(m, s, dt)",
        "    law_chunk(m, s)",
        "    chunk_loads(m, s, breakage)", "", "",
    ]
    # the argument lists: the particles' columns, the bonds', the schedule's
    columns = ["position", "velocity", "angular_velocity", "force", "torque", "i", "j",
               "radius", "coefficients", "stride", "sigma_max", "tau_max", "intact", "broke",
               "normal", *st, *(("image", "cell_matrix", "cell_velocity") if periodic else ())]

    def shift(matrix):  # + H image[b] (Hdot image[b]): periodic_bond_kinematics' sums
        if not periodic:
            return ""
        return (" + (" + " + ".join(f"{matrix}[u3 + np.uint64({c})] * image[r + np.uint64({c})]"
                                    for c in range(3)) + ")")
    schedule = ["visit", "block", "order", "colour_start", "status", "scratch", "ids"]
    block_args = ", ".join(["lo", "hi", "visit", *columns, "dt", "breakage", "s", "ids"])
    gather = [f"                s[({L.state[q]} + d) * STRIDE + k] = {st[q]}[r + u]"
              for q in range(ns) if kernel.along[q] is not None]
    scatter = [f"                {st[q]}[r + u] = s[({L.out[q]} + d) * STRIDE + k]"
               for q in range(ns)]
    lines += [
        "@numba.njit(cache=True, error_model=\"numpy\")",
        f"def law_block({block_args}):",
        "    bad, broken = -1, 0",
        "    t = lo",
        "    while t < hi:",
        "        m = 0",
        "        while t < hi and m < CHUNK:",
        "            b = visit[t]",
        "            t += 1",
        "            if intact[b]:",
        "                ids[m] = b",
        "                m += 1",
        "        for k in range(m):",
        "            b = np.uint64(ids[k])",
        "            p, q, r = row3(i[b]), row3(j[b]), row3(b)",
        "            for d in range(3):",
        "                u = np.uint64(d)",
        *(["                u3 = np.uint64(3) * u"] if periodic else []),
        *[f"                s[({r} + d) * STRIDE + k] = {a}[{x} + u]{extra}" for r, a, x, extra in (
            (XP, "position", "p", ""), (XQ, "position", "q", shift("cell_matrix")),
            (VP, "velocity", "p", ""), (VQ, "velocity", "q", shift("cell_velocity")),
            (WP, "angular_velocity", "p", ""), (WQ, "angular_velocity", "q", ""),
            (NPREV, "normal", "r", ""))],
        *gather,
        f"            for c in range({nc}):",
        f"                s[({L.coefficients} + c) * STRIDE + k] = coefficients[",
        "                    np.uint64(stride) * b + np.uint64(c)]",
        f"            {S(RB)} = radius[b]",
        f"            {S(SMAX)} = sigma_max[b]",
        f"            {S(TMAX)} = tau_max[b]",
        "        chunk_update(m, s, dt, breakage)",
        "        for k in range(m):",
        "            b = np.uint64(ids[k])",
        "            p, q, r = row3(i[b]), row3(j[b]), row3(b)",
        "            for d in range(3):",
        "                u = np.uint64(d)",
        f"                normal[r + u] = s[({NORMAL} + d) * STRIDE + k]",
        *scatter,
        f"            if bad < 0 and {S(OK)} == 0.0:",
        "                bad = ids[k]",
        f"            if {S(BREAKS)} != 0.0:",
        "                broke[b] = True",
        "                broken += 1",
        "                continue",
        "            for d in range(3):",
        "                u = np.uint64(d)",
        f"                force[p + u] += s[({FORCE} + d) * STRIDE + k]",
        f"                force[q + u] -= s[({FORCE} + d) * STRIDE + k]",
        f"                torque[p + u] += s[({TORQUE_I} + d) * STRIDE + k]",
        f"                torque[q + u] += s[({TORQUE_J} + d) * STRIDE + k]",
        "    return bad, broken", "", "",
    ]
    step_args = ", ".join([*columns, "dt", "breakage", *schedule])

    def blocks(dt, loop):  # the blocks by colour, those of a colour by worker
        call = ", ".join(["k * block", "min((k + 1) * block, nb)", "visit", *columns, dt,
                          "breakage", "scratch[w]", "ids[w]"])
        return ["    nb = i.shape[0]",
                "    workers = min(scratch.shape[0], max(1, order.shape[0]))",
                "    for c in range(colour_start.shape[0] - 1):",
                f"        for w in {loop}(workers):  # worker w: every workers-th block",
                "            for t in range(colour_start[c] + w, colour_start[c + 1], workers):",
                "                k = order[t]",
                f"                status[k, 0], status[k, 1] = law_block({call})"]
    lines += [
        "@numba.njit(cache=True, error_model=\"numpy\", parallel=True)",
        f"def law_step_parallel({step_args}):",
        *blocks("dt", "numba.prange"), "", "",
    ]
    mrow = ", ".join(f"{a}[b]" for a in mat)
    lines += [
        "@numba.njit(cache=True, error_model=\"numpy\")",
        f"def coefficient_table({', '.join([*mat, 'dt', *opt, 'out'])}):",
        f"    for b in range(out.shape[0] // {nc}):",
        f"        c = law_coefficients({', '.join([mrow, 'dt', *opt])})",
        *[f"        out[{nc} * b + {c}] = c[{c}]" for c in range(nc)], "", "",
    ]
    pass_args = ", ".join(["step", "time", "dt", "last_dt", *columns[:8], *mat, *opt,
                           *columns[8:10], "at", "varying", *columns[10:13], "intact_out",
                           "broke", "broken_time", *columns[14:], "breakage", *schedule])
    inner = ", ".join([*columns, "last_dt", "breakage", *schedule])
    # the serial pass runs its blocks itself: a call with thirty arrays costs
    # a small scene (the 4 bonds of the chain) a sixth of its pass
    for name, step in (("law_pass", blocks("last_dt", "range")),
                       ("law_pass_parallel", [f"    law_step_parallel({inner})"])):
        lines += [
            "@numba.njit(cache=True)",
            f"def {name}({pass_args}):",
            "    if at[0] != last_dt or varying:",
            f"        coefficient_table({', '.join([*mat, 'last_dt', *opt, 'coefficients'])})",
            "        at[0] = last_dt",
            *step,
            "    if breakage:",
            "        broken = 0",
            "        for k in range(status.shape[0]):",
            "            broken += status[k, 1]",
            "        if broken:",
            "            for b in range(broke.shape[0]):",
            "                if broke[b]:",
            "                    intact_out[b] = False",
            "                    broken_time[b] = time",
            "                    broke[b] = False",
            "    first = -1",
            "    for k in range(status.shape[0]):",
            "        if status[k, 0] >= 0 and (first < 0 or status[k, 0] < first):",
            "            first = status[k, 0]",
            "    return first", "", "",
        ]
    incs = "(row(increment_normal, b), row(increment_tangential, b), row(increment_twist, b), " \
        "row(increment_bend, b))"
    carried_rows = ", ".join("(0.0, 0.0, 0.0)" if kernel.along[q] is None else
                             f"split(rotated(T, row({st[q]}, b)), n, {kernel.along[q]})"
                             for q in range(ns))
    update_args = ", ".join(["position", "i", "j", "intact", "normal", "frame_rotation",
                             "increment_normal", "increment_tangential", "increment_twist",
                             "increment_bend", *mat, *opt, "dt", *st])
    lines += [
        "@numba.njit(cache=True, error_model=\"numpy\")",
        f"def law_update({update_args}):",
        "    bad = -1",
        "    for b in range(i.shape[0]):",
        "        if not intact[b]:",
        "            continue",
        "        T = frame_rotation[b]",
        "        n = row(normal, b)",
        "        rc = sub(row(position, j[b]), row(position, i[b]))",
        "        dist = math.sqrt(dot(rc, rc))",
        f"        new = law_apply(n, dist, ({carried_rows},), {incs},",
        f"                        law_coefficients({', '.join([mrow, 'dt', *opt])}))",
        *[f"        put_row({st[q]}, b, new[{q}])" for q in range(ns)],
        f"        if bad < 0 and not ({_finite_all(new)}):",
        "            bad = b",
        "    return bad", "",
    ]
    return "\n".join(lines)


#: generated modules loaded in this process, by (kernel, options, coefficients)
_PASSES: dict = {}


def law_pass(kernel, n_options, n_coefficients, periodic=False):
    """The generated module of the fused pass of ``kernel`` (a
    :class:`systems.bond_laws.BondKernel`) with ``n_options`` law options and
    ``n_coefficients`` coefficients per bond (cached across processes,
    :func:`engine.stretch.generated`). Its functions, every (n, 3) column
    flat (3 n,):

    ``law_pass(step, time, dt, last_dt, position, velocity, angular_velocity,
    force, torque, i, j, radius, *material, *options, coefficients, stride,
    at, varying, sigma_max, tau_max, intact, intact_out, broke, broken_time,
    normal, *state, breakage, visit, block, order, colour_start, status,
    scratch, ids)`` (and ``law_pass_parallel``): the step kernel of
    systems.bond_step.BondStep. The coefficients, n_coefficients per row,
    bond b's at row b ``stride`` / n_coefficients (``stride`` 0: one row for
    all, the bonds' material being uniform; n_coefficients: a row per bond),
    are refreshed from the first rows of the material columns when the span
    ``last_dt`` differs from ``at[0]`` (the span they were made for; NaN:
    never) or every step if ``varying``. Then every block of ``block`` consecutive bonds of the
    visiting order ``visit`` (a permutation) runs: blocks by colour
    (``order``: the blocks sorted by colour, ``colour_start``: where each
    colour begins), the blocks of one colour in parallel (they share no
    particle, so every particle receives its loads in the same order whatever
    the thread count: deterministic, race-free), worker w with its own
    chunk scratch ``scratch[w]`` (ROWS * STRIDE,) and ``ids[w]`` (CHUNK,).
    A block gathers chunks of CHUNK intact bonds into the scratch and
    updates them in three loops without branches or calls (SIMD over bonds):
    :func:`chunk_kinematics` (motion with the series; the rare bonds the
    series does not cover, turning by more than 0.02 rad in the step or by a
    half turn, then again with the general formulas), the generated
    ``law_chunk`` (the kernel's apply) and :func:`chunk_loads` (the breakage
    check, the loads); then in visit order it writes the state back and adds
    the loads into the particles (the order of the unvectorised pass: the
    same bits). Bonds that broke are
    flagged (``intact_out`` False, ``broken_time`` = ``time``; ``intact_out``
    is ``intact`` where breakage writes it, otherwise any writable array of
    its type). ``status`` (blocks, 2) holds per block the first non-finite
    bond and the count that broke; returns the first bond gone non-finite, or
    -1.

    ``law_update(position, i, j, intact, normal, frame_rotation, increment_*
    (4), *material, *options, dt, *state)``, (n, 3) columns as they are: the
    same law unfused, from the kinematics' work columns (the law's reference
    update, BondLaw.update). ``coefficient_table(*material, dt, *options,
    out)``: the coefficients of the first len(out) / n_coefficients bonds.
    A state vector whose ``along`` is None is written only: not gathered,
    and apply receives zeros for it.

    ``periodic``: the pass in a periodic cell, three more arguments after
    the state (law_pass's and law_step_parallel's, and law_block's): ``image`` (3 nb,)
    int64, bond b's image k of particle j, and ``cell_matrix``,
    ``cell_velocity`` (9,), H and Hdot row by row: particle j is gathered at
    x_j + H k moving at v_j + Hdot k (the sums of
    bond_kinematics.periodic_bond_kinematics: the same bits).
    """
    key = (kernel, n_options, n_coefficients, periodic)
    if key not in _PASSES:
        text = pass_source(kernel, n_options, n_coefficients, periodic)
        _PASSES[key] = generated(text, [kernel.coefficients, kernel.apply], "bondpass")
    return _PASSES[key]
