"""The Bonds table: solid bonds between pairs of particles."""

from __future__ import annotations

import numpy as np

from viscobond.engine.table import Column, Table, TableError

_VEC = dict(shape=(3,), default=0.0, check="finite")


class Bonds(Table):
    """Solid cylindrical bonds: one row per bond, between particles ``i`` and ``j``.

    Material data are columns, so every bond may differ and every bond law
    reads the same table. Besides each column's own check, the rows must
    bond two different particles, at most once, with a bond radius no larger
    than either particle's, and relaxation times viscosity / young and
    viscosity / G (G = young / (2 (1 + poisson))) that are normal floats > 0
    (a viscosity so small that they underflow would make the bond relax in
    no time): checked by the constructors (:meth:`add_pairs`), and before
    every run (against the particles as they are then, however the columns
    were changed). The four state
    vectors are the actions of the bond on particle ``i`` (SPEC.md). Bonds
    are never deleted: breakage clears ``intact`` and stamps
    ``broken_time``; the state vectors keep the values they had when the
    bond broke, and a broken bond transmits nothing.

    The kinematic work columns (``length``, ``frame_rotation`` and the four
    ``increment_*``) are written every step by :class:`systems.BondKinematics`.
    Columns only some pipelines use (those work columns but ``length``, the
    Kelvin-Voigt and Burgers state and moduli) are lazy: they take memory
    only once something reads or writes them (the fused Maxwell pass never
    does).

    Examples
    --------
    >>> from viscobond.components import Particles
    >>> p = Particles()
    >>> p.add(position=[[0, 0, 0], [2e-3, 0, 0]], radius=1e-3, density=2500.0)
    range(0, 2)
    >>> b = Bonds.from_pairs(p, [(0, 1)], radius_ratio=0.5, young=1e8, poisson=0.3)
    >>> float(b.length_init[0])  # surface length 2e-3 - 2 sqrt(1e-6 - 0.25e-6)
    0.000267949192431122...
    """

    name = "bonds"
    schema = (
        Column("i", dtype=np.int64, doc="first particle", check="nonnegative",
               refers="particles"),
        Column("j", dtype=np.int64, doc="second particle", check="nonnegative",
               refers="particles"),
        Column("radius", unit="m", doc="bond radius", check="positive"),
        Column("young", unit="Pa", doc="Young modulus", check="positive"),
        Column("poisson", doc="Poisson ratio", check="poisson"),
        Column("viscosity", unit="Pa s", default=np.inf, check="positive_or_inf",
               doc="dynamic viscosity (inf: elastic)"),
        Column("sigma_max", unit="Pa", default=np.inf, check="positive_or_inf",
               doc="tensile strength"),
        Column("tau_max", unit="Pa", default=np.inf, check="positive_or_inf",
               doc="shear strength"),
        Column("length_init", unit="m", doc="bond length at creation", check="positive"),
        Column("distance_init", unit="m", doc="centre distance at creation", check="positive"),
        Column("kelvin_young", unit="Pa", default=np.inf, check="positive_or_inf",
               doc="Young modulus of the Kelvin arm (Burgers)", lazy=True),
        Column("kelvin_viscosity", unit="Pa s", default=np.inf, check="positive_or_inf",
               doc="viscosity of the Kelvin arm (Burgers)", lazy=True),
        Column("force_normal", unit="N", doc="normal force on particle i", **_VEC),
        Column("force_tangential", unit="N", doc="tangential force on particle i", **_VEC),
        Column("moment_normal", unit="N m", doc="torsional moment on particle i", **_VEC),
        Column("moment_tangential", unit="N m", doc="bending moment on particle i", **_VEC),
        Column("spring_tangential", unit="N", doc="elastic part of the tangential force "
               "(Kelvin-Voigt)", **_VEC, lazy=True),
        Column("kelvin_normal", unit="m", doc="normal deformation of the Kelvin arm (Burgers)",
               **_VEC, lazy=True),
        Column("kelvin_tangential", unit="m",
               doc="tangential deformation of the Kelvin arm (Burgers)", **_VEC, lazy=True),
        Column("kelvin_twist", unit="rad",
               doc="torsional rotation of the Kelvin arm (Burgers, relax_moments)", **_VEC,
               lazy=True),
        Column("kelvin_bend", unit="rad",
               doc="bending rotation of the Kelvin arm (Burgers, relax_moments)", **_VEC,
               lazy=True),
        Column("image", shape=(3,), dtype=np.int64, default=0, lazy=True,
               doc="periodic image of particle j: the bond joins x_i to x_j + H image"),
        Column("intact", dtype=np.bool_, default=True, doc="bond transmits load"),
        Column("broken_time", unit="s", default=np.nan, doc="time the bond broke"),
        Column("normal", shape=(3,), check="finite",
               doc="unit vector from particle i to j at the last kinematics update"),
        Column("length", unit="m", doc="current bond length L_b"),
        Column("frame_rotation", shape=(3, 3), lazy=True,
               doc="rotation T of the bond frame over the step"),
        Column("increment_normal", shape=(3,), unit="m",
               doc="normal displacement increment of the step", lazy=True),
        Column("increment_tangential", shape=(3,), unit="m",
               doc="tangential displacement increment of the step", lazy=True),
        Column("increment_twist", shape=(3,), unit="rad",
               doc="torsional rotation increment of the step", lazy=True),
        Column("increment_bend", shape=(3,), unit="rad",
               doc="bending rotation increment of the step", lazy=True),
    )

    # -- constructors --------------------------------------------------------
    @classmethod
    def from_pairs(cls, particles, pairs, **options) -> "Bonds":
        """A table with one bond per explicit pair; see :meth:`add_pairs`."""
        bonds = cls()
        bonds.add_pairs(particles, pairs, **options)
        return bonds

    @classmethod
    def from_gap(cls, particles, tolerance, cell=None, **options) -> "Bonds":
        """A table bonding every pair whose surface gap is at most ``tolerance``
        [m] (across the boundary of a periodic ``cell`` too); see
        :meth:`add_within_gap`."""
        bonds = cls()
        bonds.add_within_gap(particles, tolerance, cell=cell, **options)
        return bonds

    def add_within_gap(self, particles, tolerance, cell=None, **options) -> range:
        """Bond every pair whose surface gap |x_j - x_i| - r_i - r_j is at most
        ``tolerance`` [m] (negative: only pairs overlapping by more than that).
        With a periodic ``cell`` (:class:`components.cell.Cell`) the pairs
        across its boundary too: each bond joins x_i to the minimum image
        x_j + H k within the gap, k kept in ``image``. Options as for
        :meth:`add_pairs`."""
        from viscobond.systems.kernels.neighbour_search import pairs_within_gap

        if not (isinstance(tolerance, (int, float, np.floating, np.integer))
                and not isinstance(tolerance, bool) and np.isfinite(tolerance)):
            raise TableError(f"Bonds.add_within_gap: tolerance must be a finite number [m], "
                             f"got {tolerance!r}")
        if cell is None:
            pairs = pairs_within_gap(particles.position, particles.radius, float(tolerance))
            return self.add_pairs(particles, pairs, **options)
        from viscobond.systems.kernels.periodic import pairs_within_gap_periodic
        from viscobond.systems.periodic import check_width

        check_width(cell, 2 * float(particles.radius.max()) + float(tolerance),
                    "Bonds.add_within_gap")
        pairs, image = pairs_within_gap_periodic(particles.position, particles.radius,
                                                 float(tolerance), cell.matrix[0],
                                                 cell.periodic[0])
        return self.add_pairs(particles, pairs, cell=cell, image=image, **options)

    def add_pairs(self, particles, pairs, *, young, poisson, radius=None, radius_ratio=None,
                  viscosity=np.inf, sigma_max=np.inf, tau_max=np.inf, kelvin_young=np.inf,
                  kelvin_viscosity=np.inf, length="surface", cell=None, image=None) -> range:
        """Bond explicit pairs of particles; return the range of the new rows.

        Parameters
        ----------
        particles : Particles
        pairs : (n, 2) int array of particle indices
        radius : float or (n,) array, optional
            Bond radius R_b [m].
        radius_ratio : float or (n,) array, optional
            R_b as a fraction of the smaller particle radius (give this or
            ``radius``).
        young, poisson, viscosity, sigma_max, tau_max : float or (n,) array
        kelvin_young, kelvin_viscosity : float or (n,) array
            The Kelvin arm of a Burgers bond (inf: no Kelvin arm).
        length : {"surface", "centre"}
            L_init as the distance between the points where the bond cylinder
            leaves the spheres (SPEC.md, the default) or, as MUSEN's elastic
            bond does, the centre distance.
        cell : Cell, optional
            The periodic cell of ``image``.
        image : (n, 3) int array, optional
            Each bond joins x_i to the image x_j + H image of particle j
            (H the matrix of ``cell``; default 0: x_j itself).
        """
        pairs = np.asarray(pairs)
        if pairs.size == 0:
            pairs = pairs.reshape(0, 2)
        if pairs.ndim != 2 or pairs.shape[1] != 2 or pairs.dtype.kind not in "iu":
            raise TableError(f"Bonds.pairs: expected an (n, 2) integer array, got "
                             f"shape {pairs.shape} of {pairs.dtype}")
        i, j = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
        n = len(particles)
        bad = np.flatnonzero((i < 0) | (i >= n) | (j < 0) | (j >= n))
        if bad.size:
            b = bad[0]
            raise TableError(f"Bonds.pairs: pair {b} is ({i[b]}, {j[b]}) but there are "
                             f"only particles 0..{n - 1}")
        bad = np.flatnonzero(i == j)
        if bad.size:
            raise TableError(f"Bonds.pairs: pair {bad[0]} bonds particle {i[bad[0]]} to itself")
        key = np.concatenate([np.sort(np.stack([self.i, self.j], 1), 1),
                              np.sort(pairs.astype(np.int64), 1)])
        _, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        if np.any(counts > 1):
            dup = key[first[counts > 1][0]]
            raise TableError(f"Bonds.pairs: particles ({dup[0]}, {dup[1]}) are bonded twice")
        if length not in ("surface", "centre"):
            raise TableError(f"Bonds.length: expected 'surface' or 'centre', got {length!r}")

        r1, r2 = particles.radius[i], particles.radius[j]
        if (radius is None) == (radius_ratio is None):
            raise TableError("Bonds.add_pairs: give exactly one of radius and radius_ratio")
        if radius is None:
            try:
                ratio = self._validated("radius", radius_ratio, len(i))
            except TableError as err:  # name what the user gave
                raise TableError(str(err).replace("Bonds.radius", "Bonds.radius_ratio")) from None
            rb = ratio * np.minimum(r1, r2)
        else:
            rb = self._validated("radius", radius, len(i))
        bad = np.flatnonzero(rb > np.minimum(r1, r2))
        if bad.size:
            b = bad[0]
            raise TableError(f"Bonds.radius: bond radius {rb[b]} of pair ({i[b]}, {j[b]}) is "
                             f"larger than the smaller particle radius {min(r1[b], r2[b])}")
        rc = particles.position[j] - particles.position[i]
        images = {}
        if image is not None:
            if cell is None:
                raise TableError("Bonds.add_pairs: an image needs the cell (cell=)")
            k = np.asarray(image)
            if k.shape != (len(i), 3) or k.dtype.kind not in "iu":
                raise TableError(f"Bonds.image: expected an ({len(i)}, 3) integer array, got "
                                 f"shape {k.shape} of {k.dtype}")
            if np.any(k[:, ~cell.periodic[0]]):
                raise TableError("Bonds.image: a non-zero image along an axis the cell does "
                                 "not repeat")
            rc = rc + k @ cell.matrix[0].T
            if np.any(k):  # else the lazy default: no memory
                images["image"] = k.astype(np.int64)
        d = np.linalg.norm(rc, axis=1)
        if length == "surface":
            length_init = bond_length(d, r1, r2, rb)
        else:
            length_init = d
        bad = np.flatnonzero(~(length_init > 0))
        if bad.size:
            b = bad[0]
            raise TableError(f"Bonds.length_init: pair ({i[b]}, {j[b]}) would have bond length "
                             f"{length_init[b]} <= 0 (the spheres overlap too much for a "
                             f"bond of radius {rb[b]}; try length='centre')")
        kelvin = {name: v for name, v in (("kelvin_young", kelvin_young),
                                          ("kelvin_viscosity", kelvin_viscosity))
                  if np.any(np.asarray(v) != np.inf)}  # else the lazy default: no memory
        _relaxation_times(*(self._validated(name, value, len(i)) for name, value in (
            ("viscosity", viscosity), ("young", young), ("poisson", poisson))), len(self))
        return self.add(i=i, j=j, radius=rb, young=young, poisson=poisson,
                        viscosity=viscosity, sigma_max=sigma_max, tau_max=tau_max,
                        length_init=length_init, distance_init=d, normal=rc / d[:, None],
                        **kelvin, **images)

    # -- consistency (see Table.validate) ------------------------------------------
    def _check_tables(self, tables):
        """Each bond joins two different particles, no two bonds the same
        ones, no bond is thicker than either of its particles (as they are
        now), and the relaxation times are normal floats."""
        i, j = self.i, self.j
        bad = np.flatnonzero(i == j)
        if bad.size:
            b = bad[0]
            raise TableError(f"Bonds.j: bond {b} bonds particle {i[b]} to itself "
                             f"(i = j = {i[b]})")
        n = len(tables["particles"])
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        key = np.multiply(lo, n, out=np.empty_like(lo))
        key += hi
        # bonds built by from_gap come sorted: then one comparison pass suffices
        if not np.all(key[1:] > key[:-1]):
            order = np.argsort(key, kind="stable")
            same = np.flatnonzero(key[order][1:] == key[order][:-1])
            if same.size:
                a, b = sorted(order[same[0]:same[0] + 2])
                raise TableError(f"Bonds.i, Bonds.j: bonds {a} and {b} both bond particles "
                                 f"({lo[a]}, {hi[a]}): particles are bonded twice")
        r = tables["particles"].radius
        rb = self.radius
        if rb.max() > r.min():  # else no bond can be too thick
            smaller = np.minimum(r[i], r[j])
            bad = np.flatnonzero(rb > smaller)
            if bad.size:
                b = bad[0]
                raise TableError(f"Bonds.radius: bond {b} has radius {rb[b]}, larger than the "
                                 f"smaller radius {smaller[b]} of its particles ({i[b]}, "
                                 f"{j[b]}) (were the particles changed after the bonds were "
                                 f"made?)")
        _relaxation_times(self.viscosity, self.young, self.poisson, 0)


def _relaxation_times(viscosity, young, poisson, first):
    """TableError for the first bond whose relaxation time, viscosity /
    young or viscosity / G (G = young / (2 (1 + poisson))), is 0 or
    subnormal (viscosity inf: elastic). The Kelvin arm's rates are
    Burgers.check's."""
    tiny = np.finfo(np.float64).tiny
    if not len(viscosity) or viscosity.min() == np.inf:
        return
    with np.errstate(all="ignore"):
        # the shortest time there could be first: nearly every table passes here
        if viscosity.min() / young.max() * min(1.0, 2 * (1 + poisson.min())) > 4 * tiny:
            return
        normal = viscosity / young
        tangential = normal * (2 * (1 + poisson))
    bad = np.flatnonzero((normal < tiny) | (tangential < tiny))
    if bad.size:
        b = bad[0]
        time, kind = ((tangential[b], "viscosity / G") if tangential[b] < normal[b]
                      else (normal[b], "viscosity / young"))
        raise TableError(
            f"Bonds.viscosity: bond {first + b} has viscosity {float(viscosity[b])!r} Pa s and "
            f"young {float(young[b])!r} Pa: its relaxation time {kind} = {float(time)!r} s is "
            f"zero or subnormal (below {float(tiny)!r} s), so the bond would relax in no time; "
            f"give a larger viscosity (inf: no viscous flow)")


def bond_length(distance, r1, r2, rb):
    """L_b = d - sqrt(r1^2 - R_b^2) - sqrt(r2^2 - R_b^2) (SPEC.md), in metres."""
    return distance - np.sqrt(r1**2 - rb**2) - np.sqrt(r2**2 - rb**2)
