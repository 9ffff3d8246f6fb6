"""The Maxwell viscoelastic solid bond (SPEC.md)."""

from __future__ import annotations

import numpy as np

from viscobond.engine.pipeline import flag
from viscobond.systems.bond_laws.base import (
    KINEMATICS,
    MATERIAL,
    MAXWELL_RELAXATION,
    BondKernel,
    BondLaw,
    explicit_relaxation,
    relaxation_mode,
)
from viscobond.systems.kernels.bond_laws.maxwell import maxwell, maxwell_coefficients, maxwell_state


class Maxwell(BondLaw):
    """The Maxwell solid bond: spring and dashpot in series, per SPEC.md.

    With A = pi R_b^2, I = pi R_b^4 / 4, J = 2 I, k_n = E,
    k_t = E / (2 (1 + nu)), tau_n = eta / k_n, tau_t = eta / k_t and the
    increments and rotation T of :class:`systems.BondKinematics`, each step::

        F_n <- a_n T F_n + g_n k_n A / L_init dd_n
        F_t <- a_t T F_t + g_t k_t A / L_init dd_t
        M_n <- T M_n - k_t J / L_init dphi_n       (torsion)
        M_t <- T M_t - k_n I / L_init dphi_t       (bending)

    after re-projecting T F_n, T M_n onto n and T F_t, T M_t off it.
    ``relaxation="explicit"`` (the sheet's): a = 1 - dt / tau, g = 1, first
    order, unstable for dt > 2 tau. ``"exponential"``: a = exp(-z),
    g = (1 - exp(-z)) / z, z = dt / tau: exact for constant velocity over the
    step, second order, stable for any dt / tau. ``"trapezoidal"``: the
    trapezoidal rule (Crank-Nicolson) on dF/dt = k du/dt - F / tau with the
    step's rate dd / dt, (F' - F) / dt = k dd / dt - (F' + F) / (2 tau), so
    a = (1 - z / 2) / (1 + z / 2), g = 1 / (1 + z / 2): second order and
    A-stable (|a| < 1 for every z > 0; with leapfrog, a mass on such a bond
    is stable while dt w0 < 2 whatever tau), but not L-stable: for dt >> tau,
    a -> -1 and a stored force flips sign every step as it decays.
    ``relax_moments=True`` lets M_t relax with tau_n and M_n with tau_t.
    viscosity = inf is the elastic limit.

    Source: MUSEN's model sheet "Solid bond model: Maxwell model"
    (shared/seed/maxwell_bond_model.md), with the corrections of SPEC.md
    (moment increments restoring, T an exact rotation, J in the torsion
    criterion, L_init from the bond's surface points).

    >>> Maxwell()
    Maxwell(relaxation='explicit', relax_moments=False)
    """

    reads = (*MATERIAL, "bonds.viscosity", *KINEMATICS)
    options = ("relaxation", "relax_moments")
    kernel = BondKernel(maxwell_coefficients, maxwell_state,
                        ("radius", "young", "poisson", "viscosity", "length_init"),
                        (True, False, True, False))

    def __init__(self, relaxation: str = "explicit", relax_moments: bool = False):
        self._mode = relaxation_mode("Maxwell", relaxation, MAXWELL_RELAXATION)
        self.relaxation = relaxation
        self.relax_moments = flag("Maxwell.relax_moments", relax_moments)

    def timestep_limits(self, bonds):
        """Explicit relaxation: tau_n = eta / E, tau_t = eta / G (the module
        docstring of engine.timestep); the other updates add no limit."""
        if self.relaxation != "explicit":
            return ()
        E, G = self.moduli(bonds)
        with np.errstate(divide="ignore"):
            return (explicit_relaxation(bonds, E / bonds.viscosity, G / bonds.viscosity,
                                        self.relax_moments),)

    def kernel_options(self):
        return self._mode, self.relax_moments

    def update(self, view) -> int:
        """The hand-written unfused kernel (the reference the fused pass is checked against)."""
        b = view.bonds
        return maxwell(b.radius, b.young, b.poisson, b.viscosity, b.length_init, b.intact,
                       b.normal, b.frame_rotation, b.increment_normal, b.increment_tangential,
                       b.increment_twist, b.increment_bend, b.force_normal, b.force_tangential,
                       b.moment_normal, b.moment_tangential, view.last_dt, self._mode,
                       self.relax_moments)
