"""The safety layer: the last word on every velocity sent to the base.

Whatever asks for motion (a held button, a task), this filter decides what
the base actually gets: nothing while the E-stop is engaged, the base is
disconnected, stale or in a mode that cannot drive, or the images are stale;
no forward motion while a bumper is pressed; and never more than the speed
and acceleration limits of config.yaml.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from robot.core.config import LimitsConfig
from robot.core.messages import BaseState, VelocityCommand


@dataclass(frozen=True)
class SafetyDecision:
    """What the safety layer lets through, and why it held back."""

    command: VelocityCommand
    """Velocity to send to the base (robot frame)."""
    reason: str
    """Why motion is blocked or reduced ('' when the request passed unchanged)."""


def clip_to_limits(cmd: VelocityCommand, limits: LimitsConfig) -> VelocityCommand:
    """Clip a body velocity to the configured speed and turn-rate limits."""
    w_max = math.radians(limits.max_turn_rate_deg)
    v = min(max(cmd.v, -limits.max_speed), limits.max_speed)
    w = min(max(cmd.w, -w_max), w_max)
    return VelocityCommand(v, w)


def _ramp(previous: float, target: float, max_step: float) -> float:
    """Approach ``target`` by at most ``max_step`` when speeding up; slow down at once."""
    if target * previous < 0.0:
        previous = 0.0  # reversing: stop first, then speed up the other way
    if abs(target) <= abs(previous):
        return target
    return min(max(target, previous - max_step), previous + max_step)


class SafetyFilter:
    """Stateful filter (it remembers the last command for acceleration limits)."""

    def __init__(self, limits: LimitsConfig, *, cameras_required: bool = True) -> None:
        self._limits = limits
        self._cameras_required = cameras_required
        self._last = VelocityCommand.stop()
        self._last_t: float | None = None

    def reset(self) -> None:
        self._last = VelocityCommand.stop()
        self._last_t = None

    def update(
        self,
        desired: VelocityCommand,
        base: BaseState,
        t: float,
        *,
        estop: bool,
        camera_t: float | None,
    ) -> SafetyDecision:
        """Filter ``desired`` given the base state, the E-stop and the image age.

        ``camera_t`` is the capture time of the newest sensor set (None when
        none has arrived yet).
        """
        lim = self._limits
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        reason = ""
        if estop:
            reason = "E-stop engaged"
        elif not base.connected:
            reason = "base disconnected"
        elif t - base.t > lim.stale_base:
            reason = f"base state stale ({t - base.t:.2f} s old)"
        elif not base.can_drive:
            reason = base.fault or f"base cannot drive in mode '{base.mode}'"
        elif self._cameras_required and camera_t is None:
            reason = "no camera images yet"
        elif self._cameras_required and t - camera_t > lim.stale_camera:
            reason = f"camera images stale ({t - camera_t:.2f} s old)"
        if reason:
            self._last = VelocityCommand.stop()
            return SafetyDecision(self._last, reason)

        cmd = clip_to_limits(desired, lim)
        if cmd != desired:
            reason = "speed limited"
        if base.bumpers.any and cmd.v > 0.0:
            cmd = VelocityCommand(0.0, cmd.w)
            reason = "bumper pressed: forward motion blocked"
        v = _ramp(self._last.v, cmd.v, lim.max_accel * dt)
        w = _ramp(self._last.w, cmd.w, math.radians(lim.max_turn_accel_deg) * dt)
        self._last = VelocityCommand(v, w)
        return SafetyDecision(self._last, reason)
