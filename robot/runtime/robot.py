"""The Robot: owns the loop from sensors through the stages to the base.

One ``tick(t)`` reads the base, grabs a sensor set when one is due, runs
the stages on it, asks the manual controls or the running task for a
velocity, passes that through the safety layer, commands the base, and
publishes an immutable Snapshot. Commands from the page arrive through a
thread-safe queue and are applied at the start of the next tick.

The Robot never reads a clock: the runner (``robot.runtime.loop``) passes
the time in, simulated for headless runs, paced to the wall clock for the
web app.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.interfaces import Base, CameraSource
from robot.core.messages import BaseState, SensorFrames, Trajectory, VelocityCommand
from robot.runtime.commands import (
    Command,
    CommandQueue,
    EStop,
    ManualDrive,
    RefillTray,
    SetHome,
    StartTask,
    Stop,
    StopTask,
)
from robot.runtime.pipeline import Pipeline
from robot.runtime.safety import SafetyFilter
from robot.runtime.snapshot import Event, RunStats, Snapshot
from robot.runtime.tasks import Task, TaskInputs

TaskFactory = Callable[[], Task]


class SimTruth(Protocol):
    """Ground truth a simulator can offer (absent on real hardware)."""

    def true_pose(self) -> SE2: ...

    def true_distance_m(self) -> float: ...

    def contacts(self) -> int: ...

    def refill_tray(self) -> None: ...


class _TrajectoryBuffer:
    """Fixed-size ring of positions, sampled every few centimetres."""

    def __init__(self, keep: int, min_step: float = 0.02, max_gap: float = 1.0) -> None:
        self._t = np.zeros(keep)
        self._xy = np.zeros((keep, 2))
        self._n = 0
        self._head = 0
        self._min_step = min_step
        self._max_gap = max_gap
        self._cached: Trajectory | None = None

    def add(self, t: float, x: float, y: float) -> None:
        keep = len(self._t)
        if self._n:
            last = (self._head - 1) % keep
            lx, ly = self._xy[last]
            if math.hypot(x - lx, y - ly) < self._min_step and t - self._t[last] < self._max_gap:
                return
        self._t[self._head] = t
        self._xy[self._head] = (x, y)
        self._head = (self._head + 1) % keep
        self._n = min(self._n + 1, keep)
        self._cached = None

    def view(self) -> Trajectory:
        """The positions oldest first (a copy, safe to hand to other threads)."""
        if self._cached is None:
            keep = len(self._t)
            order = (np.arange(self._n) + (self._head - self._n)) % keep
            self._cached = Trajectory(self._t[order], self._xy[order])
        return self._cached


@dataclass
class _Manual:
    command: VelocityCommand
    expires: float


class Robot:
    """The autonomy loop of one robot (simulated or real)."""

    def __init__(
        self,
        config: Config,
        base: Base,
        cameras: CameraSource,
        *,
        pipeline: Pipeline | None = None,
        tasks: dict[str, TaskFactory] | None = None,
        truth: SimTruth | None = None,
        cameras_required: bool = True,
    ) -> None:
        self.config = config
        self.commands = CommandQueue()
        self._base = base
        self._cameras = cameras
        self._pipeline = pipeline if pipeline is not None else Pipeline.empty()
        self._task_factories = dict(tasks or {})
        self._truth = truth
        self._safety = SafetyFilter(config.limits, cameras_required=cameras_required)
        self._mode = "idle"
        self._estop = False
        self._manual: _Manual | None = None
        self._task: Task | None = None
        self._task_status = ""
        self._plan: Any = None
        self._frames: SensorFrames | None = None
        self._layers: dict[str, Any] = {}
        self._home: SE2 | None = None
        self._events: deque[Event] = deque(maxlen=60)
        self._traj = _TrajectoryBuffer(config.rates.trajectory_keep)
        self._truth_traj = _TrajectoryBuffer(config.rates.trajectory_keep)
        self._stats = RunStats()
        self._odom_distance = 0.0
        self._last_odom: SE2 | None = None
        self._bumped = False
        self._last_contacts = 0
        self._rtf_window: deque[tuple[float, float]] = deque(maxlen=200)
        self._seq = 0
        self._latest: Snapshot | None = None
        self._opened = False
        self._last_base: BaseState | None = None

    # ------------------------------------------------------------------ lifecycle

    @property
    def task_names(self) -> tuple[str, ...]:
        """Tasks this robot can run (for the page's buttons)."""
        return tuple(self._task_factories)

    def open(self, t: float) -> None:
        """Connect to the base and cameras."""
        self._base.open(t)
        self._opened = True
        self._event(t, "info", "robot started")

    def close(self) -> None:
        """Stop the base and release devices; safe to call twice."""
        if not self._opened:
            return
        self._opened = False
        try:
            self._base.command(VelocityCommand.stop(), self._latest.t if self._latest else 0.0)
        finally:
            self._base.close()
            self._cameras.close()

    def latest(self) -> Snapshot | None:
        """Newest published snapshot (safe to call from any thread)."""
        return self._latest

    @property
    def pipeline(self) -> Pipeline:
        return self._pipeline

    # ------------------------------------------------------------------ the loop

    def tick(self, t: float, wall: float | None = None) -> Snapshot:
        """Advance the robot to time ``t`` (s) and publish a snapshot.

        ``wall`` is the wall-clock time of the tick, used only to report the
        real-time factor.
        """
        if not self._opened:
            self.open(t)
        base = self._base.read(t)
        self._last_base = base
        for command, source in self.commands.drain():
            self._apply(command, source, t, base)
        self._watch_base(base, t)

        frames = self._cameras.grab(t)
        if frames is not None:
            self._frames = frames
            self._stats = replace(self._stats, sensor_sets=self._stats.sensor_sets + 1)
            self._layers = self._pipeline.update(frames, base, t)

        desired = self._desired(base, t)
        camera_t = self._frames.oldest_stamp() if self._frames is not None else None
        decision = self._safety.update(desired, base, t, estop=self._estop, camera_t=camera_t)
        self._base.command(decision.command, t)

        self._track_motion(base, t)
        if wall is not None:
            self._rtf_window.append((t, wall))
        self._stats = replace(self._stats, ticks=self._stats.ticks + 1)
        snap = self._snapshot(base, decision.command, decision.reason, t)
        self._latest = snap
        return snap

    # ------------------------------------------------------------------ commands

    def _apply(self, command: Command, source: str, t: float, base: BaseState) -> None:
        who = f" ({source})" if source else ""
        if isinstance(command, EStop):
            if command.engaged and not self._estop:
                self._estop = True
                self._stop_everything()
                self._event(t, "warning", f"E-stop engaged{who}")
            elif not command.engaged and self._estop:
                self._estop = False
                self._event(t, "info", f"E-stop released{who}")
            return
        if isinstance(command, Stop):
            self._stop_everything()
            return
        if isinstance(command, ManualDrive):
            if self._estop:
                return
            lim = self.config.limits
            lin = (
                min(max(float(command.linear), -1.0), 1.0) if math.isfinite(command.linear) else 0.0
            )
            ang = (
                min(max(float(command.angular), -1.0), 1.0)
                if math.isfinite(command.angular)
                else 0.0
            )
            v = lin * min(lim.manual_speed, lim.max_speed)
            w = ang * math.radians(min(lim.manual_turn_rate_deg, lim.max_turn_rate_deg))
            if self._task is not None:
                self._event(t, "info", f"task '{self._task.name}' stopped by manual drive{who}")
                self._task = None
            self._manual = _Manual(VelocityCommand(v, w), t + lim.command_ttl)
            self._mode = "manual"
            return
        if isinstance(command, StartTask):
            if self._estop:
                self._event(t, "warning", f"cannot start '{command.name}': E-stop engaged")
                return
            factory = self._task_factories.get(command.name)
            if factory is None:
                self._event(t, "warning", f"task '{command.name}' is not available on this robot")
                return
            self._manual = None
            self._task = factory()
            self._task_status = ""
            self._mode = command.name
            self._event(t, "info", f"task '{command.name}' started{who}")
            return
        if isinstance(command, StopTask):
            if self._task is not None:
                self._event(t, "info", f"task '{self._task.name}' stopped{who}")
            self._stop_everything()
            return
        if isinstance(command, SetHome):
            self._home = base.odom
            self._event(t, "info", f"home base set at ({base.odom.x:.2f}, {base.odom.y:.2f}){who}")
            return
        if isinstance(command, RefillTray):
            if self._truth is not None:
                self._truth.refill_tray()
            self._event(t, "info", f"tray refilled{who}")
            return

    def _stop_everything(self) -> None:
        self._manual = None
        self._task = None
        self._task_status = ""
        self._plan = None
        self._mode = "idle"

    def _desired(self, base: BaseState, t: float) -> VelocityCommand:
        if self._estop:
            return VelocityCommand.stop()
        if self._manual is not None:
            if t > self._manual.expires:
                self._manual = None
                self._mode = "idle"
                return VelocityCommand.stop()
            return self._manual.command
        if self._task is not None:
            out = self._task.update(TaskInputs(t=t, base=base, layers=self._layers))
            self._task_status = out.status
            self._plan = out.display
            if out.done:
                self._event(t, "info", f"task '{self._task.name}' finished: {out.status}")
                self._task = None
                self._mode = "idle"
                return VelocityCommand.stop()
            return out.command
        return VelocityCommand.stop()

    # ------------------------------------------------------------------ bookkeeping

    def _watch_base(self, base: BaseState, t: float) -> None:
        pressed = base.bumpers.any
        if pressed and not self._bumped:
            side = (
                "left and right"
                if base.bumpers.left and base.bumpers.right
                else ("left" if base.bumpers.left else "right")
            )
            self._stats = replace(self._stats, bumper_hits=self._stats.bumper_hits + 1)
            self._event(t, "warning", f"bumper hit ({side}): stopped")
            if self._manual is not None:
                self._manual = None
                self._mode = "idle"
        self._bumped = pressed
        if self._truth is not None:
            contacts = self._truth.contacts()
            if contacts != self._last_contacts:
                self._stats = replace(self._stats, collisions=contacts)
                self._last_contacts = contacts

    def _track_motion(self, base: BaseState, t: float) -> None:
        if self._last_odom is not None:
            self._odom_distance += self._last_odom.distance_to(base.odom)
        self._last_odom = base.odom
        self._traj.add(t, base.odom.x, base.odom.y)
        if self._truth is not None:
            p = self._truth.true_pose()
            self._truth_traj.add(t, p.x, p.y)
            distance = self._truth.true_distance_m()
        else:
            distance = self._odom_distance
        self._stats = replace(self._stats, distance_m=distance)

    def _event(self, t: float, level: str, text: str) -> None:
        self._events.append(Event(t, level, text))

    def _rtf(self) -> float:
        if len(self._rtf_window) < 2:
            return 0.0
        (t0, w0), (t1, w1) = self._rtf_window[0], self._rtf_window[-1]
        return (t1 - t0) / (w1 - w0) if w1 > w0 else 0.0

    def _snapshot(self, base: BaseState, cmd: VelocityCommand, reason: str, t: float) -> Snapshot:
        self._seq += 1
        truth_pose = self._truth.true_pose() if self._truth is not None else None
        mode = "estop" if self._estop else self._mode
        return Snapshot(
            seq=self._seq,
            t=t,
            real_time_factor=self._rtf(),
            mode=mode,
            estop=self._estop,
            base=base,
            command=cmd,
            stop_reason=reason,
            frames=self._frames,
            trajectory=self._traj.view(),
            base_health=self._base.health(),
            camera_health=self._cameras.health(),
            stats=self._stats,
            events=tuple(self._events),
            home=self._home,
            task_status=self._task_status,
            truth_pose=truth_pose,
            truth_trajectory=self._truth_traj.view() if self._truth is not None else None,
            layers=self._published_layers(),
        )

    def _published_layers(self) -> dict[str, Any]:
        layers = dict(self._layers)
        if self._plan is not None and self._task is not None:
            layers["plan"] = self._plan
        return layers
