"""ContactForce: unbonded particle-particle, particle-wall and particle-mesh
contacts; WallMotion and MeshMotion: the prescribed motion of walls and meshes."""

from __future__ import annotations

import numpy as np

from viscobond.engine.system import System
from viscobond.systems.contact_laws import ContactLaw
from viscobond.engine.pipeline import flag
from viscobond.systems.kernels.bond_kinematics import NO_CELL
from viscobond.systems.kernels.contact_laws import contact_step
from viscobond.systems.kernels.mesh import mesh_contacts, mesh_motion

#: the wall arguments of contact_step without walls
_NO_WALLS = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64),
             np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)),
             np.zeros((0, 3)))
#: the bond arguments of contact_step without bonds (no pair is masked)
_NO_MASK = (np.zeros(0, np.int64), np.zeros(0, np.bool_))
_MESH_READS = ("meshes.origin", "meshes.velocity", "meshes.angular_velocity", "triangles.mesh",
               "triangles.vertices", "triangles.vertex_id", "mesh_contacts.particle",
               "mesh_contacts.triangle")
_MESH_WRITES = ("mesh_contacts.spring", "mesh_contacts.overlap", "mesh_contacts.force",
                "mesh_contacts.feature", "mesh_contacts.point")


class ContactForce(System):
    """Forces of the candidate contacts listed by a NeighbourSearch, with a
    contact law (:class:`systems.contact_laws.HertzMindlin` or
    :class:`~systems.contact_laws.LinearSpringDashpot`); walls, when the
    scene has them, with the same law, and the triangle meshes
    (:class:`components.meshes.Meshes`, :class:`~components.meshes.Triangles`)
    likewise, a sphere touching a mesh once per contact point whether on a
    face, an edge or a corner (:func:`systems.kernels.mesh.mesh_contacts`).
    A pair whose bond (``contacts.bond``) is intact is masked: no force.
    In a periodic cell a contact joins particle i to the image x_j + H k of
    particle j (k = ``contacts.image``, from the NeighbourSearch), moving
    at v_j + Hdot k.
    Loads go to the particles, the reactions to ``walls.force`` and
    ``meshes.force`` (and their moment about the mesh origin to
    ``meshes.torque``); each contact keeps its tangential spring.

    Dropped from the plan when every particle is fixed (nothing could move).

    >>> from viscobond.systems.contact_laws import HertzMindlin
    >>> ContactForce(HertzMindlin(young=1e8, poisson=0.3))  # doctest: +ELLIPSIS
    ContactForce(HertzMindlin(young=100000000.0, poisson=0.3, ...))
    """

    requires = ("particles",)
    periodic = bonded = False  # (instances pickled before the options existed)
    writes = ("contacts.spring", "contacts.overlap", "contacts.force")
    accumulates = ("particles.force", "particles.torque")
    _PARTICLES = ("particles.position", "particles.velocity", "particles.angular_velocity",
                  "particles.radius", "particles.mass")

    def __init__(self, law, trigger=None):
        super().__init__(trigger)
        if not isinstance(law, ContactLaw):
            hint = f" (a class: did you mean {law.__name__}(...)?)" if isinstance(law, type) else ""
            raise TypeError(f"ContactForce.law: expected a contact law such as "
                            f"HertzMindlin(young=..., poisson=...), got {law!r}{hint}")
        self.law = law
        self.reads = (*self._PARTICLES, "contacts.i", "contacts.j")

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        if reason is None:
            p = tables["particles"]
            if np.all(p.fixed_translation & p.fixed_rotation):
                return "all particles are fixed"
        walls = "walls" in tables
        self.reads = (*self._PARTICLES, "contacts.i", "contacts.j",
                      *(("walls.point", "walls.normal", "walls.velocity",
                         "wall_contacts.wall", "wall_contacts.particle") if walls else ()))
        self.writes = (*type(self).writes, *(("wall_contacts.spring", "wall_contacts.overlap",
                                              "wall_contacts.force") if walls else ()))
        self.accumulates = (*type(self).accumulates, *(("walls.force",) if walls else ()))
        self.bonded = "bonds" in tables
        if self.bonded:  # the pairs of intact bonds are masked
            self.reads += ("contacts.bond", "bonds.intact")
        self.periodic = "cell" in tables
        if self.periodic:
            self.reads += ("contacts.image", "cell.matrix", "cell.velocity")
        meshes = "triangles" in tables and len(tables["triangles"])
        if meshes:
            self.reads += _MESH_READS
            self.writes += _MESH_WRITES
            self.accumulates += ("meshes.force", "meshes.torque")
        self.compiled_step = not meshes  # the mesh contacts run from Python
        return reason

    def step_kernel(self, view):
        """Particle and wall contacts in one compiled step
        (:func:`systems.kernels.contact_laws.contact_step`)."""
        p, c = view.particles, view.contacts
        if self.periodic:
            cell = (c.image, view.cell.matrix[0], view.cell.velocity[0])
        else:
            cell = (NO_CELL[1], NO_CELL[0], NO_CELL[0])  # no image: H, Hdot unread
        if "walls.point" in self.reads:
            w, wc = view.walls, view.wall_contacts
            walls = (True, w.point, w.normal, w.velocity, wc.wall, wc.particle, wc.spring,
                     wc.overlap, wc.force, w.force)
        else:
            walls = (False, *_NO_WALLS)
        mask = (c.bond, view.bonds.intact) if self.bonded else _NO_MASK
        return contact_step, (p.position, p.velocity, p.angular_velocity, p.radius, p.mass, c.i,
                              c.j, *mask, *cell, c.spring, c.overlap, c.force, p.force, p.torque,
                              *walls, *self.law.arguments())

    def run(self, view):
        p = view.particles
        System.run(self, view)  # the particle and wall contacts: the compiled step
        args = self.law.arguments()
        if "triangles.vertices" in self.reads:
            m, t, mc = view.meshes, view.triangles, view.mesh_contacts
            mesh_contacts(p.position, p.velocity, p.angular_velocity, p.radius, p.mass, m.origin,
                          m.velocity, m.angular_velocity, t.mesh, t.vertices, t.vertex_id,
                          mc.particle, mc.triangle, mc.spring, mc.overlap, mc.force,
                          mc.feature, mc.point, p.force, p.torque, m.force, m.torque,
                          view.last_dt, *args)

    def __repr__(self):
        return f"ContactForce({self.law!r})"


class WallMotion(System):
    """Moves every wall with its prescribed velocity: point += velocity dt.
    Dropped from the plan when no wall moves, unless ``driven`` (a system
    such as :class:`systems.servo.Servo` sets the velocities during the run).

    >>> WallMotion()
    WallMotion()
    """

    requires = ("walls",)
    reads = ("walls.velocity",)
    writes = ("walls.point",)
    table, entity = "walls", "wall"
    driven = False  # (instances pickled before the option existed)

    def __init__(self, trigger=None, driven: bool = False):
        super().__init__(trigger)
        self.driven = flag(f"{self.name}.driven", driven)

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        if reason is None and not self.driven and not self._moving(tables[self.table]):
            return f"no {self.entity} moves"
        return reason

    @staticmethod
    def _moving(table):
        return np.any(table.velocity)

    def run(self, view):
        w = view.walls
        w.point += w.velocity * view.dt

    def __repr__(self):
        return f"{self.name}({'driven=True' if self.driven else ''})"


class MeshMotion(WallMotion):
    """Moves every mesh rigidly with its prescribed motion: its triangles
    turn by the exact rotation of angle |W| dt about the axis W
    (``meshes.angular_velocity``) through ``meshes.origin``, then translate
    with ``meshes.velocity`` dt, and so does the origin
    (:func:`systems.kernels.mesh.mesh_motion`). Dropped from the plan when no
    mesh moves, unless ``driven``.

    >>> MeshMotion(driven=True)
    MeshMotion(driven=True)
    """

    requires = ("meshes", "triangles")
    reads = ("meshes.velocity", "meshes.angular_velocity", "triangles.mesh")
    writes = ("meshes.origin", "triangles.vertices")
    table, entity = "meshes", "mesh"

    @staticmethod
    def _moving(table):
        return np.any(table.velocity) or np.any(table.angular_velocity)

    def run(self, view):
        m, t = view.meshes, view.triangles
        mesh_motion(view.dt, m.origin, m.velocity, m.angular_velocity, t.mesh, t.vertices)
