"""Ready-made studies: each builds scenes, runs them and returns one Dataset,
writing its NetCDF and PNG files into an output folder."""

from viscobond.studies import (benchmark, ballistic, bulk_creep, cantilever, compare_laws,
                               compression, dma, drum, stability, stress, work_precision)
from viscobond.studies.calibration import calibrate  # noqa: F401
from viscobond.studies.sweep import sweep  # noqa: F401  (studies.sweep: the function)

#: ``viscobond study NAME`` runs STUDIES[NAME](out=..., smoke=...).
STUDIES = {"ballistic": ballistic.run, "benchmark": benchmark.run,
           "bulk-creep": bulk_creep.run, "cantilever": cantilever.run,
           "compare-laws": compare_laws.run, "compression": compression.run, "dma": dma.run,
           "drum": drum.run,
           "stability": stability.run, "stress": stress.run, "work-precision": work_precision.run}

#: The study ``viscobond demo`` runs.
DEMO = "cantilever"
