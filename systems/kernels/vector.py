"""Small 3-vector helpers inlined into the kernels."""

import math
import types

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


# -- 3-vectors and rotations as tuples (registers, no arrays) ---------------------------
@numba.njit(cache=True, inline="always")
def row(a, k):
    """Row k of an (n, 3) array as a tuple."""
    return (a[k, 0], a[k, 1], a[k, 2])


@numba.njit(cache=True, inline="always")
def put(a, k, v):
    """Row k of an (n, 3) array = the tuple v."""
    a[k, 0], a[k, 1], a[k, 2] = v[0], v[1], v[2]


@numba.njit(cache=True, inline="always")
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@numba.njit(cache=True, inline="always")
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@numba.njit(cache=True, inline="always")
def scale(s, a):
    return (s * a[0], s * a[1], s * a[2])


@numba.njit(cache=True, inline="always")
def axpy(a, s, b):
    """a + s b."""
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


@numba.njit(cache=True, inline="always")
def vcross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(cache=True, inline="always")
def turn(w, q, v):
    """v turned by the unit quaternion (w, q): v + w t + q x t, t = 2 q x v."""
    t = scale(2.0, vcross(q, v))
    return add(axpy(v, w, t), vcross(q, t))


@numba.njit(cache=True, inline="always")
def compose(w1, q1, w2, q2):
    """The quaternion of 'turn by (w2, q2), then by (w1, q1)': (w1, q1) (w2, q2)."""
    c = vcross(q1, q2)
    return (w1 * w2 - dot(q1, q2),
            (w1 * q2[0] + w2 * q1[0] + c[0], w1 * q2[1] + w2 * q1[1] + c[1],
             w1 * q2[2] + w2 * q1[2] + c[2]))


@numba.njit(cache=True, inline="always")
def onto(m, n, general=True):
    """The unit quaternion of the shortest rotation taking unit vector m onto
    unit vector n (about m x n; a half turn about an axis normal to m when
    n = -m): (1 + m.n, m x n) normalised. ``general`` (a constant) False
    leaves out the half turn (no branch: a loop of it vectorises); the result
    is then right where m.n > -1 + 1e-12, which :func:`regular` tells."""
    c = dot(m, n)
    if not general or regular(c):
        a = vcross(m, n)
        f = 1.0 / math.sqrt(2.0 * (1.0 + c))
        return (1.0 + c) * f, scale(f, a)
    e = (1.0, 0.0, 0.0) if abs(m[0]) < 0.9 else (0.0, 1.0, 0.0)
    u = vcross(m, e)
    return 0.0, scale(1.0 / math.sqrt(dot(u, u)), u)


@numba.njit(cache=True, inline="always")
def regular(c):
    """Whether onto(m, n) with m.n = c is the rotation about m x n (not the half turn)."""
    return c > -1.0 + 1e-12


@numba.njit(cache=True, inline="always")
def matrix(w, q):
    """The rotation matrix of the unit quaternion (w, q) as a tuple of rows."""
    x, y, z = q
    return ((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
            (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
            (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)))


@numba.njit(cache=True, inline="always")
def rotated(T, v):
    """T v for a (3, 3) array or tuple of rows T and a tuple v."""
    return (T[0][0] * v[0] + T[0][1] * v[1] + T[0][2] * v[2],
            T[1][0] * v[0] + T[1][1] * v[1] + T[1][2] * v[2],
            T[2][0] * v[0] + T[2][1] * v[1] + T[2][2] * v[2])


@numba.njit(cache=True, inline="always")
def split(v, n, normal_part):
    """The component of v along the unit vector n (normal_part) or the rest."""
    s = dot(v, n)
    if normal_part:
        return scale(s, n)
    return axpy(v, -s, n)


def renamed(func, name):
    """A copy of the Python function ``func`` called ``name``: to compile one
    source twice (serial and parallel) with cache=True, since numba's cache
    file is named after the function, not after its compile options."""
    copy = types.FunctionType(func.__code__, func.__globals__, name, func.__defaults__,
                              func.__closure__)
    copy.__qualname__ = name
    copy.__doc__ = func.__doc__
    return copy
