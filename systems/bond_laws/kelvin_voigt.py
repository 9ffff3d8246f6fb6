"""The Kelvin-Voigt solid bond: spring and dashpot in parallel."""

from __future__ import annotations

import numpy as np

from viscobond.engine.timestep import Dashpot
from viscobond.systems.bond_laws.base import BondLaw
from viscobond.systems.bond_laws.elastic import KERNEL, READS, WRITES, update


class KelvinVoigt(BondLaw):
    """Spring and dashpot in parallel: the elastic bond of
    :class:`~systems.bond_laws.Elastic` plus a dashpot eta A / L_init on the
    relative velocity of the bond ends, normal and tangential::

        F_n = k_n A (|r_c| - d_init) / L_init n + eta A / L_init v_n
        S_t <- T S_t + k_t A / L_init dd_t,   F_t = S_t + eta A / L_init v_t
        M_n, M_t as for Elastic (no rotational dashpot)

    with v_n = dd_n / dt, v_t = dd_t / dt the step's mean relative velocity
    (the half-step velocity of leapfrog); the elastic part S_t is kept in
    ``bonds.spring_tangential``. Under a constant load P the bond creeps as
    x(t) = P / k (1 - exp(-t k / c)), k = k_n A / L_init, c = eta A / L_init.
    ``viscosity`` must be finite (an infinite dashpot is rigid); the dashpot
    has no relaxation option (it holds no state).

    Source: the Kelvin-Voigt solid (e.g. Findley, Lai and Onaran, Creep and
    Relaxation of Nonlinear Viscoelastic Materials, 1976) on the bond of
    SPEC.md.

    >>> KelvinVoigt()
    KelvinVoigt()
    """

    reads = READS
    state = WRITES
    kernel = KERNEL

    def kernel_options(self):
        return (True,)

    def timestep_limits(self, bonds):
        """The dashpot eta A / L_init on the half-step velocity."""
        return (Dashpot(bonds.viscosity * bonds.A / bonds.L),)

    def update(self, view) -> int:
        return update(view, True)

    def check(self, bonds):
        bad = np.flatnonzero(~np.isfinite(bonds.viscosity))
        if bad.size:
            raise ValueError(f"KelvinVoigt: bonds.viscosity must be finite (the dashpot); "
                             f"bond {bad[0]} has {bonds.viscosity[bad[0]]}")
