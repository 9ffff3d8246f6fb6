"""Systems: the pluggable steps of the pipeline."""

from systems.bond_breakage import BondBreakage
from systems.bond_force import BondForce
from systems.bond_kinematics import BondKinematics
from systems.contact_force import ContactForce, WallMotion
from systems.damping import LocalDamping
from systems.leapfrog import Leapfrog
from systems.loads import Gravity, PointLoad
from systems.neighbour_search import NeighbourSearch
from systems.recorder import Recorder

__all__ = ["BondBreakage", "BondForce", "BondKinematics", "ContactForce", "Gravity", "Leapfrog",
           "LocalDamping", "NeighbourSearch", "PointLoad", "Recorder", "WallMotion"]
