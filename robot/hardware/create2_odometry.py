"""Wheel odometry of a Create 2 from its 16-bit encoder counters.

Pure code: fed with the cumulative (wrapping) encoder values of each stream
frame, it keeps the unwrapped wheel travel and integrates the pose with the
midpoint rule. Packets 19/20 (distance, angle) are not used: they are wrong
on older firmware (OI spec p.27, appendix B).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from robot.core.geometry import SE2
from robot.hardware.create2_protocol import MM_PER_COUNT, WHEELBASE_MM, encoder_delta


@dataclass(frozen=True)
class WheelTravel:
    """Unwrapped wheel travel since the start of odometry."""

    left_mm: float
    """Cumulative left wheel travel, mm (negative when reversing)."""
    right_mm: float
    """Cumulative right wheel travel, mm."""


class EncoderOdometry:
    """Pose and wheel travel from wrapping encoder counts.

    The first reading after construction (or :meth:`rebase`) only sets the
    reference; each later one adds the wrap-safe change
    ``((new - old + 0x8000) & 0xFFFF) - 0x8000`` of each counter.
    """

    def __init__(self, start: SE2 | None = None, wheelbase_mm: float = WHEELBASE_MM) -> None:
        if not wheelbase_mm > 0:
            raise ValueError(f"EncoderOdometry: wheelbase must be > 0 mm, got {wheelbase_mm}")
        self._b = wheelbase_mm
        pose = start or SE2()
        self._x, self._y, self._th = pose.x * 1000.0, pose.y * 1000.0, pose.theta  # mm, rad
        self._last: tuple[int, int] | None = None
        self._counts_l = 0
        self._counts_r = 0

    @property
    def pose(self) -> SE2:
        """Pose in the odometry frame (metres, radians)."""
        return SE2(self._x / 1000.0, self._y / 1000.0, self._th)

    @property
    def travel(self) -> WheelTravel:
        return WheelTravel(self._counts_l * MM_PER_COUNT, self._counts_r * MM_PER_COUNT)

    @property
    def counts(self) -> tuple[int, int]:
        """Unwrapped cumulative (left, right) counts."""
        return (self._counts_l, self._counts_r)

    def rebase(self) -> None:
        """Take the next reading as a new reference (after a reconnect)."""
        self._last = None

    def update(self, left: int, right: int) -> tuple[float, float]:
        """Add one reading of the wrapping counters; return (dl, dr) in mm."""
        if self._last is None:
            self._last = (left, right)
            return (0.0, 0.0)
        dcl = encoder_delta(self._last[0], left)
        dcr = encoder_delta(self._last[1], right)
        self._last = (left, right)
        self._counts_l += dcl
        self._counts_r += dcr
        dl, dr = dcl * MM_PER_COUNT, dcr * MM_PER_COUNT
        d = 0.5 * (dl + dr)
        dth = (dr - dl) / self._b
        mid = self._th + 0.5 * dth
        self._x += d * math.cos(mid)
        self._y += d * math.sin(mid)
        self._th += dth
        return (dl, dr)


class VelocityEstimator:
    """Body speed (v, w) from wheel travel over a sliding time window.

    One 15 ms frame moves a wheel a few counts at walking speed, so speeds
    are taken over ``window`` seconds of frames to tame the 0.44 mm
    quantisation.
    """

    def __init__(self, window: float, wheelbase_mm: float = WHEELBASE_MM) -> None:
        if not window > 0:
            raise ValueError(f"VelocityEstimator: window must be > 0 s, got {window}")
        self._window = window
        self._b = wheelbase_mm / 1000.0
        self._hist: deque[tuple[float, float, float]] = deque()

    def reset(self) -> None:
        self._hist.clear()

    def update(self, t: float, left_mm: float, right_mm: float) -> tuple[float, float]:
        """Add cumulative travel at time ``t`` (s); return (v m/s, w rad/s)."""
        h = self._hist
        h.append((t, left_mm, right_mm))
        while len(h) > 2 and t - h[1][0] >= self._window:
            h.popleft()
        t0, l0, r0 = h[0]
        dt = t - t0
        if dt <= 0:
            return (0.0, 0.0)
        vl = (left_mm - l0) / 1000.0 / dt
        vr = (right_mm - r0) / 1000.0 / dt
        return (0.5 * (vl + vr), (vr - vl) / self._b)
