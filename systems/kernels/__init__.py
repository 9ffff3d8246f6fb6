"""Numba kernels: the hot loops of the systems, parameters as arguments."""
