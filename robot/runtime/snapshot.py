"""The immutable picture of the robot that the runtime publishes each tick.

The web page draws only from the newest Snapshot; nothing in it is shared
mutable state, so the render thread can read it while the loop goes on.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from robot.core.geometry import SE2
from robot.core.messages import BaseState, DeviceHealth, SensorFrames, Trajectory, VelocityCommand


@dataclass(frozen=True)
class Event:
    """Something the operator should see in the log (a bump, a stale camera)."""

    t: float
    """Robot time, s."""
    level: str
    """'info', 'warning' or 'error'."""
    text: str


@dataclass(frozen=True)
class RunStats:
    """Counters of the run so far."""

    distance_m: float = 0.0
    """Distance driven according to the ground truth (odometry on hardware), m."""
    bumper_hits: int = 0
    """Number of times a bumper went from released to pressed."""
    collisions: int = 0
    """Contacts with an obstacle (in the simulator: true contacts)."""
    sensor_sets: int = 0
    """Sensor sets processed."""
    ticks: int = 0
    """Runtime ticks."""


@dataclass(frozen=True)
class Snapshot:
    """Everything the UI may draw, at one instant."""

    seq: int
    """Increases by one per published snapshot."""
    t: float
    """Robot time, s."""
    real_time_factor: float
    """Robot seconds per wall second over the recent past."""
    mode: str
    """'idle', 'manual', 'estop' or the running task ('explore', 'serve', 'drive')."""
    estop: bool
    """The emergency stop is engaged."""
    base: BaseState
    """Latest state of the base (odometry frame)."""
    command: VelocityCommand
    """Velocity sent to the base on this tick, after the safety layer."""
    stop_reason: str
    """Why the safety layer is holding the robot still ('' when free to move)."""
    frames: SensorFrames | None
    """Latest sensor set (None before the first)."""
    trajectory: Trajectory
    """Recent odometry positions."""
    base_health: DeviceHealth
    camera_health: DeviceHealth
    stats: RunStats
    events: tuple[Event, ...]
    """The most recent events, oldest first."""
    home: SE2 | None
    """Home base pose, odometry frame (None until set)."""
    task_status: str = ""
    """One line from the running task (e.g. 'coverage 0.42')."""
    truth_pose: SE2 | None = None
    """True pose, world frame (simulator only; the world frame equals the
    odometry frame at the start of the run)."""
    truth_trajectory: Trajectory | None = None
    """True positions (simulator only)."""
    layers: dict[str, Any] = field(default_factory=dict)
    """Stage outputs by layer name (e.g. 'edges', 'grid'), for display;
    values are the stages' frozen output messages."""
