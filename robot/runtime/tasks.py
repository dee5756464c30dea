"""Autonomous tasks the runtime can run, and the scripted drive task.

A task turns what the robot currently knows into a velocity request; the
safety layer still has the last word. Tasks are stages: no I/O, no wall
clock; time and a random generator are passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from robot.core.config import Config
from robot.core.messages import BaseState, VelocityCommand


@dataclass(frozen=True)
class TaskInputs:
    """What a task may look at on each tick."""

    t: float
    """Robot time, s."""
    base: BaseState
    """Latest base state (odometry frame)."""
    layers: dict[str, Any] = field(default_factory=dict)
    """Newest stage outputs by layer name (see Snapshot.layers)."""


@dataclass(frozen=True)
class TaskOutput:
    """A task's request for this tick."""

    command: VelocityCommand
    """Requested body velocity (before the safety layer)."""
    status: str = ""
    """One line for the status panel."""
    done: bool = False
    """True when the task has finished (the runtime then goes idle)."""
    display: Any = None
    """The task's plan for the page (a frozen message, e.g. the explore step);
    published in Snapshot.layers under 'plan'. None: nothing to show."""


class Task(Protocol):
    """An autonomous behaviour driven by the runtime loop."""

    name: str

    def update(self, inputs: TaskInputs) -> TaskOutput: ...


@dataclass(frozen=True)
class DriveSegment:
    """One leg of the scripted drive: a body velocity held for a duration."""

    v: float
    """Forward speed, m/s."""
    w: float
    """Turn rate, rad/s."""
    duration: float
    """How long to hold it, s."""


def default_drive_script(config: Config) -> tuple[DriveSegment, ...]:
    """A loop of straight runs and quarter turns at the configured limits."""
    v = config.limits.max_speed
    w = math.radians(config.limits.max_turn_rate_deg)
    quarter = (math.pi / 2.0) / w
    return (
        DriveSegment(v, 0.0, 12.0),
        DriveSegment(0.0, w, quarter),
        DriveSegment(v * 0.8, 0.3 * w, 8.0),
        DriveSegment(0.0, -w, quarter),
        DriveSegment(v, 0.0, 6.0),
        DriveSegment(0.0, w, 2.0 * quarter),
    )


class ScriptedDrive:
    """Drives a fixed script, backing off and turning away after a bump.

    It stands in for a person at the controls in headless runs: it drives
    blind (it does not look at the images), so it will touch walls; the
    bumpers and the safety layer must keep it from passing through them.
    It first stands still for ``settle`` seconds, as the explorer does, so
    the wall model takes its start views from the exact start pose.
    """

    name = "drive"

    def __init__(
        self,
        script: tuple[DriveSegment, ...],
        rng: np.random.Generator,
        *,
        backoff_speed: float,
        turn_rate: float,
        settle: float = 0.0,
    ) -> None:
        if not script:
            raise ValueError("ScriptedDrive needs at least one segment")
        if not (settle >= 0.0 and math.isfinite(settle)):
            raise ValueError(f"ScriptedDrive: settle must be a finite time >= 0 s, got {settle}")
        self._script = script
        self._settle = settle
        self._t0: float | None = None
        self._rng = rng
        self._backoff_speed = backoff_speed
        self._turn_rate = turn_rate
        self._index = 0
        self._segment_end: float | None = None
        self._recovery: list[DriveSegment] = []
        self._recovery_end: float | None = None
        self._bumps = 0

    def update(self, inputs: TaskInputs) -> TaskOutput:
        t = inputs.t
        if self._t0 is None:
            self._t0 = t
        if t - self._t0 < self._settle:
            return TaskOutput(VelocityCommand.stop(), "standing still for the start views")
        if inputs.base.bumpers.any and not self._recovery:
            self._bumps += 1
            turn = self._turn_rate if self._rng.random() < 0.5 else -self._turn_rate
            self._recovery = [
                DriveSegment(-self._backoff_speed, 0.0, 1.0),
                DriveSegment(0.0, turn, float(self._rng.uniform(3.0, 9.0))),
            ]
            self._recovery_end = None
        if self._recovery:
            seg = self._recovery[0]
            if self._recovery_end is None:
                self._recovery_end = t + seg.duration
            if t >= self._recovery_end:
                self._recovery.pop(0)
                self._recovery_end = None
                self._segment_end = None
                return self.update(inputs)
            return TaskOutput(VelocityCommand(seg.v, seg.w), f"recovering from bump {self._bumps}")
        seg = self._script[self._index]
        if self._segment_end is None:
            self._segment_end = t + seg.duration
        if t >= self._segment_end:
            self._index = (self._index + 1) % len(self._script)
            self._segment_end = t + self._script[self._index].duration
            seg = self._script[self._index]
        return TaskOutput(VelocityCommand(seg.v, seg.w), f"scripted leg {self._index + 1}")
