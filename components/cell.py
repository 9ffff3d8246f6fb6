"""The periodic cell: a parallelepiped that repeats the scene along its edges."""

from __future__ import annotations

import numpy as np

from viscobond.engine.table import Column, Table, TableError


class Cell(Table):
    """A periodic cell (YADE's ``Cell``): one row, the 3x3 matrix ``matrix``
    H whose columns are the cell's edge vectors (an axis-aligned box of sides
    a, b, c is diag(a, b, c)), the cell's corner at the origin. Along the
    edges flagged in ``periodic`` the scene repeats: particle x has the
    images x + H k for integer k (k_d = 0 along a non-periodic edge).

    Positions stay unwrapped: nothing ever jumps a particle back into the
    cell. The neighbour search wraps them (reduced coordinates s = H^-1 x)
    and stores each contact's integer image shift (``contacts.image``); a
    bond's is fixed when it is made (``bonds.image``, see
    :meth:`components.Bonds.add_within_gap` with ``cell=``). Contacts and
    bonds see the branch vector x_j + H k - x_i and the relative velocity
    v_j + Hdot k - v_i.

    The cell deforms with the velocity gradient ``velocity_gradient`` L
    [1/s] (prescribed, or set by :class:`systems.servo.Servo` with
    ``cell=``): dH/dt = L H, advanced by :class:`systems.periodic.PeriodicLeapfrog`,
    which also carries the homogeneous (affine) part of the motion in the
    particles' velocities, as YADE's ``homoDeform`` velocity mode does.
    ``stress`` is the Love-Weber mean stress of the cell, written by
    :class:`systems.periodic.CellStress` when something reads it.

    >>> c = Cell.box([2.0, 3.0, 4.0], periodic=(True, True, False))
    >>> c.matrix[0].diagonal().tolist(), c.periodic[0].tolist()
    ([2.0, 3.0, 4.0], [True, True, False])
    >>> float(c.volume())
    24.0
    """

    name = "cell"
    schema = (
        Column("matrix", shape=(3, 3), unit="m", check="finite",
               doc="cell matrix H, its columns the edge vectors"),
        Column("periodic", shape=(3,), dtype=np.bool_, default=True,
               doc="whether the scene repeats along each edge"),
        Column("velocity_gradient", shape=(3, 3), unit="s-1", default=0.0, check="finite",
               doc="velocity gradient L of the cell: dH/dt = L H"),
        Column("applied_gradient", shape=(3, 3), unit="s-1", default=0.0, check="finite",
               doc="velocity gradient the particles' velocities carry (PeriodicLeapfrog's)"),
        Column("velocity", shape=(3, 3), unit="m s-1", default=0.0, check="finite",
               doc="rate of the cell matrix over the last step, (H_new - H_old) / dt"),
        Column("stress", shape=(3, 3), unit="Pa",
               doc="Love-Weber mean stress of the cell (tension positive)"),
    )

    @classmethod
    def box(cls, lengths, periodic=(True, True, True), velocity_gradient=None) -> "Cell":
        """An axis-aligned box cell of sides ``lengths`` [m] (3 values > 0),
        periodic along the flagged axes, deforming with ``velocity_gradient``
        [1/s] (3x3, default 0)."""
        lengths = np.asarray(lengths, dtype=np.float64)
        if lengths.shape != (3,) or not np.all(np.isfinite(lengths) & (lengths > 0)):
            raise TableError(f"Cell.box: lengths must be 3 finite values > 0, got "
                             f"{np.asarray(lengths).tolist()!r}")
        return cls.from_matrix(np.diag(lengths), periodic, velocity_gradient)

    @classmethod
    def from_matrix(cls, matrix, periodic=(True, True, True), velocity_gradient=None) -> "Cell":
        """A cell of matrix ``matrix`` (3x3, its columns the edge vectors,
        right-handed: det > 0)."""
        h = np.asarray(matrix, dtype=np.float64)
        if h.shape != (3, 3) or not np.all(np.isfinite(h)):
            raise TableError(f"Cell.matrix: expected a finite 3x3 matrix, got {matrix!r}")
        if not np.linalg.det(h) > 0:
            raise TableError(f"Cell.matrix: the edge vectors must be right-handed and "
                             f"independent (det H > 0), got det {np.linalg.det(h)!r}")
        flags = np.asarray(periodic)
        if flags.shape != (3,) or flags.dtype != np.bool_:
            raise TableError(f"Cell.periodic: expected 3 booleans (x, y, z), got {periodic!r}")
        if not flags.any():
            raise TableError("Cell.periodic: no axis is periodic; a scene without a "
                             "periodic axis needs no cell")
        cell = cls()
        extra = {} if velocity_gradient is None else {"velocity_gradient": velocity_gradient}
        cell.add(matrix=h, periodic=flags, **extra)
        return cell

    def volume(self) -> float:
        """det H [m^3], as the triple product of the edges (exact for a box)."""
        h = self.matrix[0]
        return float(np.dot(h[:, 0], np.cross(h[:, 1], h[:, 2])))

    def _check_tables(self, tables):
        """One row; H right-handed; the cell wide enough for the minimum image."""
        if len(self) != 1:
            raise TableError(f"Cell: expected one row, got {len(self)}")
        h = self.matrix[0]
        if not np.linalg.det(h) > 0:
            raise TableError(f"Cell.matrix: det H = {np.linalg.det(h)!r}, must be > 0 "
                             f"(the cell collapsed or turned inside out)")
