"""The chain of stages run on every sensor set.

Each stage reads the sensor set, the base state and the outputs of the
stages before it, and returns its own frozen output message, which is
stored under the stage's layer name. The runtime hands the resulting
layers to the task and to the Snapshot; the web page draws them.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from robot.core.messages import BaseState, SensorFrames


class PipelineStage(Protocol):
    """Adapter that runs one stage inside the pipeline."""

    name: str
    """Layer name of the stage's output (e.g. 'edges', 'grid')."""
    cameras: tuple[str, ...]
    """Names of the cameras whose images the stage reads (see SensorFrames)."""

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> Any:
        """Return the stage's output message for this sensor set."""
        ...

    def reset(self) -> None:
        """Forget everything accumulated (a new run)."""
        ...


@dataclass(frozen=True)
class StageTiming:
    """Processing time of one stage on the last sensor set."""

    name: str
    ms: float
    """Wall-clock processing time, ms (for the benchmark table only)."""


class Pipeline:
    """Runs its stages in order on each sensor set."""

    def __init__(self, stages: Sequence[PipelineStage]) -> None:
        names = [s.name for s in stages]
        if len(set(names)) != len(names):
            raise ValueError(f"Pipeline: duplicate stage names in {names}")
        self._stages = tuple(stages)
        self._timings: dict[str, list[float]] = {s.name: [] for s in stages}

    @staticmethod
    def empty() -> Pipeline:
        return Pipeline(())

    @property
    def cameras_needed(self) -> frozenset[str]:
        """The cameras whose images the stages read."""
        return frozenset(c for s in self._stages for c in s.cameras)

    @property
    def stage_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self._stages)

    def update(self, frames: SensorFrames, base: BaseState, t: float) -> dict[str, Any]:
        """Run every stage; returns the outputs by layer name."""
        layers: dict[str, Any] = {}
        for stage in self._stages:
            # Timing is measurement only (reports, benchmarks); it never
            # influences what a stage computes.
            start = time.perf_counter()
            layers[stage.name] = stage.run(frames, base, t, layers)
            self._timings[stage.name].append((time.perf_counter() - start) * 1000.0)
        return layers

    def reset(self) -> None:
        for stage in self._stages:
            stage.reset()
        for v in self._timings.values():
            v.clear()

    def timings_ms(self) -> dict[str, list[float]]:
        """Per-stage processing times so far, ms."""
        return {k: list(v) for k, v in self._timings.items()}
