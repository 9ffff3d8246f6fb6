"""BondBreakage: the strength criteria of SPEC.md."""

from __future__ import annotations

import numpy as np

from viscobond.engine.pipeline import flag
from viscobond.engine.system import System
from viscobond.systems.kernels.bond_breakage import breakage
from viscobond.systems.kernels.bond_force import apply_bond_loads
from viscobond.systems.kernels.bond_kinematics import NO_CELL


class BondBreakage(System):
    """Break bonds whose stress reaches a strength (SPEC.md, "Breakage")::

        sigma = F_n / A + |M_t| R_b / I     (F_n . n, positive in tension)
        tau   = |F_t| / A + |M_n| R_b / J
        broken when sigma >= sigma_max or tau >= tau_max

    Place it after the BondForce: a bond that breaks is flagged (``intact``
    False, ``broken_time`` the time of the state), its loads of this step are
    taken back from its particles, so it transmits nothing from the step it
    breaks on; it is never deleted and never heals. Its state vectors keep the
    values at breakage.

    The system is dropped from the plan when ``consider_breakage`` is False or
    when no bond has a finite strength, so it then costs nothing.
    """

    requires = ("particles", "bonds")
    reads = ("particles.position", "bonds.i", "bonds.j", "bonds.radius", "bonds.sigma_max",
             "bonds.tau_max", "bonds.normal", "bonds.force_normal", "bonds.force_tangential",
             "bonds.moment_normal", "bonds.moment_tangential")
    writes = ("bonds.intact", "bonds.broken_time")
    accumulates = ("particles.force", "particles.torque")

    def __init__(self, consider_breakage: bool = True, trigger=None):
        super().__init__(trigger)
        self.consider_breakage = flag("BondBreakage.consider_breakage", consider_breakage)
        self._broke = np.zeros(0, dtype=np.bool_)

    periodic = False  # (instances pickled before the option existed)

    def skip_reason(self, tables):
        self.periodic = "cell" in tables
        self.reads = type(self).reads + (("cell.matrix", "bonds.image") if self.periodic
                                         else ())
        if not self.consider_breakage:
            return "consider_breakage=False"
        reason = super().skip_reason(tables)
        if reason is None:
            b = tables["bonds"]
            if not (np.isfinite(b.sigma_max).any() or np.isfinite(b.tau_max).any()):
                return "no bond has a finite strength"
        return reason

    def run(self, view):
        p, b = view.particles, view.bonds
        if self._broke.shape != b.intact.shape:
            self._broke = np.zeros(len(b), dtype=np.bool_)
        if breakage(b.radius, b.sigma_max, b.tau_max, b.intact, b.broken_time, b.normal,
                    b.force_normal, b.force_tangential, b.moment_normal, b.moment_tangential,
                    view.time, self._broke):
            # in a periodic cell the lever r_c of a bond across the boundary has its image
            cell = (view.cell.matrix[0], b.image) if self.periodic else NO_CELL
            apply_bond_loads(p.position, b.i, b.j, b.intact, b.force_normal,
                             b.force_tangential, b.moment_normal, b.moment_tangential, p.force,
                             p.torque, -1.0, self._broke, *cell)

    def __repr__(self):
        return f"BondBreakage(consider_breakage={self.consider_breakage})"
