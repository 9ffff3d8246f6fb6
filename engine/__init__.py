"""The engine: Scene, the checked pipeline, triggers, tables, the run loop, records,
checkpoints and the run guard."""

from viscobond.engine.checkpoint import CheckpointError
from viscobond.engine.defaults import default_pipeline
from viscobond.engine.guard import Guard, RunawayError
from viscobond.engine.pipeline import Plan, PipelineError, check
from viscobond.engine.scene import Scene
from viscobond.engine.system import NonFiniteError, System
from viscobond.engine.timestep import CriticalStep, critical_timestep
from viscobond.engine.table import Column, Table, TableError
from viscobond.engine.triggers import Trigger, always, at_steps, every, every_time

__all__ = [
    "CheckpointError", "Column", "CriticalStep", "Guard", "NonFiniteError", "PipelineError",
    "Plan", "RunawayError", "Scene", "System", "Table", "TableError", "Trigger", "always",
    "at_steps", "check", "critical_timestep", "default_pipeline", "every", "every_time",
]
