"""The engine: Scene, the checked pipeline, triggers, tables, the run loop, records,
checkpoints and the run guard."""

from engine.checkpoint import CheckpointError
from engine.defaults import default_pipeline
from engine.guard import Guard, RunawayError
from engine.pipeline import Plan, PipelineError, check
from engine.scene import Scene
from engine.system import NonFiniteError, System
from engine.timestep import CriticalStep, critical_timestep
from engine.table import Column, Table, TableError
from engine.triggers import Trigger, always, at_steps, every, every_time

__all__ = [
    "CheckpointError", "Column", "CriticalStep", "Guard", "NonFiniteError", "PipelineError",
    "Plan", "RunawayError", "Scene", "System", "Table", "TableError", "Trigger", "always",
    "at_steps", "check", "critical_timestep", "default_pipeline", "every", "every_time",
]
