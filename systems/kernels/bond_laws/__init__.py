"""Kernels of systems/bond_laws/, one module per law."""
