"""Sphere packings to build scenes from: regions, regular lattices and random
dense packings.

Every generator returns ``(position, radius)``: (n, 3) and (n,) float64 arrays
[m] of spheres lying fully inside a region, ready for
``Particles.add(position=position, radius=radius, density=...)`` and
``Bonds.from_gap(particles, tolerance, ...)``.

Examples
--------
>>> from viscobond.components import Bonds, Particles
>>> position, radius = simple_cubic(1e-3, 2e-3, Box([0, 0, 0], [6e-3, 6e-3, 4e-3]))
>>> particles = Particles()
>>> particles.add(position=position, radius=radius, density=2500.0)
range(0, 18)
>>> bonds = Bonds.from_gap(particles, 1e-9, radius_ratio=0.5, young=1e8, poisson=0.3)
>>> len(bonds)  # 3 x 3 x 2 spheres: 2 * 3 * 2 + 3 * 2 * 2 + 3 * 3 * 1 bonds
33
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from viscobond.systems.kernels.neighbour_search import pairs_within_gap
from viscobond.systems.kernels.packings import (BOX, CONVERGED, CYLINDER, FIRE_START, SPHERE,
                                      STEP_LIMIT, fire_relax, region_excess)

# -- regions -------------------------------------------------------------------


def _vector(value, name):
    v = np.array(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected 3 finite numbers, got {value!r}")
    return v


def _positive(value, name):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}") from None
    if not (v > 0.0 and math.isfinite(v)):
        raise ValueError(f"{name}: expected a positive finite number, got {value!r}")
    return v


class _Region:
    """What every region offers; subclasses set ``_kind``, ``_shape`` (the
    kernel's description, systems/kernels/packings.py), ``centre`` and
    ``volume``."""

    def _freeze(self):
        # an edit would not reach the kernel's description (_shape): forbid it
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.flags.writeable = False

    def excess(self, position, radius):
        """How far each sphere reaches outside the region.

        Parameters
        ----------
        position : (n, 3) array [m]
            Sphere centres.
        radius : float or (n,) array [m]
            Sphere radii.

        Returns
        -------
        (n,) float64 [m]
            The distance from each centre to the nearest centre at which the
            sphere would lie fully inside; 0 for spheres inside.
        """
        position = np.ascontiguousarray(position, dtype=np.float64).reshape(-1, 3)
        radius = np.ascontiguousarray(np.broadcast_to(np.asarray(radius, np.float64),
                                                      (len(position),)))
        out = np.empty(len(position))
        region_excess(self._kind, self._shape, position, radius, out)
        return out

    def contains(self, position, radius, tolerance=0.0):
        """Which spheres lie fully inside the region.

        Parameters
        ----------
        position : (n, 3) array [m]
            Sphere centres.
        radius : float or (n,) array [m]
            Sphere radii.
        tolerance : float [m]
            How far a sphere may reach outside and still count as inside.

        Returns
        -------
        (n,) bool
        """
        return self.excess(position, radius) <= tolerance

    def bounds(self):
        """The axis-aligned bounding box: ``(lo, hi)``, two (3,) float64 arrays [m]."""
        return self._bounds[0].copy(), self._bounds[1].copy()


class Box(_Region):
    """The axis-aligned box ``lo <= x <= hi``.

    Parameters
    ----------
    lo, hi : (3,) array [m]
        Opposite corners, ``lo < hi`` in every component.

    Examples
    --------
    >>> box = Box([0, 0, 0], [1, 2, 3])
    >>> box.contains([[0.5, 0.5, 0.5], [0.5, 0.5, 0.5]], [0.5, 0.6]).tolist()
    [True, False]
    >>> box.volume, box.centre.tolist()
    (6.0, [0.5, 1.0, 1.5])
    """

    def __init__(self, lo, hi):
        self.lo, self.hi = _vector(lo, "Box.lo"), _vector(hi, "Box.hi")
        if not np.all(self.lo < self.hi):
            raise ValueError(f"Box: expected lo < hi, got lo={lo!r}, hi={hi!r}")
        self._kind, self._shape = BOX, np.concatenate([self.lo, self.hi])
        self._bounds = (self.lo, self.hi)
        self.centre = 0.5 * (self.lo + self.hi)
        self.volume = float(np.prod(self.hi - self.lo))
        self._freeze()

    def __repr__(self):
        return f"Box(lo={self.lo.tolist()}, hi={self.hi.tolist()})"


class Sphere(_Region):
    """The ball ``|x - centre| <= radius``.

    Parameters
    ----------
    centre : (3,) array [m]
    radius : float [m]

    Examples
    --------
    >>> ball = Sphere([0, 0, 0], 1.0)
    >>> ball.contains([[0, 0, 0.5], [0, 0.5, 0.5]], 0.5).tolist()
    [True, False]
    >>> [a.tolist() for a in ball.bounds()]
    [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]
    """

    def __init__(self, centre, radius):
        self.centre = _vector(centre, "Sphere.centre")
        self.radius = _positive(radius, "Sphere.radius")
        self._kind, self._shape = SPHERE, np.append(self.centre, self.radius)
        self._bounds = (self.centre - self.radius, self.centre + self.radius)
        self.volume = 4.0 / 3.0 * math.pi * self.radius**3
        self._freeze()

    def __repr__(self):
        return f"Sphere(centre={self.centre.tolist()}, radius={self.radius})"


class Cylinder(_Region):
    """A solid circular cylinder.

    Parameters
    ----------
    centre : (3,) array [m]
        The middle of the axis.
    axis : (3,) array
        The axis direction, any length but zero.
    radius, height : float [m]

    Examples
    --------
    >>> can = Cylinder([0, 0, 0], [1, 1, 0], radius=1.0, height=4.0)
    >>> can.contains([[1.3, 1.3, 0], [0, 0, 0.9]], 0.1).tolist()
    [True, True]
    >>> can.contains([[1.4, 1.4, 0], [0, 0, 0.95]], 0.1).tolist()  # past an end, the side
    [False, False]
    >>> round(can.volume, 6)
    12.566371
    """

    def __init__(self, centre, axis, radius, height):
        self.centre = _vector(centre, "Cylinder.centre")
        axis = _vector(axis, "Cylinder.axis")
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise ValueError("Cylinder.axis: expected a nonzero vector")
        self.axis = axis / norm
        self.radius = _positive(radius, "Cylinder.radius")
        self.height = _positive(height, "Cylinder.height")
        self._kind = CYLINDER
        self._shape = np.concatenate([self.centre, self.axis, [self.radius, self.height]])
        half = (np.abs(self.axis) * 0.5 * self.height
                + self.radius * np.sqrt(np.maximum(0.0, 1.0 - self.axis**2)))
        self._bounds = (self.centre - half, self.centre + half)
        self.volume = math.pi * self.radius**2 * self.height
        self._freeze()

    def __repr__(self):
        return (f"Cylinder(centre={self.centre.tolist()}, axis={self.axis.tolist()}, "
                f"radius={self.radius}, height={self.height})")


# -- lattices ------------------------------------------------------------------

# Rectangular unit cells [spacing] and their sites: simple cubic, and hcp with
# close-packed layers normal to z, rows along x, stacked ABAB.
_CUBIC_CELL = np.ones(3)
_CUBIC_SITES = np.zeros((1, 3))
_LAYER = math.sqrt(2.0 / 3.0)
_ROW = math.sqrt(3.0) / 2.0
_HCP_CELL = np.array([1.0, 2.0 * _ROW, 2.0 * _LAYER])
_HCP_SITES = np.array([[0.0, 0.0, 0.0], [0.5, _ROW, 0.0],
                       [0.5, _ROW / 3.0, _LAYER], [0.0, 4.0 * _ROW / 3.0, _LAYER]])


def _lattice(cell, sites, radius, spacing, region):
    """The lattice spheres inside ``region``, anchored at its centre.

    Of the 8 anchorings that put a cell corner or a half-cell point (per axis)
    at the region's centre, the first keeping the most spheres wins: for a box
    that is the most a lattice of this orientation holds.
    """
    radius = _positive(radius, "radius")
    spacing = _positive(spacing, "spacing")
    lo, hi = region.bounds()
    # spheres touching the boundary are inside up to the round-off of their coordinates
    roundoff = 1e-12 * max(float(np.abs(lo).max()), float(np.abs(hi).max()), spacing)
    step = spacing * cell
    best = np.empty((0, 3))
    for shift in itertools.product((0.0, 0.5), repeat=3):
        origin = region.centre + np.multiply(shift, step)
        first = np.floor((lo + radius - origin) / step).astype(np.int64) - 1
        last = np.ceil((hi - radius - origin) / step).astype(np.int64)
        axes = [np.arange(a, b + 1) for a, b in zip(first, last, strict=True)]
        index = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 1, 3)
        # each coordinate from integers, so neighbour distances are exact to round-off
        x = (origin + spacing * (index * cell + sites)).reshape(-1, 3)
        x = x[region.contains(x, radius, roundoff)]
        if len(x) > len(best):
            best = x
    order = np.lexsort((best[:, 0], best[:, 1], best[:, 2]))
    return np.ascontiguousarray(best[order]), np.full(len(best), radius)


def simple_cubic(radius, spacing, region):
    """Equal spheres on a simple cubic lattice, filling a region.

    The lattice is axis-aligned and anchored at the region's centre (a site or
    the middle of a cell there, per axis, whichever keeps more spheres), so a
    box of k spacings plus one diameter per axis holds exactly (k + 1)^3.

    Parameters
    ----------
    radius : float [m]
        Sphere radius.
    spacing : float [m]
        Centre distance of neighbours (2 radius: touching; less: overlapping).
    region : Box, Sphere or Cylinder

    Returns
    -------
    position : (n, 3) float64 [m]
        Centres of the spheres lying fully inside (to round-off), sorted by z,
        then y, then x.
    radius : (n,) float64 [m]

    Examples
    --------
    >>> x, r = simple_cubic(0.5, 1.0, Box([0, 0, 0], [3, 2, 2]))
    >>> x.shape, float(r[0])
    ((12, 3), 0.5)
    >>> x[:3].tolist()
    [[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 0.5, 0.5]]
    """
    return _lattice(_CUBIC_CELL, _CUBIC_SITES, radius, spacing, region)


def periodic_cubic(radius, spacing, counts, periodic=(True, True, True)):
    """Equal spheres on a simple cubic lattice filling a periodic box: the
    cell of ``counts`` (3 ints >= 1) spacings per axis and the sites at
    (k + 1/2) spacing, k = 0 .. counts - 1, so the lattice continues across
    every periodic face at the same spacing.

    Returns ``(position, radius, cell)``: (n, 3) and (n,) float64 [m] sorted
    by z, then y, then x, and the :class:`components.cell.Cell` (an
    axis-aligned box periodic along ``periodic``), ready for
    ``Bonds.from_gap(particles, tolerance, cell=cell, ...)``.

    >>> x, r, cell = periodic_cubic(0.5, 1.0, (3, 3, 3))
    >>> x.shape, cell.matrix[0].diagonal().tolist()
    ((27, 3), [3.0, 3.0, 3.0])
    """
    from viscobond.components.cell import Cell

    radius = _positive(radius, "radius")
    spacing = _positive(spacing, "spacing")
    counts = np.asarray(counts)
    if counts.shape != (3,) or counts.dtype.kind not in "iu" or np.any(counts < 1):
        raise ValueError(f"counts: expected 3 integers >= 1, got {np.asarray(counts).tolist()!r}")
    axes = [np.arange(n) for n in counts]
    index = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    x = spacing * (index + 0.5)
    order = np.lexsort((x[:, 0], x[:, 1], x[:, 2]))
    cell = Cell.box(spacing * counts.astype(np.float64), periodic=tuple(bool(f) for f in periodic))
    return np.ascontiguousarray(x[order]), np.full(len(x), radius), cell


def hcp(radius, region, spacing=None):
    """Equal spheres on a hexagonal close-packed lattice, filling a region.

    Close-packed layers lie normal to z with rows along x, stacked ABAB;
    each sphere in the bulk has 12 neighbours at ``spacing`` (6 in its layer,
    3 above and 3 below, mirror images of each other) and none closer. The
    lattice is anchored at the region's centre as in :func:`simple_cubic`.

    Parameters
    ----------
    radius : float [m]
        Sphere radius.
    region : Box, Sphere or Cylinder
    spacing : float [m], optional
        Centre distance of neighbours; default 2 radius (touching).

    Returns
    -------
    position : (n, 3) float64 [m]
        Centres of the spheres lying fully inside (to round-off), sorted by z,
        then y, then x.
    radius : (n,) float64 [m]

    Examples
    --------
    >>> x, r = hcp(1.0, Sphere([0, 0, 0], 3.0))
    >>> len(x), round(float(np.linalg.norm(x[1] - x[0])), 12)
    (13, 2.0)
    """
    if spacing is None:
        spacing = 2.0 * _positive(radius, "radius")
    return _lattice(_HCP_CELL, _HCP_SITES, radius, spacing, region)


# -- random dense packings -----------------------------------------------------

#: The solids fraction :func:`random_dense` aims at when given neither a
#: fraction nor a count.
DEFAULT_FRACTION = 0.55


def _sampler(radius):
    """``radius`` (see :func:`random_dense`) as a function (rng, size) -> radii."""
    if callable(radius):
        return radius
    if isinstance(radius, tuple):
        if len(radius) != 2:
            raise ValueError("radius: expected a float, a (values, weights) pair or a "
                             f"callable, got a tuple of {len(radius)}")
        values = np.asarray(radius[0], dtype=np.float64).ravel()
        weights = np.asarray(radius[1], dtype=np.float64).ravel()
        if values.shape != weights.shape or values.size == 0:
            raise ValueError("radius: expected as many weights as values, got "
                             f"{weights.size} and {values.size}")
        if np.any(weights < 0) or not weights.sum() > 0 or not np.all(np.isfinite(weights)):
            raise ValueError(f"radius: weights must be finite, >= 0, not all 0: {weights}")
        p = weights / weights.sum()
        return lambda rng, size: rng.choice(values, size=size, p=p)
    value = _positive(radius, "radius")
    return lambda rng, size: np.full(size, value)


def _draw_radii(sample, rng, region, fraction, count):
    """Radii from ``sample``: ``count`` of them, or the longest run whose
    volume stays within ``fraction`` of the region's."""
    def draw(size):
        r = np.ascontiguousarray(sample(rng, size), dtype=np.float64)
        if r.shape != (size,):
            raise ValueError(f"radius: the sampler gave shape {r.shape} for size {size}")
        if not np.all((r > 0) & np.isfinite(r)):
            raise ValueError("radius: the sampler gave a radius that is not positive and finite")
        return r

    if count is not None:
        return draw(count)
    target = fraction * region.volume
    radii = []
    volume = 0.0
    batch = 256
    while True:
        r = draw(batch)
        cumulative = volume + np.cumsum(4.0 / 3.0 * np.pi * r**3)
        keep = int(np.searchsorted(cumulative, target, side="right"))
        radii.append(r[:keep])
        if keep < batch:
            return np.concatenate(radii)
        volume = float(cumulative[-1])
        batch *= 2


def _scatter(rng, region, radius):
    """Uniform random centres at which each sphere lies inside the region,
    by rejection from the bounding box shrunk by each radius."""
    lo, hi = region.bounds()
    position = np.empty((len(radius), 3))
    todo = np.arange(len(radius))
    tries = 1
    # doubling the tries per round up to 2**20 candidates at a time: some 5 million
    # tries for a last sphere, so acceptance rates down to about 1e-5 succeed
    for _ in range(24):
        r = radius[todo, None, None]
        x = lo + r + rng.random((todo.size, tries, 3)) * (hi - lo - 2 * r)
        inside = region.contains(x.reshape(-1, 3), np.repeat(radius[todo], tries))
        inside = inside.reshape(todo.size, tries)
        placed = inside.any(axis=1)
        position[todo[placed]] = x[placed, inside[placed].argmax(axis=1)]
        todo = todo[~placed]
        if not todo.size:
            return position
        tries = min(2 * tries, max(1, 2**20 // todo.size))
    raise ValueError(f"random_dense: found no place for a sphere of radius "
                     f"{radius[todo[0]]} in {region}")


def random_dense(region, radius, seed, *, fraction=None, count=None, tolerance=1e-3,
                 max_steps=100_000):
    """A random dense packing of spheres with a given size distribution.

    Radii are drawn from the distribution until their volume reaches
    ``fraction`` of the region's (or ``count`` of them), the centres are
    scattered uniformly over the region, overlapping freely, and the overlaps
    are then relaxed away: the harmonic overlap energy of pairs and of spheres
    against the region's boundary is minimised with FIRE
    (systems/kernels/packings.py), finding contacts with the cell list of
    systems/kernels/neighbour_search.py, until no two spheres overlap by
    ``tolerance`` times the smallest radius or more, all lying inside.

    The result is exactly reproducible for a given ``seed`` (and numpy, numba
    and machine). Sphere order is the order the radii were drawn in.

    How dense it gets depends on the walls: equal spheres in a box of 10
    diameters relax at fractions up to about 0.585 (0.58: about 1100 spheres,
    3000 FIRE steps, under a second), in a box of 20 diameters up to about
    0.61, in one of 5 diameters up to about 0.52.

    Parameters
    ----------
    region : Box, Sphere or Cylinder
    radius : float, (values, weights) or callable
        The size distribution [m]:

        - a float: all spheres alike;
        - a pair ``(values, weights)`` of equal-length sequences: radius
          ``values[k]`` with probability ``weights[k] / sum(weights)``;
        - a callable ``sample(rng, size)`` returning ``size`` radii drawn with
          the numpy Generator ``rng``, e.g.
          ``lambda rng, size: rng.uniform(1e-3, 2e-3, size)``.
    seed : int, numpy.random.SeedSequence or numpy.random.Generator
        Passed to :func:`numpy.random.default_rng` (a Generator is used, and
        advanced, as it is).
    fraction : float, optional
        Solids fraction to fill: total sphere volume over the region's volume
        (default :data:`DEFAULT_FRACTION`; the run of radii drawn stops before it
        would exceed it, so a first sphere larger than that gives none).
        Near random close packing (about 0.64 in bulk, less with walls close
        by) the relaxation jams and fails.
    count : int, optional
        The number of spheres instead of a fraction.
    tolerance : float
        Largest overlap accepted, as a fraction of the smallest radius.
    max_steps : int
        FIRE steps before giving up.

    Returns
    -------
    position : (n, 3) float64 [m]
    radius : (n,) float64 [m]

    Raises
    ------
    ValueError
        For a bad argument, or a sphere too large for the region.
    RuntimeError
        When the overlaps do not relax within ``max_steps`` (too dense).

    Examples
    --------
    >>> box = Box([0, 0, 0], [1e-2, 1e-2, 1e-2])
    >>> x, r = random_dense(box, (np.array([4e-4, 6e-4]), [3, 1]), seed=1, fraction=0.5)
    >>> round(float(np.sum(4 / 3 * np.pi * r**3) / box.volume), 2)
    0.5
    >>> bool(box.contains(x, r).all())
    True
    >>> from viscobond.systems.kernels.neighbour_search import pairs_within_gap
    >>> len(pairs_within_gap(x, r, -1e-3 * r.min()))  # pairs overlapping by 1e-3 r or more
    0
    """
    if fraction is not None and count is not None:
        raise ValueError("random_dense: give fraction or count, not both")
    if count is None:
        fraction = DEFAULT_FRACTION if fraction is None else float(fraction)
        if not 0.0 < fraction < 1.0:
            raise ValueError(f"random_dense: fraction must lie in (0, 1), got {fraction}")
    elif int(count) != count or count < 0:
        raise ValueError(f"random_dense: count must be a nonnegative integer, got {count!r}")
    else:
        count = int(count)
    tolerance = _positive(tolerance, "random_dense: tolerance")
    if int(max_steps) != max_steps or max_steps < 1:
        raise ValueError(f"random_dense: max_steps must be a positive integer, got {max_steps!r}")
    rng = np.random.default_rng(seed)
    r = _draw_radii(_sampler(radius), rng, region, fraction, count)
    if r.size == 0:
        return np.empty((0, 3)), r
    if not region.contains(region.centre, r.max())[0]:
        raise ValueError(f"random_dense: a sphere of radius {r.max()} does not fit in {region}")
    x = _scatter(rng, region, r)
    _relax(x, r, region, tolerance * r.min(), int(max_steps))
    return x, r


def _relax(position, radius, region, tolerance, max_steps):
    """Relax overlaps in place with :func:`systems.kernels.packings.fire_relax`,
    finding the pairs again whenever a sphere has moved half the skin."""
    # walls act on spheres inflated by the tolerance, so a converged sphere is inside
    margin = tolerance
    skin = 0.5 * float(np.median(radius))
    velocity = np.zeros_like(position)
    fire = np.array(FIRE_START)
    steps_left = max_steps
    while True:
        pairs = pairs_within_gap(position, radius, skin)
        status, steps, worst = fire_relax(position, velocity, radius, pairs, position.copy(),
                                          region._kind, region._shape, margin, skin,
                                          tolerance, fire, steps_left)
        steps_left -= steps
        if status == CONVERGED:
            return
        if status == STEP_LIMIT or steps_left <= 0:
            raise RuntimeError(
                f"random_dense: overlaps still {worst:.3g} m (allowed {tolerance:.3g} m) after "
                f"{max_steps} steps; the packing is too dense for {region}: ask for a lower "
                f"fraction or fewer spheres")
