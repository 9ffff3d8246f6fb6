"""Ready-made studies: each builds scenes, runs them and returns one Dataset,
writing its NetCDF and PNG files into an output folder."""

from studies import ballistic

#: ``viscobond study NAME`` runs STUDIES[NAME](out=..., smoke=...).
STUDIES = {"ballistic": ballistic.run}

#: The study ``viscobond demo`` runs.
DEMO = "ballistic"
