"""Numba kernels: the hot loops of the systems, parameters as arguments.

Some cached kernels call the parallel ones (a step kernel picks the serial or
the parallel pass). Loading such a kernel from numba's cache links the
threading layer's symbols, which exist only once the layer is launched: it
is launched here, on import, before any kernel can be loaded (a cache load
before it crashed the process)."""

import numba

numba.get_num_threads()
