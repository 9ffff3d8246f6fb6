"""Bond laws: small option objects, each with its numba kernel, all reading the
same Bonds table. Swap one for another in ``BondForce(law)``."""

from systems.bond_laws.base import BondLaw
from systems.bond_laws.burgers import Burgers
from systems.bond_laws.elastic import Elastic
from systems.bond_laws.kelvin_voigt import KelvinVoigt
from systems.bond_laws.maxwell import Maxwell

__all__ = ["BondLaw", "Burgers", "Elastic", "KelvinVoigt", "Maxwell"]
