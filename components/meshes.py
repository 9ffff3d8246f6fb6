"""Triangle-mesh walls: the rigid bodies (Meshes) and their surfaces (Triangles)."""

from __future__ import annotations

import os

import numpy as np

from viscobond.engine.table import Column, Table, TableError


class Meshes(Table):
    """Rigid triangle-mesh walls: one row per mesh, its triangles in a
    :class:`Triangles` table. A mesh moves rigidly with the translation
    ``velocity`` and turns at ``angular_velocity`` about the axis through
    ``origin`` (see :class:`systems.contact_force.MeshMotion`): the surface
    velocity at x is ``velocity + angular_velocity x (x - origin)``, and
    ``origin`` moves with ``velocity``. A mesh is a surface, not a solid:
    spheres touch it on either side (its faces, edges and vertices; see
    :func:`systems.kernels.mesh.mesh_contacts`). ``force`` is the total force
    the particles exert on the mesh in the step and ``torque`` their total
    moment about ``origin``.

    >>> m = Meshes()
    >>> m.add(origin=[0, 0, 0], angular_velocity=[0, 2.0, 0])
    range(0, 1)
    >>> m.velocity[0].tolist()
    [0.0, 0.0, 0.0]
    """

    name = "meshes"
    schema = (
        Column("origin", shape=(3,), unit="m", default=0.0, check="finite",
               doc="point of the rotation axis (moves with the mesh)"),
        Column("velocity", shape=(3,), unit="m s-1", default=0.0, check="finite",
               doc="prescribed translation velocity"),
        Column("angular_velocity", shape=(3,), unit="rad s-1", default=0.0, check="finite",
               doc="prescribed angular velocity about origin"),
        Column("force", shape=(3,), unit="N", default=0.0, accumulator=True,
               doc="force of the particles on the mesh"),
        Column("torque", shape=(3,), unit="N m", default=0.0, accumulator=True,
               doc="moment of the particles' forces on the mesh about origin"),
    )


class Triangles(Table):
    """The triangles of the :class:`Meshes`: one row per triangle, its three
    corners ``vertices`` (moved by :class:`systems.contact_force.MeshMotion`)
    and their ``vertex_id``: corners that several triangles share carry
    one id, which is how the contact kernel knows that two triangles meet at
    an edge or a vertex (and counts a sphere touching them there once). Add
    them with :meth:`add_surface`.

    >>> t = Triangles()
    >>> t.add_surface(([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]],
    ...                [[0, 1, 2], [1, 3, 2]]), mesh=0)
    range(0, 2)
    >>> t.vertex_id.tolist()
    [[0, 1, 2], [1, 3, 2]]
    """

    name = "triangles"
    schema = (
        Column("mesh", dtype=np.int64, doc="mesh the triangle belongs to", check="nonnegative",
               refers="meshes"),
        Column("vertices", shape=(3, 3), unit="m", doc="corners (corner, xyz)", check="finite"),
        Column("vertex_id", shape=(3,), dtype=np.int64, check="nonnegative",
               doc="ids of the corners, shared by the triangles that meet there"),
    )

    def add_surface(self, surface, mesh: int) -> range:
        """Append the triangles of ``surface`` to mesh row ``mesh``; return
        their row range.

        ``surface`` is a file that ``pyvista.read`` reads (STL, OBJ, PLY,
        VTK ...), a ``pyvista.PolyData``, or a pair ``(points, faces)``:
        points (nv, 3) [m] and faces (nt, 3) indices into them. Polygons are
        split into triangles and coincident points merged (``triangulate``,
        ``clean``), so triangles sharing an edge or a corner share its ids.
        Corner ids continue after those already in the table.

        Raises TableError for an empty surface, a face index out of range, or
        a degenerate (zero-area) triangle, naming it.
        """
        points, faces = _surface(surface)
        if isinstance(mesh, (bool, np.bool_)) or not isinstance(mesh, (int, np.integer)):
            raise TableError(f"Triangles.add_surface: mesh must be a row index, got {mesh!r}")
        if not np.all(np.isfinite(points)):
            raise TableError("Triangles.add_surface: the points must be finite")
        corners = points[faces]
        area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0],
                                             corners[:, 2] - corners[:, 0]), axis=-1)
        scale = np.max(np.ptp(points, axis=0))
        bad = np.flatnonzero(~(area > 1e-24 * scale**2))
        if bad.size:
            raise TableError(f"Triangles.add_surface: triangle {int(bad[0])} is degenerate "
                             f"(area {area[bad[0]]!r}, corners {corners[bad[0]].tolist()})")
        first = int(self.vertex_id.max()) + 1 if len(self) else 0
        return self.add(mesh=mesh, vertices=corners, vertex_id=faces + first)


def _surface(surface):
    """(points (nv, 3) float64, faces (nt, 3) int64) of what add_surface takes."""
    import pyvista as pv

    if isinstance(surface, (str, os.PathLike)):
        path = os.fspath(surface)
        if not os.path.isfile(path):
            raise TableError(f"Triangles.add_surface: no such file {path!r}")
        surface = pv.read(path)
    if isinstance(surface, pv.DataSet):
        poly = surface if isinstance(surface, pv.PolyData) else surface.extract_surface()
        poly = poly.triangulate().clean()
        points = np.asarray(poly.points, dtype=np.float64)
        faces = np.asarray(poly.faces, dtype=np.int64).reshape(-1, 4)[:, 1:] if poly.n_cells \
            else np.empty((0, 3), np.int64)
    else:
        try:
            points, faces = surface
            points = np.asarray(points, dtype=np.float64)
            faces = np.asarray(faces)
        except (TypeError, ValueError):
            raise TableError(f"Triangles.add_surface: expected a file, a pyvista.PolyData "
                             f"or (points, faces), got {type(surface).__name__}") from None
        if points.ndim != 2 or points.shape[1] != 3:
            raise TableError(f"Triangles.add_surface: points must be (n, 3), got "
                             f"{points.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or faces.dtype.kind not in "iu":
            raise TableError(f"Triangles.add_surface: faces must be (n, 3) integer indices, "
                             f"got {faces.shape} {faces.dtype}")
        faces = faces.astype(np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= len(points)):
            row = int(np.flatnonzero((faces < 0).any(1) | (faces >= len(points)).any(1))[0])
            raise TableError(f"Triangles.add_surface: face {row} has {faces[row].tolist()}, "
                             f"but there are only points 0..{len(points) - 1}")
    if not len(faces):
        raise TableError("Triangles.add_surface: the surface has no triangles")
    return points, faces
