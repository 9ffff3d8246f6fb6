"""Ready-made studies: each builds scenes, runs them and returns one Dataset,
writing its NetCDF and PNG files into an output folder."""

from studies import ballistic, cantilever, compare_laws, compression, stability, work_precision

#: ``viscobond study NAME`` runs STUDIES[NAME](out=..., smoke=...).
STUDIES = {"ballistic": ballistic.run, "cantilever": cantilever.run,
           "compare-laws": compare_laws.run, "compression": compression.run,
           "stability": stability.run, "work-precision": work_precision.run}

#: The study ``viscobond demo`` runs.
DEMO = "cantilever"
