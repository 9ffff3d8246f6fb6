"""Small 3-vector helpers inlined into the kernels."""

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(cache=True, inline="always")
def cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@numba.njit(cache=True, inline="always")
def rotate_split(T, v, n, normal_part, out):
    """out = T v, keeping only its component along the unit vector n
    (normal_part) or dropping that component (not normal_part)."""
    r = np.empty(3)
    for a in range(3):
        r[a] = T[a, 0] * v[0] + T[a, 1] * v[1] + T[a, 2] * v[2]
    s = dot(r, n)
    for a in range(3):
        out[a] = s * n[a] if normal_part else r[a] - s * n[a]
