"""The simulated base behind the Base interface (robot/sim/base.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.interfaces import Base
from robot.core.messages import VelocityCommand
from robot.sim.base import SimBase
from robot.sim.world import World
from robot.sim.worldfile import parse_world


def corridor() -> World:
    """A 30 x 4 m hall (inner faces x 0.05..29.95, y 0.05..3.95), start at (2, 2) facing +x."""
    return parse_world(
        {
            "name": "hall",
            "ceiling_height": 2.5,
            "floor": {"texture": "tiles", "grey": 120},
            "ceiling": {"texture": "panels", "grey": 200},
            "start": [2.0, 2.0, 0.0],
            "walls": [
                {
                    "name": "outer",
                    "points": [[0, 0], [30, 0], [30, 4], [0, 4]],
                    "closed": True,
                    "thickness": 0.1,
                    "surface": {"texture": "posters", "grey": 180},
                }
            ],
        },
        "hall.yaml",
    )


def with_sim(config: Config, **sim: object) -> Config:
    return dataclasses.replace(config, sim=dataclasses.replace(config.sim, **sim))


def make(config: Config, world: World | None = None, seed: int = 1) -> SimBase:
    base = SimBase(config, world or corridor(), np.random.default_rng(seed))
    base.open(0.0)
    return base


def drive(base: SimBase, cmd: VelocityCommand, t0: float, t1: float, every: float = 0.1) -> float:
    """Renew ``cmd`` every ``every`` seconds from t0 to t1, reading as we go; return t1."""
    t = t0
    while t < t1 - 1e-9:
        base.command(cmd, t)
        t = min(t1, t + every)
        base.read(t)
    return t1


def test_implements_the_base_interface(config: Config) -> None:
    base = make(config)
    assert isinstance(base, Base)
    state = base.read(0.0)
    assert state.mode == "sim" and state.connected and state.can_drive
    assert base.health().ok


def test_odometry_starts_equal_to_the_world(config: Config) -> None:
    world = corridor()
    base = make(config, world)
    state = base.read(0.0)
    assert state.odom == world.start == base.true_pose
    assert base.world is world


def test_speed_and_turn_rate_are_clipped(config: Config) -> None:
    base = make(config)
    drive(base, VelocityCommand(5.0, 0.0), 0.0, 3.0)
    x0 = base.true_pose.x
    drive(base, VelocityCommand(5.0, 0.0), 3.0, 5.0)
    assert (base.true_pose.x - x0) / 2.0 == pytest.approx(config.limits.max_speed, rel=1e-6)

    base = make(config)
    drive(base, VelocityCommand(0.0, 5.0), 0.0, 2.0)
    th0 = base.true_pose.theta
    drive(base, VelocityCommand(0.0, 5.0), 2.0, 4.0)
    rate = math.remainder(base.true_pose.theta - th0, 2 * math.pi) / 2.0
    assert rate == pytest.approx(math.radians(config.limits.max_turn_rate_deg), rel=1e-6)
    assert base.true_pose.x == pytest.approx(2.0, abs=1e-12)  # turning on the spot


def test_acceleration_is_limited(config: Config) -> None:
    base = make(config)
    a = config.limits.max_accel
    t_ramp = config.limits.max_speed / a
    drive(base, VelocityCommand(0.3, 0.0), 0.0, t_ramp)
    dt = 1.0 / config.sim.physics_hz
    n = round(t_ramp / dt)
    # Discrete ramp: speed k * a * dt during tick k = 1..n.
    expected = a * dt * dt * n * (n + 1) / 2
    assert base.true_pose.x - 2.0 == pytest.approx(expected, rel=1e-9)
    assert base.read(t_ramp).v == pytest.approx(config.limits.max_speed, rel=0.05)


def test_watchdog_stops_the_wheels(config: Config) -> None:
    base = make(config)
    drive(base, VelocityCommand(0.3, 0.0), 0.0, 2.0)  # cruising at 0.3 m/s
    x_last = base.true_pose.x
    base.command(VelocityCommand(0.3, 0.0), 2.0)  # ...then the commands stop coming
    wd, a = config.base.watchdog, config.limits.max_accel
    base.read(2.0 + wd + 1.0)
    x_stop = base.true_pose.x
    base.read(10.0)
    assert base.true_pose.x == x_stop
    state = base.read(10.0)
    assert state.v == 0.0 and state.w == 0.0
    # It drove on for the watchdog period, then braked at max_accel.
    coast = 0.3 * wd + 0.3 * 0.3 / (2 * a)
    assert x_stop - x_last == pytest.approx(coast, abs=0.005)


def test_renewed_commands_keep_driving(config: Config) -> None:
    base = make(config)
    drive(base, VelocityCommand(0.2, 0.0), 0.0, 10.0, every=0.2)
    assert base.true_pose.x - 2.0 == pytest.approx(0.2 * 10.0 - 0.2 * 0.2 / (2 * 0.5), abs=0.01)


def test_noise_free_odometry_equals_the_truth(config: Config) -> None:
    cfg = with_sim(config, odom_noise_trans=0.0, odom_noise_rot=0.0)
    base = make(cfg)
    drive(base, VelocityCommand(0.25, math.radians(8.0)), 0.0, 8.0)
    state = base.read(8.0)
    assert state.odom.x == pytest.approx(base.true_pose.x, abs=1e-9)
    assert state.odom.y == pytest.approx(base.true_pose.y, abs=1e-9)
    assert state.odom.theta == pytest.approx(base.true_pose.theta, abs=1e-9)
    assert 0.5 * (state.wheel_left_m + state.wheel_right_m) == pytest.approx(
        base.true_distance_m, abs=1e-9
    )


def _run(config: Config, seed: int) -> tuple[SE2, SE2, float, float]:
    base = make(config, seed=seed)
    drive(base, VelocityCommand(0.3, math.radians(5.0)), 0.0, 6.0)
    drive(base, VelocityCommand(0.2, -math.radians(10.0)), 6.0, 12.0)
    s = base.read(12.0)
    return s.odom, base.true_pose, s.wheel_left_m, s.wheel_right_m


def test_odometry_noise_is_deterministic_per_seed(config: Config) -> None:
    a, b, c = _run(config, 7), _run(config, 7), _run(config, 8)
    assert a == b
    assert a[1] == c[1]  # the truth does not depend on the seed
    assert a[0] != c[0]  # the odometry noise does
    err = a[0].distance_to(a[1])
    assert 0.0 < err < 0.2  # 1 cm/m noise over ~3 m: centimetres, not metres


def test_odometry_noise_grows_like_a_random_walk(config: Config) -> None:
    """Wheel error after 1 m has the configured standard deviation (1 cm at 0.01)."""
    cfg = with_sim(config, odom_noise_rot=0.0)
    errors = []
    for seed in range(40):
        base = make(cfg, seed=seed)
        drive(base, VelocityCommand(0.3, 0.0), 0.0, 4.0)
        s = base.read(6.0)
        true = base.true_distance_m
        errors.append(s.wheel_left_m - true)
        errors.append(s.wheel_right_m - true)
    sigma_expected = config.sim.odom_noise_trans * math.sqrt(base.true_distance_m)
    assert float(np.std(errors)) == pytest.approx(sigma_expected, rel=0.3)


def test_read_pattern_does_not_change_the_run(config: Config) -> None:
    a, b = make(config, seed=3), make(config, seed=3)
    for k in range(50):
        t = k * 0.1
        a.command(VelocityCommand(0.3, 0.1), t)
        b.command(VelocityCommand(0.3, 0.1), t)
        a.read(t + 0.1)
        for j in range(1, 8):
            b.read(t + j * 0.0137)
    sa, sb = a.read(5.0), b.read(5.0)
    assert sa.odom == sb.odom and a.true_pose == b.true_pose


def test_battery_drains_faster_when_driving(config: Config) -> None:
    idle, moving = make(config), make(config)
    full = idle.read(0.0).battery_mah
    idle.read(60.0)
    drive(moving, VelocityCommand(0.3, 0.0), 0.0, 60.0)
    s_idle, s_move = idle.read(60.0), moving.read(60.0)
    assert s_idle.battery_mah < full and s_move.battery_mah < s_idle.battery_mah
    idle_drop = full - s_idle.battery_mah
    assert idle_drop == pytest.approx(config.sim.battery_drain_ma * 60.0 / 3600.0, rel=1e-6)
    assert s_idle.voltage_mv < config.sim.battery_full_mv
    assert s_idle.capacity_mah == config.sim.battery_capacity_mah


def test_empty_battery_stops_the_wheels(config: Config) -> None:
    cfg = with_sim(config, battery_capacity_mah=1.0, battery_drain_ma=3600.0)  # empty after 1 s
    base = make(cfg)
    drive(base, VelocityCommand(0.3, 0.0), 0.0, 5.0)
    x = base.true_pose.x
    drive(base, VelocityCommand(0.3, 0.0), 5.0, 8.0)
    state = base.read(8.0)
    assert state.battery_mah == 0.0 and "battery" in state.fault
    assert base.true_pose.x == x


def test_driving_into_a_wall_bumps_and_counts_one_contact(config: Config) -> None:
    base = make(config)
    drive(base, VelocityCommand(0.3, 0.0), 0.0, 100.0, every=0.2)  # 30 m: far past the wall
    state = base.read(100.0)
    assert state.bumpers.left and state.bumpers.right
    assert base.contacts == 1 and base.bumper_presses == 1
    assert base.true_pose.x == pytest.approx(29.95 - config.body.radius, abs=1e-6)
    assert base.body.clearance((base.true_pose.x, base.true_pose.y)) >= config.body.radius - 1e-6
    # Back off: released; drive in again: a second contact.
    drive(base, VelocityCommand(-0.2, 0.0), 100.0, 102.0)
    assert not base.read(102.0).bumpers.any
    drive(base, VelocityCommand(0.3, 0.0), 102.0, 106.0)
    assert base.read(106.0).bumpers.any and base.contacts == 2


def test_a_bump_between_reads_is_reported(config: Config) -> None:
    near_wall = SE2(29.95 - config.body.radius - 0.01, 2.0, 0.0)
    base = make(config, dataclasses.replace(corridor(), start=near_wall))
    base.command(VelocityCommand(0.3, 0.0), 0.0)
    base.command(VelocityCommand(-0.3, 0.0), 0.6)  # bump, then back off before the read
    state = base.read(1.5)
    assert base.contacts == 1
    assert state.bumpers.left and state.bumpers.right
    assert not base.read(1.6).bumpers.any


def test_not_open_and_closed_states(config: Config) -> None:
    base = SimBase(config, corridor(), np.random.default_rng(0))
    assert not base.read(0.0).connected and not base.health().ok
    base.command(VelocityCommand(0.3, 0.0), 0.0)  # ignored before open
    base.open(0.0)
    base.read(1.0)
    assert base.true_pose.x == 2.0
    drive(base, VelocityCommand(0.3, 0.0), 1.0, 2.0)
    base.close()
    state = base.read(3.0)
    assert not state.connected and state.v == 0.0
    with pytest.raises(ValueError, match="finite"):
        base.command(VelocityCommand(float("nan"), 0.0), 3.0)


def test_time_never_runs_backwards(config: Config) -> None:
    base = make(config)
    drive(base, VelocityCommand(0.3, 0.0), 0.0, 2.0)
    x = base.true_pose.x
    state = base.read(1.0)
    assert base.true_pose.x == x and state.t == pytest.approx(2.0)
