"""What the peer drivers share, with each other and with viscobond's side of
the benchmark: chunked timing and the measures the codes are compared on.

numpy only: the drivers import this file as a plain module (``import
common``, from their own folder) under YADE's and LAMMPS's Pythons, where
viscobond is not installed; viscobond's side imports it as
``viscobond.studies.peers.common``.
"""

from __future__ import annotations

import time

import numpy as np


def chunks(steps, repeats):
    """``repeats`` chunk sizes (at most ``steps`` of them, at least 1) summing
    to ``steps``, the first ones one step longer when it does not divide.

    >>> chunks(10, 3), chunks(2, 5), chunks(0, 3)
    ([4, 3, 3], [1, 1], [0])
    """
    steps, repeats = int(steps), max(1, min(int(repeats), int(steps)))
    return [steps // repeats + (k < steps % repeats) for k in range(repeats)]


def timed(advance, sizes, after=None):
    """Call ``advance(n)`` for each chunk size n, timing each call: (wall
    seconds, CPU seconds) per chunk. ``after(k)``, if given, runs untimed
    after chunk k (a sample of the state)."""
    walls, cpus = [], []
    for k, n in enumerate(sizes):
        start, cpu = time.perf_counter(), time.process_time()
        advance(n)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
        if after is not None:
            after(k)
    return walls, cpus


def median_wall(walls, sizes, steps):
    """The median chunk's time per step, times ``steps`` [s] (0 for no steps)."""
    per_step = [w / n for w, n in zip(walls, sizes) if n]
    return float(np.median(per_step) * steps) if per_step else 0.0


def kinetic_energy(mass, inertia, velocity, angular_velocity):
    """sum 1/2 m |v|^2 + 1/2 I |w|^2 [J], per-particle (or scalar) m and I."""
    v, w = np.asarray(velocity, float), np.asarray(angular_velocity, float)
    return float(np.sum(0.5 * np.asarray(mass) * np.sum(v * v, axis=-1))
                 + np.sum(0.5 * np.asarray(inertia) * np.sum(w * w, axis=-1)))


def contact_counts(position, radius, bonded, wall_point=(0.0, 0.0, 0.0),
                   wall_normal=(0.0, 0.0, 1.0), block=512):
    """Contacts of a state, by geometry alone, the same measure for every code:
    (pairs of particles whose spheres overlap and that are not in ``bonded``,
    particles overlapping the wall).

    position : (n, 3) [m]; radius : (n,) [m]; bonded : (nb, 2) int, the pairs
    still bonded (either order); the wall is the plane through ``wall_point``
    of unit normal ``wall_normal``, the particles on its positive side.
    All pairs are tested, ``block`` rows at a time (O(n^2): for the small
    scenes of the benchmark).

    >>> x = [[0, 0, 1], [1.5, 0, 1], [3, 0, 1], [9, 0, 0.5]]
    >>> contact_counts(x, [1, 1, 1, 1], [(0, 1)])
    (1, 1)
    """
    x = np.asarray(position, float)
    r = np.asarray(radius, float)
    n = len(x)
    bonded = np.asarray(bonded, np.int64).reshape(-1, 2)
    keys = np.sort(bonded, axis=1)
    bonded_keys = set((keys[:, 0] * n + keys[:, 1]).tolist())
    pairs = 0
    for lo in range(0, n, block):
        d = np.linalg.norm(x[lo:lo + block, None, :] - x[None, :, :], axis=2)
        i, j = np.nonzero(d < r[lo:lo + block, None] + r[None, :])
        i = i + lo
        keep = i < j
        pairs += sum(1 for k in (i[keep] * n + j[keep]).tolist() if k not in bonded_keys)
    height = (x - np.asarray(wall_point, float)) @ np.asarray(wall_normal, float)
    return int(pairs), int(np.count_nonzero(height < r))
