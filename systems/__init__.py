"""Systems: the pluggable steps of the pipeline."""

from viscobond.systems.bond_breakage import BondBreakage
from viscobond.systems.bond_force import BondForce
from viscobond.systems.bond_kinematics import BondKinematics
from viscobond.systems.contact_force import ContactForce, MeshMotion, WallMotion
from viscobond.systems.damping import LocalDamping
from viscobond.systems.leapfrog import Leapfrog
from viscobond.systems.loads import Gravity, PointLoad
from viscobond.systems.motion import EndDamper, PrescribedMotion, PrescribedPath
from viscobond.systems.neighbour_search import NeighbourSearch
from viscobond.systems.periodic import CellStress, PeriodicLeapfrog
from viscobond.systems.recorder import Recorder
from viscobond.systems.servo import Ramp, Servo

__all__ = ["BondBreakage", "BondForce", "BondKinematics", "CellStress", "ContactForce",
           "Gravity", "Leapfrog", "EndDamper", "LocalDamping", "MeshMotion", "NeighbourSearch",
           "PeriodicLeapfrog", "PointLoad",
           "PrescribedMotion", "PrescribedPath", "Ramp", "Recorder", "Servo", "WallMotion"]
