"""The Particles table: rigid spheres."""

from __future__ import annotations

import numpy as np

from viscobond.engine.table import Column, Table, TableError


class Particles(Table):
    """Spheres: one row per particle.

    ``velocity`` and ``angular_velocity`` are the leapfrog half-step values
    between steps: the velocities that carried the particle from its previous
    position to the current one. A particle with ``fixed_translation``
    (``fixed_rotation``) keeps its velocity (angular velocity) whatever the
    forces: zero for a clamp, any other value for a prescribed motion.
    ``mass`` and ``inertia`` are derived when the particles are added; a
    radius or density set later leaves them as they are (set them too).

    Examples
    --------
    >>> p = Particles()
    >>> p.add(position=[0, 0, 1], radius=1e-3, density=2500.0, velocity=[1, 0, 0])
    range(0, 1)
    >>> p.add(position=[[0, 0, 0]], radius=1e-3, density=2500.0,
    ...       prescribed_velocity=[0, 0, -0.1])
    range(1, 2)
    >>> p.fixed_translation.tolist()
    [False, True]
    """

    name = "particles"
    schema = (
        Column("position", shape=(3,), unit="m", doc="centre position", check="finite"),
        Column("velocity", shape=(3,), unit="m s-1", default=0.0, check="finite",
               doc="velocity (leapfrog half-step value)"),
        Column("angular_velocity", shape=(3,), unit="rad s-1", default=0.0, check="finite",
               doc="angular velocity (leapfrog half-step value)"),
        Column("radius", unit="m", doc="sphere radius", check="positive"),
        Column("density", unit="kg m-3", doc="material density", check="positive"),
        Column("mass", unit="kg", doc="mass", check="positive"),
        Column("inertia", unit="kg m2", doc="moment of inertia about the centre",
               check="positive"),
        Column("force", shape=(3,), unit="N", default=0.0, accumulator=True,
               doc="total force of the step"),
        Column("torque", shape=(3,), unit="N m", default=0.0, accumulator=True,
               doc="total torque about the centre of the step"),
        Column("fixed_translation", dtype=np.bool_, default=False,
               doc="velocity is prescribed (kept), not integrated"),
        Column("fixed_rotation", dtype=np.bool_, default=False,
               doc="angular velocity is prescribed (kept), not integrated"),
    )

    def add(self, position, radius, density=None, mass=None, *, inertia=None,
            prescribed_velocity=None, prescribed_angular_velocity=None, **columns):
        """Append spheres; return the range of their indices.

        Give ``density`` or ``mass``, not both (the other is derived from the
        sphere's volume); ``inertia`` defaults to the solid sphere's
        2/5 m r^2. ``prescribed_velocity`` sets ``velocity`` and
        ``fixed_translation`` together (likewise
        ``prescribed_angular_velocity``); giving either of those columns as
        well is an error.
        """
        for value, velocity, flag in (
            (prescribed_velocity, "velocity", "fixed_translation"),
            (prescribed_angular_velocity, "angular_velocity", "fixed_rotation"),
        ):
            if value is not None:
                for name in (velocity, flag):
                    if name in columns:
                        raise TableError(f"Particles.add: give {name} or "
                                         f"prescribed_{velocity}, not both")
                columns[velocity] = value
                columns[flag] = True
        columns.update(position=position, radius=radius)
        given = {k: v for k, v in dict(density=density, mass=mass).items() if v is not None}
        n = self._count({**columns, **given})
        r = self._validated("radius", radius, n)
        volume = 4.0 / 3.0 * np.pi * r**3
        if len(given) != 1:
            # both would be stored as given, and disagree unless the user got them right
            raise TableError("Particles.add: give density or mass (the other is derived), "
                             f"got {'both' if given else 'neither'}")
        if mass is None:
            mass = self._validated("density", density, n) * volume
        else:
            density = self._validated("mass", mass, n) / volume
        if inertia is None:
            inertia = 0.4 * self._validated("mass", mass, n) * r**2
        return Table.add(self, density=density, mass=mass, inertia=inertia, **columns)
