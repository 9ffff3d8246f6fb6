"""Cell-list kernels for finding pairs of nearby spheres."""

from __future__ import annotations

import numba
import numpy as np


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


@numba.njit(cache=True)
def max_displacement(position, reference):
    """Largest |position - reference| over rows [m]; (n, 3) float64 each."""
    worst = 0.0
    for p in range(position.shape[0]):
        d2 = 0.0
        for d in range(3):
            e = position[p, d] - reference[p, d]
            d2 += e * e
        worst = max(worst, d2)
    return np.sqrt(worst)


def verlet_pairs(position, radius, skin, capacity):
    """Pairs (p, q), p < q, with surface gap < skin, sorted; and the capacity
    used. The scan fills a preallocated buffer; when the buffer is too small it
    is grown and the scan redone, so callers never see an overflow."""
    position = np.ascontiguousarray(position, dtype=np.float64)
    if len(radius) < 2:
        return np.empty((0, 2), dtype=np.int64), capacity
    span = float(np.max(np.ptp(position, axis=0)))
    cell = max(2.0 * radius.max() + skin, span / len(radius) ** (1 / 3), 1e-300)
    while True:
        out = np.empty((capacity, 2), dtype=np.int64)
        count = _scan_gap_pairs(position, radius, skin, cell, out)
        if count <= capacity:
            break
        capacity = int(1.5 * count) + 16
    out = out[:count]
    return out[np.lexsort((out[:, 1], out[:, 0]))], capacity
