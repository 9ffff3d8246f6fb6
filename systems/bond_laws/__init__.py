"""Bond laws: small option objects, each with its numba kernel, all reading the
same Bonds table. Swap one for another in ``BondForce(law)``."""

from systems.bond_laws.maxwell import Maxwell

__all__ = ["Maxwell"]
