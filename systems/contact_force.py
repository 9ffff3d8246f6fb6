"""ContactForce: unbonded particle-particle and particle-wall contacts."""

from __future__ import annotations

import numpy as np

from viscobond.engine.system import System
from viscobond.systems.contact_laws import ContactLaw
from viscobond.systems.kernels.contact_laws import particle_contacts, wall_contacts


class ContactForce(System):
    """Forces of the candidate contacts listed by a NeighbourSearch, with a
    contact law (:class:`systems.contact_laws.HertzMindlin` or
    :class:`~systems.contact_laws.LinearSpringDashpot`); walls, when the
    scene has them, with the same law. Loads go to the particles, the
    reactions to ``walls.force``; each contact keeps its tangential spring.

    Dropped from the plan when every particle is fixed (nothing could move).

    >>> from viscobond.systems.contact_laws import HertzMindlin
    >>> ContactForce(HertzMindlin(young=1e8, poisson=0.3))  # doctest: +ELLIPSIS
    ContactForce(HertzMindlin(young=100000000.0, poisson=0.3, ...))
    """

    requires = ("particles",)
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
        return reason

    def run(self, view):
        p, c = view.particles, view.contacts
        args = self.law.arguments()
        particle_contacts(p.position, p.velocity, p.angular_velocity, p.radius, p.mass, c.i, c.j,
                          c.spring, c.overlap, c.force, p.force, p.torque, view.last_dt, *args)
        if "walls.point" in self.reads:
            w, wc = view.walls, view.wall_contacts
            wall_contacts(p.position, p.velocity, p.angular_velocity, p.radius, p.mass, w.point,
                          w.normal, w.velocity, wc.wall, wc.particle, wc.spring, wc.overlap,
                          wc.force, p.force, p.torque, w.force, view.last_dt, *args)

    def __repr__(self):
        return f"ContactForce({self.law!r})"


class WallMotion(System):
    """Moves every wall with its prescribed velocity: point += velocity dt.
    Dropped from the plan when no wall moves.

    >>> WallMotion()
    WallMotion()
    """

    requires = ("walls",)
    reads = ("walls.velocity",)
    writes = ("walls.point",)

    def skip_reason(self, tables):
        reason = super().skip_reason(tables)
        if reason is None and not np.any(tables["walls"].velocity):
            return "no wall moves"
        return reason

    def run(self, view):
        w = view.walls
        w.point += w.velocity * view.dt
