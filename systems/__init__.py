"""Systems: the pluggable steps of the pipeline."""

from systems.leapfrog import Leapfrog
from systems.loads import Gravity, PointLoad
from systems.recorder import Recorder

__all__ = ["Gravity", "Leapfrog", "PointLoad", "Recorder"]
