"""BondForce: a bond law's state update and its loads on the particles."""

from __future__ import annotations

import numpy as np

from viscobond.engine.system import System
from viscobond.systems.bond_laws.base import BondLaw
from viscobond.systems.kernels.bond_force import apply_bond_loads
from viscobond.systems.kernels.bond_kinematics import NO_CELL

_NONE = np.zeros(0, dtype=np.bool_)
#: what the loads read in a periodic cell (components.cell.Cell)
_CELL = ("cell.matrix", "bonds.image")


class BondForce(System):
    """Update every intact bond's state with ``law`` (default ``Maxwell()``)
    and apply the loads.

    The law (e.g. :class:`systems.bond_laws.Maxwell`) declares the bond
    columns it reads and the state columns it writes; this system adds them
    to its contract. Particle i gets F_n + F_t and M_n + M_t + (r_c / 2) x F_t,
    particle j the opposite force and -(M_n + M_t) + (r_c / 2) x F_t, which
    conserves linear and angular momentum exactly. In a periodic cell r_c is
    x_j + H k - x_i, k = ``bonds.image``.

    >>> from viscobond.systems.bond_laws import Maxwell
    >>> BondForce(Maxwell(relaxation="exponential"))
    BondForce(Maxwell(relaxation='exponential', relax_moments=False))
    """

    requires = ("particles", "bonds")
    accumulates = ("particles.force", "particles.torque")

    def __init__(self, law=None, trigger=None):
        super().__init__(trigger)
        if law is None:
            from viscobond.systems.bond_laws import Maxwell  # the package's default law

            law = Maxwell()
        if not isinstance(law, BondLaw):
            hint = f" (a class: did you mean {law.__name__}()?)" if isinstance(law, type) else ""
            raise TypeError(f"BondForce.law: expected a bond law such as Maxwell(), got "
                            f"{law!r}{hint}")
        self.law = law
        self.reads = tuple(dict.fromkeys((*law.reads, "particles.position", "bonds.i",
                                          "bonds.j", "bonds.intact")))
        self.writes = tuple(law.state)

    periodic = False  # (instances pickled before the option existed)

    def skip_reason(self, tables):
        self.periodic = "cell" in tables  # the lever r_c of a bond across the boundary
        base = tuple(r for r in self.reads if r not in _CELL)
        self.reads = base + (_CELL if self.periodic else ())
        reason = super().skip_reason(tables)
        if reason is None:
            tables["bonds"].extend(*self.law.columns)
            self.law.check(tables["bonds"])
        return reason

    def run(self, view):
        p, b = view.particles, view.bonds
        bad = self.law.update(view)
        if bad >= 0:
            raise view.non_finite("bonds", bad, f"particles {b.i[bad]}-{b.j[bad]}, "
                                  f"{self.law!r}")
        cell = (view.cell.matrix[0], b.image) if self.periodic else NO_CELL
        apply_bond_loads(p.position, b.i, b.j, b.intact, b.force_normal, b.force_tangential,
                         b.moment_normal, b.moment_tangential, p.force, p.torque, 1.0, _NONE,
                         *cell)

    def __repr__(self):
        return f"BondForce({self.law!r})"
