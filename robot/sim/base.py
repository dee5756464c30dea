"""The simulated mobile base: the :class:`~robot.core.interfaces.Base` of the simulator.

Physics runs in fixed ticks of ``1 / sim.physics_hz`` counted from the time
the base was opened, so the same commands at the same times give the same
run whatever the pattern of ``read`` calls. Per tick: the command (clipped
to the speed limits, dropped after ``base.watchdog`` seconds without a new
one, like the real driver's watchdog) is approached within the acceleration
limits, the true body drives its wheels along the exact arc with collisions,
the wheel encoders report the true wheel travel plus noise, and the battery
drains.

Odometry noise (random walks, so the error does not depend on the tick
rate): each wheel's travel ``d`` gets a normal error of standard deviation
``sim.odom_noise_trans * sqrt(|d| * 1 m)``, and the heading gets an extra
error of ``sim.odom_noise_rot * sqrt(|dtheta| * 1 rad)`` folded into the
two wheels. The odometry pose is the integral of the reported wheel travel,
starting equal to the world's start pose (odometry frame == world frame at
the start).
"""

from __future__ import annotations

import math

import numpy as np

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.messages import BaseState, Bumpers, DeviceHealth, VelocityCommand
from robot.sim.body import Contact, SimBody, arc_motion
from robot.sim.world import World


class SimBase:
    """Simulated differential-drive base in a :class:`World` (mode 'sim')."""

    def __init__(self, config: Config, world: World, rng: np.random.Generator) -> None:
        self.world = world
        """The world the base drives in."""
        self.body = SimBody(world, config.body, world.start)
        """The true body (pose, collisions)."""
        self._rng = rng
        self._wheelbase = config.body.wheelbase
        self._max_v = config.limits.max_speed
        self._max_w = math.radians(config.limits.max_turn_rate_deg)
        self._acc_v = config.limits.max_accel
        self._acc_w = math.radians(config.limits.max_turn_accel_deg)
        self._watchdog = config.base.watchdog
        self._dt = 1.0 / config.sim.physics_hz
        self._k_trans = config.sim.odom_noise_trans
        self._k_rot = config.sim.odom_noise_rot
        self._capacity = config.sim.battery_capacity_mah
        self._drain = config.sim.battery_drain_ma
        self._drive = config.sim.battery_drive_ma
        self._full_mv = config.sim.battery_full_mv
        self._empty_mv = config.sim.battery_empty_mv

        self._opened = False
        self._t0 = 0.0
        self._ticks = 0
        self._cmd = VelocityCommand.stop()
        self._cmd_t = -math.inf
        self._v = 0.0
        self._w = 0.0
        self._odom = world.start
        self._wheel_l = 0.0
        self._wheel_r = 0.0
        self._meas_v = 0.0
        self._meas_w = 0.0
        self._battery = self._capacity
        self._touching = False
        self._pressed = False
        self._bump_l = False
        self._bump_r = False
        self.true_distance_m = 0.0
        """Distance the true robot centre has travelled, m."""
        self.contacts = 0
        """Number of contact events (a contact after none)."""
        self.bumper_presses = 0
        """Number of times a bumper went from released to pressed."""
        self.last_contact = Contact()
        """Contact state of the newest physics tick."""

    # ------------------------------------------------------------------ Base

    def open(self, t: float) -> None:
        """Start the physics clock at ``t``."""
        if not self._opened:
            self._t0 = float(t)
            self._ticks = 0
        self._opened = True

    def command(self, cmd: VelocityCommand, t: float) -> None:
        """Drive at ``cmd`` (clipped to the limits) from time ``t`` until the watchdog expires."""
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.w)):
            raise ValueError(f"SimBase.command: velocities must be finite, got {cmd}")
        if not self._opened:
            return
        self._advance(t)
        self._cmd = VelocityCommand(
            float(np.clip(cmd.v, -self._max_v, self._max_v)),
            float(np.clip(cmd.w, -self._max_w, self._max_w)),
        )
        self._cmd_t = float(t)

    def read(self, t: float) -> BaseState:
        """Advance the physics to ``t`` and report the state of the newest tick.

        Bumpers report any press since the previous read, so a short bump
        between two reads is not lost.
        """
        if not self._opened:
            return self._state(float(t), connected=False)
        self._advance(t)
        state = self._state(self.time, connected=True)
        self._bump_l = self.last_contact.bump_left
        self._bump_r = self.last_contact.bump_right
        return state

    def health(self) -> DeviceHealth:
        if not self._opened:
            return DeviceHealth(False, "simulated base not open")
        if self._battery <= 0.0:
            return DeviceHealth(True, "simulated base: battery empty")
        return DeviceHealth(True, f"simulated base in {self.world.name}")

    def close(self) -> None:
        """Stop the wheels and stop reporting."""
        self._cmd = VelocityCommand.stop()
        self._cmd_t = -math.inf
        self._v = self._w = 0.0
        self._meas_v = self._meas_w = 0.0
        self._opened = False

    # ------------------------------------------------------------------ truth

    @property
    def true_pose(self) -> SE2:
        """True pose of the robot, world frame."""
        return self.body.pose

    @property
    def time(self) -> float:
        """Time of the newest physics tick, s."""
        return self._t0 + self._ticks * self._dt

    @property
    def odom(self) -> SE2:
        """Odometry pose (world frame at the start)."""
        return self._odom

    @property
    def battery_mah(self) -> float:
        return self._battery

    # ------------------------------------------------------------------ physics

    def _advance(self, t: float) -> None:
        n = math.floor((float(t) - self._t0) / self._dt + 1e-9)
        while self._ticks < n:
            self._tick(self._t0 + self._ticks * self._dt)
            self._ticks += 1

    def _tick(self, t_start: float) -> None:
        dt = self._dt
        active = (t_start - self._cmd_t) < self._watchdog - 1e-12 and self._battery > 0.0
        target = self._cmd if active else VelocityCommand.stop()
        self._v += float(np.clip(target.v - self._v, -self._acc_v * dt, self._acc_v * dt))
        self._w += float(np.clip(target.w - self._w, -self._acc_w * dt, self._acc_w * dt))
        half = 0.5 * self._wheelbase
        v_l, v_r = self._v - self._w * half, self._v + self._w * half
        contact = self.body.step(v_l, v_r, dt)
        s = contact.fraction
        self.last_contact = contact
        if contact.blocked:
            self._v = self._w = 0.0  # the motors stall against the obstacle
        true_l, true_r = v_l * dt * s, v_r * dt * s
        self.true_distance_m += abs(0.5 * (true_l + true_r))

        noise = self._rng.standard_normal(3)
        dl = true_l + self._k_trans * math.sqrt(abs(true_l)) * noise[0]
        dr = true_r + self._k_trans * math.sqrt(abs(true_r)) * noise[1]
        extra = self._k_rot * math.sqrt(abs(true_r - true_l) / self._wheelbase) * noise[2]
        dl -= extra * half
        dr += extra * half
        d, dth = 0.5 * (dl + dr), (dr - dl) / self._wheelbase
        self._odom = self._odom @ arc_motion(d, dth)
        self._wheel_l += dl
        self._wheel_r += dr
        self._meas_v, self._meas_w = d / dt, dth / dt

        current = self._drain + self._drive * min(1.0, abs(self._v) / self._max_v)
        self._battery = max(0.0, self._battery - current * dt / 3600.0)

        if contact.touching and not self._touching:
            self.contacts += 1
        if contact.bumped and not self._pressed:
            self.bumper_presses += 1
        self._touching = contact.touching
        self._pressed = contact.bumped
        self._bump_l = self._bump_l or contact.bump_left
        self._bump_r = self._bump_r or contact.bump_right

    def _state(self, t: float, connected: bool) -> BaseState:
        frac = self._battery / self._capacity
        fault = "battery empty: wheels stopped" if self._battery <= 0.0 else ""
        return BaseState(
            t=t,
            odom=self._odom,
            v=self._meas_v if connected else 0.0,
            w=self._meas_w if connected else 0.0,
            bumpers=Bumpers(self._bump_l, self._bump_r),
            wheel_drop=False,
            battery_mah=self._battery,
            capacity_mah=self._capacity,
            voltage_mv=self._empty_mv + (self._full_mv - self._empty_mv) * frac,
            mode="sim",
            connected=connected,
            wheel_left_m=self._wheel_l,
            wheel_right_m=self._wheel_r,
            fault=fault,
        )
