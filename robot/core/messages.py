"""Messages between the sensors, the base and the runtime.

Frozen dataclasses; field docstrings give units, frames and array shapes.
Times are seconds on the robot clock (simulated time in the simulator,
monotonic wall time on hardware). Stage outputs are defined beside their
stages; this module holds what every layer shares.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot.core.geometry import SE2


@dataclass(frozen=True)
class SensorFrames:
    """One complete sensor set: the stereo head, colour and tray images."""

    t: float
    """Capture time of the stereo images, s."""
    ref: NDArray[np.uint8]
    """Reference camera, rectified grey image (H, W)."""
    right: NDArray[np.uint8]
    """Right camera, rectified grey image (H, W); epipolar lines are rows."""
    top: NDArray[np.uint8] | None
    """Top camera, rectified grey image (H, W); epipolar lines are columns.
    None on a two-camera head."""
    colour: NDArray[np.uint8] | None
    """Colour camera, RGB image (Hc, Wc, 3); None when absent."""
    tray: NDArray[np.uint8] | None
    """Tray camera, RGB image (Ht, Wt, 3); None when absent."""
    colour_t: float | None = None
    """Capture time of the colour image, s (None = same as ``t``)."""
    tray_t: float | None = None
    """Capture time of the tray image, s (None = same as ``t``)."""

    def oldest_stamp(self) -> float:
        """Capture time of the oldest image in the set, s."""
        stamps = [self.t]
        if self.colour is not None and self.colour_t is not None:
            stamps.append(self.colour_t)
        if self.tray is not None and self.tray_t is not None:
            stamps.append(self.tray_t)
        return min(stamps)


@dataclass(frozen=True)
class VelocityCommand:
    """A body velocity for the base (robot frame)."""

    v: float = 0.0
    """Forward speed, m/s (negative drives backwards)."""
    w: float = 0.0
    """Turn rate, rad/s, counter-clockwise (positive turns left)."""

    @staticmethod
    def stop() -> VelocityCommand:
        return VelocityCommand(0.0, 0.0)

    @property
    def is_stop(self) -> bool:
        return self.v == 0.0 and self.w == 0.0


@dataclass(frozen=True)
class Bumpers:
    """Contact switches on the rim."""

    left: bool = False
    """Left bumper pressed (contact left of the heading)."""
    right: bool = False
    """Right bumper pressed (contact right of the heading)."""

    @property
    def any(self) -> bool:
        return self.left or self.right


@dataclass(frozen=True)
class BaseState:
    """What the mobile base reports."""

    t: float
    """Time of the reading, s."""
    odom: SE2
    """Pose of the robot in the odometry frame (from wheel encoders)."""
    v: float
    """Measured forward speed, m/s."""
    w: float
    """Measured turn rate, rad/s."""
    bumpers: Bumpers
    """Bumper switches."""
    wheel_drop: bool
    """A wheel has dropped (robot lifted or over an edge)."""
    battery_mah: float
    """Remaining battery charge, mAh."""
    capacity_mah: float
    """Battery capacity, mAh."""
    voltage_mv: float
    """Battery voltage, mV."""
    mode: str
    """Base mode: 'sim' for the simulator, or the OI mode of a Create 2
    ('off', 'passive', 'safe', 'full')."""
    connected: bool
    """False when the link to the base is lost (then nothing else is current)."""
    wheel_left_m: float = 0.0
    """Cumulative left wheel travel, m."""
    wheel_right_m: float = 0.0
    """Cumulative right wheel travel, m."""
    fault: str = ""
    """Human-readable problem (e.g. 'dropped to passive: wheel drop'); empty if none."""

    @property
    def can_drive(self) -> bool:
        """The base accepts drive commands in its current mode."""
        return self.connected and self.mode in ("sim", "safe", "full") and not self.wheel_drop


@dataclass(frozen=True)
class DeviceHealth:
    """Health of a device (base or camera source) for the status panel."""

    ok: bool
    """True when the device delivers fresh data."""
    message: str = ""
    """What is wrong, or a short status line when ok."""


@dataclass(frozen=True)
class Trajectory:
    """Recent robot positions for display."""

    t: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    """Times (N,), s."""
    xy: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    """Positions (N, 2) in the odometry frame, m."""
