"""viscobond: discrete-element simulation of bonded spheres, built around the
Maxwell viscoelastic solid bond.

``import viscobond as vb`` gives the public API in one namespace:

- the tables: :class:`Particles`, :class:`Bonds`, :class:`Walls`, :class:`Contacts`,
  :class:`Cell` (a periodic cell);
- the scene and its pipeline: :class:`Scene`, :func:`default_pipeline`,
  :class:`System`, the triggers (:func:`every`, :func:`every_time`, :func:`at_steps`,
  :func:`always`), :func:`critical_timestep`, :class:`Guard`;
- the systems (:class:`BondKinematics`, :class:`BondForce`, :class:`Leapfrog`,
  :class:`Recorder`, ...), the bond laws (:class:`Maxwell`, :class:`Burgers`,
  :class:`Elastic`, :class:`KelvinVoigt`) and the contact laws
  (:class:`HertzMindlin`, :class:`LinearSpringDashpot`);
- the toolkit, imported on first use: :mod:`vb.packings <viscobond.studies.packings>`,
  :mod:`vb.analysis <viscobond.studies.analysis>`, :mod:`vb.plotting
  <viscobond.studies.plotting>`, :mod:`vb.visual <viscobond.studies.visual>`,
  :func:`vb.sweep <viscobond.studies.sweep.sweep>`, :mod:`vb.characterisation
  <viscobond.studies.characterisation>`, :func:`vb.calibrate
  <viscobond.studies.calibration.calibrate>` and :mod:`vb.studies <viscobond.studies>`.

The folders ``engine/``, ``components/``, ``systems/`` and ``studies/`` of the
repository are installed as the sub-packages ``viscobond.engine``,
``viscobond.components``, ``viscobond.systems`` and ``viscobond.studies``; no
top-level ``engine`` or ``systems`` is installed, so a user's own ``systems.py``
beside a script neither shadows the package nor is shadowed by it.
"""

import importlib

from viscobond.components import (Bonds, Cell, Contacts, MeshContacts, Meshes, Particles, Triangles,
                                  WallContacts, Walls)
from viscobond.engine import (CheckpointError, Column, CriticalStep, Guard, NonFiniteError,
                              PipelineError, Plan, RunawayError, Scene, System, Table,
                              TableError, Trigger, always, at_steps, critical_timestep,
                              default_pipeline, every, every_time)
from viscobond.systems import (BondBreakage, BondForce, BondKinematics, CellStress,
                               ContactForce, EndDamper, Gravity, Leapfrog, LocalDamping,
                               MeshMotion, NeighbourSearch, PeriodicLeapfrog, PointLoad,
                               PrescribedMotion, PrescribedPath, Ramp, Recorder, Servo,
                               WallMotion)
from viscobond.systems.bond_laws import (BondKernel, BondLaw, Burgers, Elastic, KelvinVoigt,
                                         Maxwell)
from viscobond.systems.contact_laws import ContactLaw, HertzMindlin, LinearSpringDashpot

__version__ = "0.1.0"

#: Toolkit names imported on first use (matplotlib, dask and the studies are
#: not needed to build and run a scene): name -> (module, attribute or None).
_LAZY = {
    "packings": ("viscobond.studies.packings", None),
    "analysis": ("viscobond.studies.analysis", None),
    "plotting": ("viscobond.studies.plotting", None),
    "visual": ("viscobond.studies.visual", None),
    "studies": ("viscobond.studies", None),
    "sweep": ("viscobond.studies.sweep", "sweep"),
    "characterisation": ("viscobond.studies.characterisation", None),
    "calibrate": ("viscobond.studies.calibration", "calibrate"),
}

__all__ = [
    "BondBreakage", "BondForce", "BondKernel", "BondKinematics", "BondLaw", "Bonds", "Burgers",
    "Cell", "CellStress", "CheckpointError", "Column", "ContactForce", "ContactLaw", "Contacts",
    "CriticalStep",
    "Elastic", "EndDamper", "Gravity", "Guard", "HertzMindlin", "KelvinVoigt", "Leapfrog",
    "LinearSpringDashpot", "LocalDamping", "Maxwell", "MeshContacts", "MeshMotion", "Meshes",
    "NeighbourSearch", "NonFiniteError", "Particles", "PeriodicLeapfrog", "PipelineError", "Plan",
    "PointLoad",
    "PrescribedMotion", "PrescribedPath", "Ramp", "Recorder", "RunawayError", "Scene", "Servo",
    "System", "Table", "TableError", "Triangles", "Trigger", "WallContacts", "WallMotion",
    "Walls", "always",
    "at_steps", "critical_timestep", "default_pipeline", "every", "every_time", *_LAZY,
]


def __getattr__(name):
    if name not in _LAZY:
        raise AttributeError(f"module 'viscobond' has no attribute {name!r}")
    module, attribute = _LAZY[name]
    value = importlib.import_module(module)
    if attribute is not None:
        value = getattr(value, attribute)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
