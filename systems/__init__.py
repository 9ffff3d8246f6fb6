"""Systems: the pluggable steps of the pipeline."""

from systems.bond_breakage import BondBreakage
from systems.bond_force import BondForce
from systems.bond_kinematics import BondKinematics
from systems.damping import LocalDamping
from systems.leapfrog import Leapfrog
from systems.loads import Gravity, PointLoad
from systems.recorder import Recorder

__all__ = ["BondBreakage", "BondForce", "BondKinematics", "Gravity", "Leapfrog", "LocalDamping",
           "PointLoad", "Recorder"]
