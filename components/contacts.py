"""Tables of unbonded contacts and walls."""

from __future__ import annotations

import numpy as np

from viscobond.engine.table import Column, Table, TableError

_HISTORY = Column("spring", shape=(3,), unit="N", default=0.0,
                  doc="tangential spring force on the particle (contact history)")
_OVERLAP = Column("overlap", unit="m", doc="overlap of the surfaces (negative: a gap)")


class Contacts(Table):
    """Candidate particle-particle contacts: the Verlet list of
    :class:`systems.NeighbourSearch` (pairs closer than the skin), one row
    per pair i < j, sorted by (i, j). A bonded pair is listed with its bond
    (``bond``) and masked while that bond is intact: ContactForce gives it
    no force (overlap, spring and force 0), and it is a contact from the
    step after its bond breaks, with no history, without any change of the
    list (as LAMMPS masks its special bonds). The search rebuilds the rows;
    every other column is carried over per pair, so the tangential history
    survives rebuilds.
    """

    name = "contacts"
    #: What the last builds saw (positions, bonds, walls, capacity) and the
    #: counts of builds, or None (see :class:`systems.NeighbourSearch`).
    build = None
    schema = (
        Column("i", dtype=np.int64, doc="first particle", check="nonnegative",
               refers="particles"),
        Column("j", dtype=np.int64, doc="second particle", check="nonnegative",
               refers="particles"),
        _HISTORY,
        _OVERLAP,
        Column("force", shape=(3,), unit="N", doc="contact force on particle i"),
        Column("bond", dtype=np.int64, default=-1, lazy=True,
               doc="the bond joining the pair (-1: none): no force while it is intact"),
        Column("image", shape=(3,), dtype=np.int64, default=0, lazy=True,
               doc="periodic image of particle j: the contact is between x_i and x_j + H image"),
    )


class WallContacts(Table):
    """Candidate particle-wall contacts (particles within the skin of a wall)."""

    name = "wall_contacts"
    schema = (
        Column("wall", dtype=np.int64, doc="wall", check="nonnegative", refers="walls"),
        Column("particle", dtype=np.int64, doc="particle", check="nonnegative",
               refers="particles"),
        _HISTORY,
        _OVERLAP,
        Column("force", shape=(3,), unit="N", doc="contact force on the particle"),
    )


class MeshContacts(Table):
    """Candidate particle-triangle contacts: particles within the skin of a
    triangle of a mesh (see :class:`components.meshes.Meshes`), one row per
    pair, sorted by (particle, triangle) as built. Of the rows of one
    particle that touch, ContactForce keeps one per contact point (a sphere
    on the edge shared by two triangles, or on a vertex of a fan, touches
    the mesh once; see :func:`systems.kernels.mesh.mesh_contacts`);
    ``feature`` says which part of its triangle a kept row touches, -1 for
    the rows not kept. The tangential history moves with the contact from
    one triangle to the next."""

    name = "mesh_contacts"
    schema = (
        Column("particle", dtype=np.int64, doc="particle", check="nonnegative",
               refers="particles"),
        Column("triangle", dtype=np.int64, doc="triangle", check="nonnegative",
               refers="triangles"),
        _HISTORY,
        _OVERLAP,
        Column("force", shape=(3,), unit="N", default=0.0, doc="contact force on the particle"),
        Column("feature", dtype=np.int64, default=-1,
               doc="part of the triangle touched: 0 face, 1-3 edges 01, 12, 20, 4-6 corners "
                   "0, 1, 2; -1 not a contact"),
        Column("point", shape=(3,), unit="m", default=0.0,
               doc="closest point of the triangle (of the last step it touched)"),
    )


class Walls(Table):
    """Infinite planes through ``point`` with unit ``normal`` pointing to the
    side where the particles are; each wall is the solid half-space behind
    its plane (a sphere that got behind it is pushed back out). They move
    with ``velocity`` (see
    :class:`systems.WallMotion`). ``force`` is the reaction: the total force
    the particles exert on the wall in the step.

    >>> w = Walls()
    >>> w.add(point=[0, 0, 0], normal=[0, 0, 2])
    range(0, 1)
    >>> w.normal[0].tolist()
    [0.0, 0.0, 1.0]
    """

    name = "walls"
    schema = (
        Column("point", shape=(3,), unit="m", doc="a point of the plane", check="finite"),
        Column("normal", shape=(3,), doc="unit normal towards the particles", check="unit"),
        Column("velocity", shape=(3,), unit="m s-1", default=0.0, check="finite",
               doc="prescribed velocity"),
        Column("force", shape=(3,), unit="N", default=0.0, accumulator=True,
               doc="force of the particles on the wall"),
    )

    def add(self, point, normal, **columns) -> range:
        """Append walls; ``normal`` is normalised."""
        return Table.add(self, point=point, normal=_unit(normal), **columns)

    def set(self, name, values) -> None:
        """Overwrite a column; a ``normal`` is normalised, as in :meth:`add`."""
        Table.set(self, name, _unit(values) if name == "normal" else values)


def _unit(normal):
    """``normal`` (3,) or (n, 3) scaled to unit length; TableError unless it
    is finite and non-zero."""
    try:
        n = np.asarray(normal, dtype=np.float64)
    except (TypeError, ValueError):
        raise TableError(f"Walls.normal: expected 3-vectors, got {normal!r}") from None
    if n.ndim not in (1, 2) or n.shape[-1] != 3:
        raise TableError(f"Walls.normal: expected shape (3,) or (n, 3), got {n.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        size = np.linalg.norm(n, axis=-1, keepdims=True)
    if not np.all(size > 0) or not np.all(np.isfinite(size)):
        raise TableError(f"Walls.normal: must be a finite non-zero vector, got {normal!r}")
    return n / size
