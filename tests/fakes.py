"""Minimal stand-ins for a base and a camera source, for runtime and app tests.

They implement the same interfaces as the simulator and the hardware but
know nothing of a world: the base integrates a unicycle, the cameras return
seeded noise. Tests of the real implementations live beside them.
"""

from __future__ import annotations

import math

import numpy as np

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.messages import BaseState, Bumpers, DeviceHealth, SensorFrames, VelocityCommand


class FakeBase:
    """A unicycle with a watchdog; ``bump_after_x`` presses both bumpers past x."""

    def __init__(self, config: Config, bump_after_x: float | None = None) -> None:
        self._cfg = config
        self.pose = SE2()
        self._cmd = VelocityCommand()
        self._cmd_t = -math.inf
        self._t: float | None = None
        self._bump_x = bump_after_x
        self.connected = True
        self.commands: list[tuple[float, VelocityCommand]] = []
        self.closed = False

    def open(self, t: float) -> None:
        self._t = t

    def command(self, cmd: VelocityCommand, t: float) -> None:
        self._cmd, self._cmd_t = cmd, t
        self.commands.append((t, cmd))

    def _bumped(self) -> bool:
        return self._bump_x is not None and self.pose.x >= self._bump_x

    def read(self, t: float) -> BaseState:
        if self._t is None:
            self._t = t
        dt = max(0.0, t - self._t)
        self._t = t
        cmd = self._cmd if t - self._cmd_t <= self._cfg.base.watchdog else VelocityCommand()
        v = cmd.v
        if self._bumped() and v > 0:
            v = 0.0
        self.pose = self.pose @ SE2(v * dt, 0.0, cmd.w * dt)
        b = self._bumped()
        return BaseState(
            t=t,
            odom=self.pose,
            v=v,
            w=cmd.w,
            bumpers=Bumpers(b, b),
            wheel_drop=False,
            battery_mah=2000.0,
            capacity_mah=2696.0,
            voltage_mv=14800.0,
            mode="sim",
            connected=self.connected,
        )

    def health(self) -> DeviceHealth:
        return DeviceHealth(self.connected, "fake base")

    def close(self) -> None:
        self.closed = True


class FakeCameras:
    """Seeded noise images at rates.camera_hz; ``stall_after`` stops delivering."""

    def __init__(self, config: Config, seed: int = 0, stall_after: float | None = None) -> None:
        k = config.rig.stereo.camera
        self._shape = (k.height, k.width)
        self._rng = np.random.default_rng(seed)
        self._period = 1.0 / config.rates.camera_hz
        self._next = 0.0
        self._stall = stall_after
        self.closed = False

    def grab(self, t: float) -> SensorFrames | None:
        if t + 1e-9 < self._next or (self._stall is not None and t > self._stall):
            return None
        self._next = t + self._period
        img = self._rng.integers(0, 256, self._shape, dtype=np.uint8)
        rgb = np.repeat(img[..., None], 3, axis=2)
        return SensorFrames(t=t, ref=img, right=img, top=img, colour=rgb, tray=rgb[:60, :80])

    def health(self) -> DeviceHealth:
        return DeviceHealth(True, "fake cameras")

    def close(self) -> None:
        self.closed = True
