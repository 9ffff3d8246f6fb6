"""Numba kernels: the hot loops of the systems, parameters as arguments.

Some cached kernels call the parallel ones (a step kernel picks the serial or
the parallel pass). Loading such a kernel from numba's cache links the
threading layer's symbols, which exist only once the layer is launched: it
is launched here, on import, before any kernel can be loaded (a cache load
before it crashed the process).

The layer is OpenMP where it is available, unless the environment names one
(``NUMBA_THREADING_LAYER``, ``NUMBA_THREADING_LAYER_PRIORITY``): numba's own
first choice, TBB, launches a parallel region in 15 us at first and in
283 us after 10^4 launches (numba 0.68, Debian's libtbb12, 2 cores), where
OpenMP takes 2-5 us throughout; the 30^3 block ran 1.45-1.5x faster on 2
threads than on 1 with TBB, 1.8-1.9x with OpenMP."""

import os

import numba

if not {"NUMBA_THREADING_LAYER", "NUMBA_THREADING_LAYER_PRIORITY"} & set(os.environ):
    numba.config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
numba.get_num_threads()
