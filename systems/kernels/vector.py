"""Small 3-vector helpers inlined into the kernels."""

import numba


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
    r0 = T[0, 0] * v[0] + T[0, 1] * v[1] + T[0, 2] * v[2]
    r1 = T[1, 0] * v[0] + T[1, 1] * v[1] + T[1, 2] * v[2]
    r2 = T[2, 0] * v[0] + T[2, 1] * v[1] + T[2, 2] * v[2]
    s = r0 * n[0] + r1 * n[1] + r2 * n[2]
    if normal_part:
        out[0], out[1], out[2] = s * n[0], s * n[1], s * n[2]
    else:
        out[0], out[1], out[2] = r0 - s * n[0], r1 - s * n[1], r2 - s * n[2]
