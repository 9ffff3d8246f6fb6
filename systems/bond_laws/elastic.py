"""MUSEN's elastic solid bond."""

from __future__ import annotations

from viscobond.systems.bond_laws.base import KINEMATICS, MATERIAL, STATE, BondKernel, BondLaw
from viscobond.systems.kernels.bond_laws.elastic import elastic, elastic_coefficients, elastic_state

#: Columns of the two laws of systems/kernels/bond_laws/elastic.py.
READS = (*MATERIAL, "bonds.distance_init", "bonds.viscosity", "bonds.i", "bonds.j",
         "particles.position", *KINEMATICS)
WRITES = (*STATE, "bonds.spring_tangential")
#: the per-bond update of both (the dashpot an option)
KERNEL = BondKernel(elastic_coefficients, elastic_state,
                    ("radius", "young", "poisson", "viscosity", "length_init", "distance_init"),
                    (None, None, True, False, False))


class Elastic(BondLaw):
    """MUSEN's elastic solid bond: the normal force from the total strain,
    the tangential force and the moments incremental::

        F_n = k_n A (|r_c| - d_init) / L_init n
        F_t <- T F_t + k_t A / L_init dd_t
        M_n <- T M_n - k_t J / L_init dphi_n,   M_t <- T M_t - k_n I / L_init dphi_t

    (notation of :class:`~systems.bond_laws.Maxwell`; d_init the centre
    distance at creation). Where it differs from Maxwell's elastic limit
    (viscosity = inf): F_n depends on the current distance only, so it is
    path-independent and exactly conservative in the normal direction, while
    Maxwell sums increments. ``viscosity`` is ignored. Unlike MUSEN's sheet,
    the stiffnesses divide by L_init of SPEC.md (the bond's surface length,
    unless the bonds were built with ``length="centre"``, MUSEN's choice),
    the moments are restoring and T is an exact rotation.

    Source: MUSEN's model sheet "Solid bond model: elastic" (Dosta et al.,
    MUSEN, SoftwareX 2020), as restated in SPEC.md's conventions.

    >>> Elastic()
    Elastic()
    """

    reads = READS
    state = WRITES
    kernel = KERNEL

    def kernel_options(self):
        return (False,)

    def update(self, view) -> int:
        return update(view, False)


def update(view, dashpot):
    """Run the kernel of Elastic (no dashpot) or KelvinVoigt (dashpot)."""
    b = view.bonds
    return elastic(b.radius, b.young, b.poisson, b.length_init, b.distance_init, b.intact,
                   b.normal, b.frame_rotation, b.increment_normal, b.increment_tangential,
                   b.increment_twist, b.increment_bend, view.particles.position, b.i, b.j,
                   b.viscosity,
                   b.spring_tangential, b.force_normal, b.force_tangential, b.moment_normal,
                   b.moment_tangential, view.last_dt, dashpot)
