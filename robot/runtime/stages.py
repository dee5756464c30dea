"""Adapters that put the perception and mapping stages into the pipeline.

Each adapter pulls its inputs from the sensor set, the base state and the
outputs of earlier stages, and calls the stage's ``update``. Which stages
run is decided by config.yaml (``perception.*.enabled``).
"""

from __future__ import annotations

from robot.core.camera import Rig
from robot.core.config import Config
from robot.runtime.pipeline import PipelineStage


def make_stages(config: Config, rig: Rig) -> list[PipelineStage]:
    """The enabled stages in data-flow order."""
    del config, rig  # stages are added here as they land
    return []
