"""NeighbourSearch: Verlet lists of candidate contacts, kept up to date at the
cost of what changed."""

from __future__ import annotations

import numpy as np

from viscobond.components.contacts import Contacts, MeshContacts, WallContacts
from viscobond.engine.pipeline import flag, number
from viscobond.engine.system import System
from viscobond.systems.kernels.periodic import build_periodic_pairs
from viscobond.systems.periodic import check_width
from viscobond.systems.kernels.neighbour_search import (build_mesh_pairs, build_pairs,
                                                        build_wall_pairs, displacement_spread,
                                                        mesh_approach, needs_python, same,
                                                        search_check, wall_approach)

_NO_INDEX = np.empty(0, dtype=np.int64)
_NO_FLAG = np.empty(0, dtype=np.bool_)
_NO_POINTS = np.empty((0, 3))


def _carry(table, source, **columns):
    """Replace the rows of ``table`` by ``columns``; every other stored column
    is taken from the old row ``source[k]`` (its default where -1)."""
    fresh = np.flatnonzero(source < 0)
    rows = np.where(source >= 0, source, 0) if len(table) else None
    for c in table.schema:
        if c.name in columns or c.name not in table._data:  # a lazy column never used
            continue
        if rows is None:
            columns[c.name] = c.empty(len(source))
            continue
        values = table._data[c.name].take(rows, axis=0)  # (a boolean mask: 9x slower)
        values[fresh] = c.empty(1)[0]
        columns[c.name] = values
    table.refill(**columns)  # the engine's own rows: valid


class NeighbourSearch(System):
    """Verlet lists of particle pairs whose surface gap is at most ``skin``
    [m] (the contacts table, sorted by (i, j)) and of particles within
    ``skin`` of a wall (wall_contacts, sorted by (wall, particle)), each
    built in one compiled pass (cell list, the bond of each bonded pair,
    history carried over). A bonded pair is listed with its bond
    (``contacts.bond``) and masked by ContactForce while the bond is intact,
    as LAMMPS masks its special bonds; ``include_bonded`` lists no bonds,
    so bonded pairs are contacts too (as MUSEN offers). Every other column
    of the contact tables is carried over per pair across rebuilds, so the
    tangential contact history survives them. The list's buffer grows by
    itself; there is no overflow to handle.

    What must be correct is only that every touching pair is listed; a list
    may hold more (ContactForce gives a pair with a gap no force and clears
    its spring). So each change costs only what it must:

    * A bond breaks: nothing changes. Its pair is listed if it was within
      the skin at the last build, and masked no more; if it was not, the
      rebuild test below holds for it as for any pair.
    * The particles move relative to each other: the pair list is rebuilt
      when max_p |d_p - c| > skin / 2, d_p the displacement of particle p
      since the last pair build and c the centre of the bounding box of the
      d_p. A common translation of the packing rebuilds nothing. No touching
      pair is missed: a pair (p, q) left out of the build had a gap
      g0 > skin, bonded or not. With x = x0 + d,

          |g - g0| = | |x0_q - x0_p + d_q - d_p| - |x0_q - x0_p| |
                  <= |d_q - d_p|                   (triangle inequality)
                   = |(d_q - c) - (d_p - c)| <= |d_q - c| + |d_p - c|
                  <= 2 max_k |d_k - c| <= skin,

      for any vector c, so g >= g0 - skin > 0: the pair does not touch.
    * Particles and walls approach: the wall list is rebuilt, on its own,
      when some particle-wall gap (x_p - point_w) . n_w - r_p has shrunk by
      more than the skin since the last wall build, i.e. when
      max_{w,p} (dpoint_w - d_p) . n_w > skin (dpoint_w: how far wall w
      moved, see WallMotion). A pair left out had a gap >= skin; while no
      gap shrank by more than skin, none is negative. Motion within a wall's
      plane, or away from it, changes nothing. The wall list is also
      rebuilt with every rebuild of the pair list: it costs little beside
      that one (n per wall, no cells), and the step that rebuilds it on its
      own, run from Python, costs much more.

    * Particles and meshes approach: the mesh list (mesh_contacts: pairs of
      a particle and a triangle of a :class:`components.meshes.Meshes` within
      ``skin``, sorted by (particle, triangle); triangles binned into the
      cells of the particles' grid, no all-pairs test) is rebuilt, on its
      own, when max_p |d_p| + max_v |d_v| > skin, d_v the displacement of
      the triangle corners since the last mesh build: a particle-triangle
      gap shrinks by at most |d_p| plus the largest displacement of a point
      of the triangle, and a rigid motion moves none farther than a corner.

    * In a periodic cell (:class:`components.cell.Cell`) the pairs are
      those of the minimum image, each with its image shift k
      (``contacts.image``: the contact joins x_i and x_j + H k;
      :func:`systems.kernels.periodic.build_periodic_pairs`). The cell may
      deform: with A = (H - H0) H0^-1 its affine change since the build and
      u_p = x_p - x0_p - A x0_p the displacement of p apart from it, the
      branch vector r = x_q + H k - x_p of any pair changed by
      (u_q - u_p) + A r0, so a pair that was out of reach by the skin
      (|r0| > R + skin, R = r_p + r_q <= 2 max r) still is while
      2 max_p |u_p - c| + |A| (2 max r + skin) <= skin (|A| the Frobenius
      norm, above the spectral one): the list is rebuilt past that. With
      a fixed cell this is the test above.

    A change these do not cover (particles added or removed, radii changed,
    bonds added or removed, a wall added or turned, triangles added or
    removed) rebuilds the lists it concerns.

    ``check=False`` rebuilds both lists every time the search runs, needed
    or not (LAMMPS's ``neigh_modify check no``): for tests and comparisons,
    the forces are the same either way.

    ``contacts.build`` holds what the lists were built from and the counts:
    ``count`` (runs that rebuilt a list), ``pair_count``, ``wall_count`` and
    ``mesh_count`` (rebuilds of each list).

    The search runs only when a later system reads its lists (a
    ContactForce); otherwise the plan drops it and it costs nothing.

    >>> NeighbourSearch(skin=1e-4)
    NeighbourSearch(skin=0.0001, include_bonded=False)
    """

    requires = ("particles",)
    provides = {"contacts": Contacts, "wall_contacts": WallContacts,
                "mesh_contacts": MeshContacts}
    restructures = ("contacts", "wall_contacts", "mesh_contacts")
    writes = ("contacts.i", "contacts.j", "wall_contacts.wall", "wall_contacts.particle",
              "mesh_contacts.particle", "mesh_contacts.triangle")
    on_demand = True
    check = True  # (instances pickled before the option existed)
    periodic = masks = False

    def __init__(self, skin: float, include_bonded: bool = False, trigger=None,
                 check: bool = True):
        super().__init__(trigger)
        self.skin = number("NeighbourSearch.skin", skin)
        if not (np.isfinite(self.skin) and self.skin > 0):
            raise ValueError(f"NeighbourSearch.skin: must be finite and > 0, got {skin!r}")
        self.include_bonded = flag("NeighbourSearch.include_bonded", include_bonded)
        self.check = flag("NeighbourSearch.check", check)

    def skip_reason(self, tables):
        # what it reads depends on the tables the scene has
        reads = ["particles.position", "particles.radius"]
        self.masks = "bonds" in tables and not self.include_bonded
        if self.masks:
            reads += ["bonds.i", "bonds.j", "bonds.intact"]
        if "walls" in tables:
            reads += ["walls.point", "walls.normal"]
        if "triangles" in tables:
            reads += ["triangles.vertices"]
        self.periodic = "cell" in tables
        if self.periodic:
            reads += ["cell.matrix", "cell.periodic"]
        self.reads = tuple(reads)
        self.writes = type(self).writes + (("contacts.bond",) if self.masks else ()) + (
            ("contacts.image",) if self.periodic else ())
        # the compiled check covers plain particle pairs and plane walls
        self.compiled_step = self.check and not self.periodic and "triangles" not in tables
        return super().skip_reason(tables)

    def step_kernel(self, view):
        """The per-step tests of :meth:`run` compiled
        (:func:`systems.kernels.neighbour_search.search_check`): a step on
        which run() would do something (rebuild a list, add the pairs of
        bonds that broke) is handed to run() (:meth:`kernel_failed`)."""
        p = view.particles
        last = view.contacts.table.build
        walls = view.walls if "walls.point" in self.reads else None
        if (last is None or "pair_count" not in last or last["particles"] != len(p)
                or last.get("bonds", -1) != self._bond_count(view)
                or (walls is not None and (last["walls"] is None
                                           or len(last["walls"]) != len(walls.point)))):
            return needs_python, ()  # run() builds: every step from Python until then
        if walls is None:
            wall_args = (False, _NO_POINTS, _NO_POINTS, _NO_POINTS, _NO_POINTS, p.position)
        else:
            wall_args = (True, walls.normal, last["normals"], walls.point, last["walls"],
                         last["wall_position"])
        return search_check, (self.skin, p.radius, last["radius"], p.position, last["position"],
                              *wall_args)

    def _bond_count(self, view):
        """The bonds the list masks (None: it masks none)."""
        return len(view.bonds.i) if self.masks else None

    def kernel_failed(self, view, status):
        return True  # the compiled check found work for run()

    def _cell_moved_apart(self, p, matrix, last) -> bool:
        """The rebuild test of the pair list in a deforming periodic cell
        (see the class docstring)."""
        x0 = last["position"]
        h0 = last.get("cell")
        if h0 is None or h0.shape != (3, 3):
            return True
        a = (matrix - h0) @ np.linalg.inv(h0)
        spread = displacement_spread(p.position - x0 @ a.T, x0) if a.any() else \
            displacement_spread(p.position, x0)
        return 2 * spread + np.linalg.norm(a) * (2 * float(p.radius.max()) + self.skin) \
            > self.skin

    def __repr__(self):
        return (f"NeighbourSearch(skin={self.skin!r}, include_bonded={self.include_bonded}"
                f"{'' if self.check else ', check=False'})")

    def run(self, view):
        p = view.particles
        contacts = view.contacts.table
        bonds = view.bonds if self.masks else None
        walls = view.walls if "walls.point" in self.reads else None
        triangles = view.triangles if "triangles.vertices" in self.reads else None
        n = len(p)
        last = contacts.build
        fresh = (not self.check or last is None or "pair_count" not in last
                 or last["particles"] != n or last.get("bonds", -1) != self._bond_count(view)
                 or not same(last["radius"], p.radius))
        pairs, wall_list = fresh, fresh and walls is not None
        mesh_list = fresh and triangles is not None
        if not fresh:
            if self.periodic:
                pairs = self._cell_moved_apart(p, view.cell.matrix[0], last)
            else:
                pairs = displacement_spread(p.position, last["position"]) > 0.5 * self.skin
            if walls is not None:
                point = last["walls"]
                wall_list = (pairs or point is None or len(point) != len(walls.point)
                             or not same(last["normals"], walls.normal)
                             or wall_approach(p.position, last["wall_position"], walls.point,
                                              point, walls.normal) > self.skin)
            if triangles is not None:
                corners = last.get("mesh_vertices")
                mesh_list = (corners is None or corners.shape != triangles.vertices.shape
                             or mesh_approach(p.position, last["mesh_position"],
                                              triangles.vertices, corners) > self.skin)
        if not (pairs or wall_list or mesh_list):
            return
        build = dict(particles=n, count=0, pair_count=0, wall_count=0, mesh_count=0,
                     capacity=8 * n, walls=None, normals=None, wall_position=None,
                     mesh_vertices=None, mesh_position=None)
        if last is not None:
            build.update(last)
            build["particles"] = n
        for key in ("intact", "appended"):  # (what older versions kept)
            build.pop(key, None)
        if pairs:
            bonded = (_NO_INDEX, _NO_INDEX, _NO_FLAG) if bonds is None else (
                bonds.i, bonds.j, bonds.intact)
            mask = {}
            if self.periodic:
                cell = view.cell
                check_width(cell, 2 * float(p.radius.max()) + self.skin, "NeighbourSearch")
                new, image, bond, source, build["capacity"] = build_periodic_pairs(
                    p.position, p.radius, self.skin, cell.matrix[0], cell.periodic[0], *bonded,
                    contacts.i, contacts.j, build["capacity"])
                mask["image"] = image
                build["cell"] = cell.matrix[0].copy()
            else:
                new, bond, source, build["capacity"] = build_pairs(
                    p.position, p.radius, self.skin, *bonded, contacts.i, contacts.j,
                    build["capacity"])
            if self.masks:
                mask["bond"] = bond
            _carry(contacts, source, i=new[:, 0], j=new[:, 1], **mask)
            build.update(position=p.position.copy(), radius=p.radius.copy(),
                         pair_count=build["pair_count"] + 1, bonds=self._bond_count(view))
        if wall_list:
            table = view.wall_contacts.table
            new, source = build_wall_pairs(p.position, p.radius, walls.point, walls.normal,
                                           self.skin, table.wall, table.particle)
            _carry(table, source, wall=new[:, 0], particle=new[:, 1])
            build.update(walls=walls.point.copy(), normals=walls.normal.copy(),
                         wall_position=p.position.copy(), wall_count=build["wall_count"] + 1)
        if walls is None:
            build.update(walls=None, normals=None, wall_position=None)
        if mesh_list:
            table = view.mesh_contacts.table
            new, source = build_mesh_pairs(p.position, p.radius, triangles.vertices, self.skin,
                                           table.particle, table.triangle)
            _carry(table, source, particle=new[:, 0], triangle=new[:, 1])
            build.update(mesh_vertices=triangles.vertices.copy(),
                         mesh_position=p.position.copy(), mesh_count=build["mesh_count"] + 1)
        if triangles is None:
            build.update(mesh_vertices=None, mesh_position=None)
        build["count"] += 1
        contacts.build = build
