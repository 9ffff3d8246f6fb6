"""Bond laws: small option objects, each with its numba kernel, all reading the
same Bonds table. Swap one for another in ``BondForce(law)``."""

from viscobond.systems.bond_laws.base import BondKernel, BondLaw
from viscobond.systems.bond_laws.burgers import Burgers
from viscobond.systems.bond_laws.elastic import Elastic
from viscobond.systems.bond_laws.kelvin_voigt import KelvinVoigt
from viscobond.systems.bond_laws.maxwell import Maxwell

__all__ = ["BondKernel", "BondLaw", "Burgers", "Elastic", "KelvinVoigt", "Maxwell"]
