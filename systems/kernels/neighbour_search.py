"""Cell-list kernels for finding pairs of nearby spheres, and those of the
Verlet lists of systems/neighbour_search.py."""

from __future__ import annotations

import math

import numba
import numpy as np

from viscobond.systems.kernels.mesh import triangle_gap


@numba.njit(cache=True)
def _cell_sort(position, cell_size):
    """Bin particles into a grid of cubic cells.

    Returns (order, start, dims, origin): particle indices sorted by cell,
    ``start[c]:start[c + 1]`` the slice of ``order`` in cell ``c``, the grid
    dimensions (3,) int64 and the grid origin (3,) float64 [m].
    """
    n = position.shape[0]
    origin = np.empty(3)
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        lo = position[0, d]
        hi = position[0, d]
        for p in range(n):
            lo = min(lo, position[p, d])
            hi = max(hi, position[p, d])
        origin[d] = lo
        dims[d] = int((hi - lo) / cell_size) + 1
    cell = np.empty(n, dtype=np.int64)
    for p in range(n):
        c = 0
        for d in range(2, -1, -1):
            k = min(int((position[p, d] - origin[d]) / cell_size), dims[d] - 1)
            c = c * dims[d] + k
        cell[p] = c
    order = np.argsort(cell, kind="mergesort")
    ncell = dims[0] * dims[1] * dims[2]
    start = np.zeros(ncell + 1, dtype=np.int64)
    for p in range(n):
        start[cell[p] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    return order, start, dims, origin


@numba.njit(cache=True)
def _scan_gap_pairs(position, radius, tolerance, cell_size, out):
    """Visit pairs p < q with surface gap <= tolerance; fill ``out`` if it has
    room and return the count (call once with an empty ``out`` to size it)."""
    order, start, dims, origin = _cell_sort(position, cell_size)
    count = 0
    n = position.shape[0]
    cp = np.empty(3, dtype=np.int64)
    for p in range(n):
        for d in range(3):
            cp[d] = min(int((position[p, d] - origin[d]) / cell_size), dims[d] - 1)
        for dz in range(-1, 2):
            z = cp[2] + dz
            if z < 0 or z >= dims[2]:
                continue
            for dy in range(-1, 2):
                y = cp[1] + dy
                if y < 0 or y >= dims[1]:
                    continue
                for dx in range(-1, 2):
                    x = cp[0] + dx
                    if x < 0 or x >= dims[0]:
                        continue
                    c = x + dims[0] * (y + dims[1] * z)
                    for s in range(start[c], start[c + 1]):
                        q = order[s]
                        if q <= p:
                            continue
                        d2 = 0.0
                        for d in range(3):
                            e = position[q, d] - position[p, d]
                            d2 += e * e
                        if np.sqrt(d2) - radius[p] - radius[q] <= tolerance:
                            if count < out.shape[0]:
                                out[count, 0] = p
                                out[count, 1] = q
                            count += 1
    return count


def pairs_within_gap(position, radius, tolerance):
    """All pairs (p, q), p < q, whose surface gap |x_q - x_p| - r_p - r_q is at
    most ``tolerance`` [m].

    position : (n, 3) float64 [m]; radius : (n,) float64 [m].
    Returns an (npairs, 2) int64 array sorted lexicographically.
    """
    position = np.ascontiguousarray(position, dtype=np.float64)
    radius = np.ascontiguousarray(radius, dtype=np.float64)
    if len(radius) < 2:
        return np.empty((0, 2), dtype=np.int64)
    span = float(np.max(np.ptp(position, axis=0)))
    # cells no smaller than the largest interaction range, and not so many
    # that an empty grid dominates
    cell = max(2.0 * radius.max() + tolerance, span / max(len(radius), 1) ** (1 / 3), 1e-300)
    empty = np.empty((0, 2), dtype=np.int64)
    out = np.empty((_scan_gap_pairs(position, radius, tolerance, cell, empty), 2), np.int64)
    _scan_gap_pairs(position, radius, tolerance, cell, out)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


# -- the Verlet lists of systems/neighbour_search.py -----------------------------

@numba.njit(cache=True)
def _counting_grid(position, radius, skin):
    """Cell list of the search: cubic cells no smaller than the largest
    interaction range 2 max(r) + skin, and not so many that an empty grid
    dominates (at most about n of them).

    Returns (order, start, cell_of, dims, origin, cell): the particle indices
    sorted by cell (counting sort, so by index within a cell),
    ``start[c]:start[c + 1]`` the slice of ``order`` in cell ``c``, each
    particle's cell (3, n) int64, the grid dimensions (3,), its origin (3,)
    [m] and the cell size [m].
    """
    n = position.shape[0]
    origin = np.empty(3)
    top = np.empty(3)
    for d in range(3):
        origin[d] = position[0, d]
        top[d] = position[0, d]
    for p in range(n):
        for d in range(3):
            origin[d] = min(origin[d], position[p, d])
            top[d] = max(top[d], position[p, d])
    span = 0.0
    rmax = radius[0]
    for d in range(3):
        span = max(span, top[d] - origin[d])
    for p in range(n):
        rmax = max(rmax, radius[p])
    cell = max(2.0 * rmax + skin, span / n ** (1 / 3), 1e-300)
    dims = np.empty(3, dtype=np.int64)
    for d in range(3):
        dims[d] = int((top[d] - origin[d]) / cell) + 1
    cell_of = np.empty((3, n), dtype=np.int64)
    for p in range(n):
        for d in range(3):
            cell_of[d, p] = min(int((position[p, d] - origin[d]) / cell), dims[d] - 1)
    start, order = cell_order(cell_of, dims)
    return order, start, cell_of, dims, origin, cell


@numba.njit(cache=True)
def cell_order(cell_of, dims):
    """The particles sorted by cell (a counting sort): (start (cells + 1,),
    order (n,)), cell c's particles order[start[c]:start[c + 1]] in
    increasing index; cell_of (3, n) each particle's cell along each axis of
    the dims (3,) grid."""
    n = cell_of.shape[1]
    start = np.zeros(dims[0] * dims[1] * dims[2] + 1, dtype=np.int64)
    for p in range(n):
        start[cell_of[0, p] + dims[0] * (cell_of[1, p] + dims[1] * cell_of[2, p]) + 1] += 1
    for c in range(start.shape[0] - 1):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    for p in range(n):
        c = cell_of[0, p] + dims[0] * (cell_of[1, p] + dims[1] * cell_of[2, p])
        order[fill[c]] = p
        fill[c] += 1
    return start, order


@numba.njit(cache=True, inline="always")
def _before(a0, a1, b0, b1):
    """(a0, a1) < (b0, b1), lexicographically."""
    return a0 < b0 or (a0 == b0 and a1 < b1)


@numba.njit(cache=True)
def _sorted_rows(first, second):
    """The rows of (first, second) in lexicographic order (stable: equal keys
    keep their order): arange when they already are strictly increasing."""
    m = first.shape[0]
    strict = True
    for k in range(1, m):
        if not _before(first[k - 1], second[k - 1], first[k], second[k]):
            strict = False
            break
    if strict:
        return np.arange(m)
    top = 1
    for k in range(m):
        top = max(top, second[k] + 1)
    key = np.empty(m, dtype=np.int64)
    for k in range(m):
        key[k] = first[k] * top + second[k]
    return np.argsort(key, kind="mergesort")


@numba.njit(cache=True)
def _match(new, old_first, old_second):
    """For each row of ``new`` (m, 2), strictly increasing, the first row of
    the old table (old_first, old_second) with the same pair, or -1: a merge
    walk over the old rows in sorted order."""
    order = _sorted_rows(old_first, old_second)
    source = np.full(new.shape[0], -1, dtype=np.int64)
    a, no = 0, order.shape[0]
    for k in range(new.shape[0]):
        while a < no and _before(old_first[order[a]], old_second[order[a]], new[k, 0], new[k, 1]):
            a += 1
        if a < no and old_first[order[a]] == new[k, 0] and old_second[order[a]] == new[k, 1]:
            source[k] = order[a]
    return source


@numba.njit(cache=True)
def bonded_partners(n, bond_i, bond_j, intact):
    """The bonds as lists of partners per particle (CSR, each bond under both
    of its particles): particle p's partners are partner[head[p]:head[p + 1]],
    joined by the bonds bond[head[p]:head[p + 1]]; of several bonds joining
    one pair the intact ones come last (so a mark written in this order
    keeps one)."""
    head = np.zeros(n + 1, dtype=np.int64)
    for b in range(bond_i.shape[0]):
        head[bond_i[b] + 1] += 1
        head[bond_j[b] + 1] += 1
    for p in range(n):
        head[p + 1] += head[p]
    partner = np.empty(head[n], dtype=np.int64)
    bond = np.empty(head[n], dtype=np.int64)
    fill = head[:-1].copy()
    for sweep in range(2):  # the broken bonds, then the intact ones
        for b in range(bond_i.shape[0]):
            if intact[b] == (sweep == 1):
                for a, z in ((bond_i[b], bond_j[b]), (bond_j[b], bond_i[b])):
                    partner[fill[a]] = z
                    bond[fill[a]] = b
                    fill[a] += 1
    return head, partner, bond


@numba.njit(cache=True)
def build_pairs(position, radius, skin, bond_i, bond_j, intact, old_i, old_j, capacity):
    """The Verlet list of particle pairs in one pass: every pair p < q with
    surface gap |x_q - x_p| - r_p - r_q <= skin [m], in lexicographic order,
    for each the bond joining it (-1: none; an intact one where several
    do), by which ContactForce masks the pairs of intact bonds, and the row
    of the old list (old_i, old_j) holding the same pair (-1 for a new
    pair), whose history the caller carries over.

    position (n, 3), radius (n,) float64; bond_i, bond_j (nb,) int64 and
    intact (nb,) bool: the bonds (empty arrays: none); old_i, old_j (no,)
    int64, in any order (duplicates: the first row counts); capacity: the
    initial size of the pair buffer, grown here when full.

    Returns (pairs (m, 2) int64, bond (m,) int64, source (m,) int64,
    capacity used).
    """
    n = position.shape[0]
    out = np.empty((max(capacity, 16), 3), dtype=np.int64)  # i, j, bond
    count = 0
    if n >= 2:
        order, start, cell_of, dims, origin, cell = _counting_grid(position, radius, skin)
        head, partner, joins = bonded_partners(n, bond_i, bond_j, intact)
        mark = np.full(n, -1, dtype=np.int64)  # mark[q] == p: bond[q] joins p and q
        bond = np.empty(n, dtype=np.int64)
        # half the stencil: each pair once, from the earlier of its two cells
        # in cell order (or, in one cell, from the earlier particle): the cell
        # itself after p, then the forward cells (+x; +y with x -1..1; +z
        # with y, x -1..1), as slices of order over consecutive x cells
        lo = np.empty(5, dtype=np.int64)
        hi = np.empty(5, dtype=np.int64)
        for c in range(dims[0] * dims[1] * dims[2]):
            x, y, z = c % dims[0], (c // dims[0]) % dims[1], c // (dims[0] * dims[1])
            x0, x1 = max(x - 1, 0), min(x + 1, dims[0] - 1)
            slices = 0
            if x + 1 < dims[0]:
                lo[0], hi[0] = c + 1, c + 2
                slices = 1
            for dz, dy in ((0, 1), (1, -1), (1, 0), (1, 1)):
                if y + dy < 0 or y + dy >= dims[1] or z + dz >= dims[2]:
                    continue
                row = dims[0] * (y + dy + dims[1] * (z + dz))
                lo[slices], hi[slices] = row + x0, row + x1 + 1
                slices += 1
            for s0 in range(start[c], start[c + 1]):
                p = order[s0]
                for t in range(head[p], head[p + 1]):
                    mark[partner[t]] = p
                    bond[partner[t]] = joins[t]
                # room for every candidate: no test in the loop below (a buffer
                # that may grow there slows the loop by half)
                room = start[c + 1] - s0
                for k in range(slices):
                    room += start[hi[k]] - start[lo[k]]
                if count + room > out.shape[0]:
                    out = grown(out, count, count + room)
                for k in range(-1, slices):
                    first, last = (s0 + 1, start[c + 1]) if k < 0 else (start[lo[k]],
                                                                         start[hi[k]])
                    for s in range(first, last):
                        q = order[s]
                        a, b = min(p, q), max(p, q)
                        d2 = 0.0
                        for d in range(3):
                            e = position[b, d] - position[a, d]
                            d2 += e * e
                        reach = radius[a] + radius[b] + skin
                        # clearly out of reach (a margin far above round-off):
                        # no square root; else the exact test
                        if d2 > reach * reach * (1.0 + 1e-9):
                            continue
                        if np.sqrt(d2) - radius[a] - radius[b] <= skin:
                            out[count, 0] = a
                            out[count, 1] = b
                            out[count, 2] = bond[q] if mark[q] == p else -1
                            count += 1
        out = _lexsorted(out, count, n)
    pairs = out[:count, :2].copy()
    return pairs, out[:count, 2].copy(), _match(pairs, old_i, old_j), out.shape[0]


@numba.njit(cache=True)
def _lexsorted(out, count, n):
    """Rows 0..count-1 of ``out`` (i, j, ...) sorted by (i, j): a counting
    sort by i (i < n), then each i's handful of rows by j."""
    head = np.zeros(n + 1, dtype=np.int64)
    for k in range(count):
        head[out[k, 0] + 1] += 1
    for p in range(n):
        head[p + 1] += head[p]
    fill = head[:-1].copy()
    ranked = np.empty((count, out.shape[1]), dtype=out.dtype)
    for k in range(count):
        r = fill[out[k, 0]]
        fill[out[k, 0]] += 1
        for c in range(out.shape[1]):
            ranked[r, c] = out[k, c]
    row = np.empty(out.shape[1], dtype=out.dtype)
    for p in range(n):
        sort_rows(ranked, head[p], head[p + 1], row)
    return ranked


@numba.njit(cache=True)
def grown(out, count, need):
    """``out`` (rows, c) with twice ``need`` rows (plus 16), its first
    ``count`` kept."""
    grown = np.empty((2 * need + 16, out.shape[1]), dtype=out.dtype)
    grown[:count] = out[:count]
    return grown


@numba.njit(cache=True)
def sort_rows(out, first, count, row):
    """Rows first..count-1 of ``out`` (one particle's partners, a handful)
    in increasing order of column 1, whole rows moved (insertion sort;
    ``row`` (out.shape[1],) scratch)."""
    width = out.shape[1]
    for k in range(first + 1, count):
        for c in range(width):
            row[c] = out[k, c]
        m = k - 1
        while m >= first and out[m, 1] > row[1]:
            for c in range(width):
                out[m + 1, c] = out[m, c]
            m -= 1
        for c in range(width):
            out[m + 1, c] = row[c]


@numba.njit(cache=True)
def build_wall_pairs(position, radius, point, normal, skin, old_wall, old_particle):
    """The Verlet list of particle-wall pairs: (wall, particle), wall-major,
    whose gap (x_p - point_w) . normal_w - r_p is below ``skin`` [m], and for
    each the row of the old list (old_wall, old_particle) with the same pair
    or -1 (as :func:`build_pairs`)."""
    n, nw = position.shape[0], point.shape[0]
    near = np.empty((nw, n), dtype=np.bool_)
    count = 0
    for w in range(nw):
        for p in range(n):
            h = 0.0
            for d in range(3):
                h += (position[p, d] - point[w, d]) * normal[w, d]
            near[w, p] = h - radius[p] < skin
            if near[w, p]:
                count += 1
    out = np.empty((count, 2), dtype=np.int64)
    count = 0
    for w in range(nw):
        for p in range(n):
            if near[w, p]:
                out[count, 0] = w
                out[count, 1] = p
                count += 1
    return out, _match(out, old_wall, old_particle)


@numba.njit(cache=True)
def same(a, b):
    """Whether arrays a and b (of one ndim) have the same shape and values
    (a cheaper np.array_equal for the per-step checks)."""
    if a.shape != b.shape:
        return False
    fa, fb = a.ravel(), b.ravel()
    for k in range(fa.shape[0]):
        if fa[k] != fb[k]:
            return False
    return True


@numba.njit(cache=True)
def displacement_spread(position, reference):
    """max_p |d_p - c| [m], d_p = position - reference (n, 3), c the centre of
    the bounding box of the d_p: how far the packing moved apart from a
    common translation (0 for none; 0 for no rows)."""
    n = position.shape[0]
    if n == 0:
        return 0.0
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for p in range(n):
        for d in range(3):
            e = position[p, d] - reference[p, d]
            lo[d] = min(lo[d], e)
            hi[d] = max(hi[d], e)
    c = 0.5 * (lo + hi)
    worst = 0.0
    for p in range(n):
        d2 = 0.0
        for d in range(3):
            e = position[p, d] - reference[p, d] - c[d]
            d2 += e * e
        worst = max(worst, d2)
    return np.sqrt(worst)


@numba.njit(cache=True)
def wall_approach(position, reference, point, point_reference, normal):
    """The largest decrease of a particle-wall gap [m] since the reference
    state: max over walls w and particles p of (dpoint_w - d_p) . normal_w,
    d_p = position - reference, dpoint_w = point - point_reference (-inf
    when there is no pair)."""
    worst = -np.inf
    for w in range(point.shape[0]):
        s = 0.0
        for d in range(3):
            s += (point[w, d] - point_reference[w, d]) * normal[w, d]
        for p in range(position.shape[0]):
            h = 0.0
            for d in range(3):
                h += (position[p, d] - reference[p, d]) * normal[w, d]
            worst = max(worst, s - h)
    return worst


# -- the mesh list: particles near the triangles of the meshes --------------------

@numba.njit(cache=True)
def _mesh_cells(vertices, t, origin, dims, cell, reach, lo, hi):
    """The range of cells [lo, hi] (3,) int64 of the grid (origin, dims,
    cell) that the box of triangle ``t`` widened by ``reach`` overlaps;
    False when it misses the grid."""
    for d in range(3):
        a = min(vertices[t, 0, d], vertices[t, 1, d], vertices[t, 2, d]) - reach
        b = max(vertices[t, 0, d], vertices[t, 1, d], vertices[t, 2, d]) + reach
        f0, f1 = (a - origin[d]) / cell, (b - origin[d]) / cell
        if f1 < 0.0 or f0 >= dims[d]:
            return False
        lo[d] = max(0, int(math.floor(f0)))
        hi[d] = min(dims[d] - 1, int(math.floor(f1)))
    return True


@numba.njit(cache=True)
def build_mesh_pairs(position, radius, vertices, skin, old_particle, old_triangle):
    """The Verlet list of particle-triangle pairs: (particle, triangle),
    particle-major, whose gap (distance from the centre to the triangle
    minus the radius) is at most ``skin`` [m], and for each the row of the
    old list (old_particle, old_triangle) with the same pair or -1 (as
    :func:`build_pairs`).

    The triangles are binned into the cells of the particles' grid
    (:func:`_counting_grid`): triangle t goes to every cell whose centre is
    within half a cell diagonal plus max(r) + skin of it, so a particle
    tests only the triangles of its own cell (each once), and no pair is
    missed: a particle within r + skin of t lies in a cell whose centre is
    within half a diagonal of it.

    position (n, 3), radius (n,) float64; vertices (nt, 3, 3) float64 [m];
    old_particle, old_triangle (no,) int64. Returns (pairs (m, 2) int64,
    source (m,) int64).
    """
    n, nt = position.shape[0], vertices.shape[0]
    work = np.empty(3)
    if n == 0 or nt == 0:
        out = np.empty((0, 2), dtype=np.int64)
        return out, _match(out, old_particle, old_triangle)
    order, start, cell_of, dims, origin, cell = _counting_grid(position, radius, skin)
    rmax = radius[0]
    for p in range(n):
        rmax = max(rmax, radius[p])
    reach = rmax + skin + 0.5 * math.sqrt(3.0) * cell
    ncell = dims[0] * dims[1] * dims[2]
    head = np.zeros(ncell + 1, dtype=np.int64)
    lo = np.empty(3, dtype=np.int64)
    hi = np.empty(3, dtype=np.int64)
    centre = np.empty(3)
    members = np.empty(0, dtype=np.int64)
    for sweep in range(2):  # count, then fill (the triangles of a cell in order)
        fill = head[:-1].copy()
        for t in range(nt):
            if not _mesh_cells(vertices, t, origin, dims, cell, reach, lo, hi):
                continue
            for z in range(lo[2], hi[2] + 1):
                for y in range(lo[1], hi[1] + 1):
                    for x in range(lo[0], hi[0] + 1):
                        centre[0] = origin[0] + (x + 0.5) * cell
                        centre[1] = origin[1] + (y + 0.5) * cell
                        centre[2] = origin[2] + (z + 0.5) * cell
                        if triangle_gap(centre, vertices[t], work) > reach:
                            continue
                        c = x + dims[0] * (y + dims[1] * z)
                        if sweep == 0:
                            head[c + 1] += 1
                        else:
                            members[fill[c]] = t
                            fill[c] += 1
        if sweep == 0:
            for c in range(ncell):
                head[c + 1] += head[c]
            members = np.empty(head[ncell], dtype=np.int64)
    out = np.empty((16, 2), dtype=np.int64)
    count = 0
    for p in range(n):
        c = cell_of[0, p] + dims[0] * (cell_of[1, p] + dims[1] * cell_of[2, p])
        for d in range(3):  # in the buffer the cells' centres use: one compiled gap
            centre[d] = position[p, d]
        for s in range(head[c], head[c + 1]):
            t = members[s]
            if triangle_gap(centre, vertices[t], work) - radius[p] <= skin:
                if count == out.shape[0]:
                    grown = np.empty((2 * count, 2), dtype=np.int64)
                    grown[:count] = out[:count]
                    out = grown
                out[count, 0] = p
                out[count, 1] = t
                count += 1
    pairs = out[:count].copy()
    return pairs, _match(pairs, old_particle, old_triangle)


@numba.njit(cache=True)
def mesh_approach(position, reference, vertices, vertex_reference):
    """An upper bound [m] of how much any particle-triangle gap shrank since
    the reference state: max_p |d_p| + max_v |d_v|, d the displacements of
    the particles and of the triangle corners (a rigid motion moves no
    point of a triangle farther than its farthest corner)."""
    worst_p = 0.0
    for p in range(position.shape[0]):
        s = 0.0
        for d in range(3):
            e = position[p, d] - reference[p, d]
            s += e * e
        worst_p = max(worst_p, s)
    worst_v = 0.0
    for t in range(vertices.shape[0]):
        for c in range(3):
            s = 0.0
            for d in range(3):
                e = vertices[t, c, d] - vertex_reference[t, c, d]
                s += e * e
            worst_v = max(worst_v, s)
    return math.sqrt(worst_p) + math.sqrt(worst_v)


@numba.njit(cache=True)
def search_check(step, time, dt, last_dt, skin, radius, last_radius, position, last_position,
                 walls, normal, last_normal, point, last_point, wall_position):
    """The compiled step of NeighbourSearch: -1 where its run() would change
    nothing (the lists still hold every pair within reach), else 0: the
    step needs its Python run() (a rebuild). The same tests, through the
    same functions, as run(): the radii as at the last build, the packing
    moved apart by at most half the skin, and with ``walls`` the walls'
    normals unchanged and no particle closer to a wall than the skin by
    more than the skin."""
    if not same(last_radius, radius):
        return 0
    if displacement_spread(position, last_position) > 0.5 * skin:
        return 0
    if walls:
        if not same(last_normal, normal):
            return 0
        if wall_approach(position, wall_position, point, last_point, normal) > skin:
            return 0
    return -1


@numba.njit(cache=True)
def needs_python(step, time, dt, last_dt):
    """A compiled step that hands every step to its system's run() (status 0)."""
    return 0
