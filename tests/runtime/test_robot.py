"""The runtime loop with stand-in devices: commands, modes, safety, snapshots."""

from __future__ import annotations

import math

import pytest

from robot.core.config import Config
from robot.runtime.commands import EStop, ManualDrive, SetHome, StartTask, Stop, StopTask
from robot.runtime.robot import Robot
from robot.runtime.tasks import DriveSegment, ScriptedDrive
from tests.fakes import FakeBase, FakeCameras


def _robot(config: Config, **kw: object) -> tuple[Robot, FakeBase]:
    base = FakeBase(config, bump_after_x=kw.pop("bump_after_x", None))  # type: ignore[arg-type]
    cams = FakeCameras(config, stall_after=kw.pop("stall_after", None))  # type: ignore[arg-type]
    robot = Robot(config, base, cams, **kw)  # type: ignore[arg-type]
    robot.open(0.0)
    return robot, base


def _run(robot: Robot, t0: float, seconds: float, each=None):
    hz = robot.config.rates.control_hz
    snap = None
    for k in range(int(seconds * hz)):
        t = t0 + k / hz
        if each is not None:
            each(robot, t)
        snap = robot.tick(t)
    return snap


def test_held_drive_moves_and_release_stops(config: Config) -> None:
    robot, base = _robot(config)
    snap = _run(robot, 0.0, 2.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.mode == "manual" and snap.base.odom.x > 0.3
    x_released = snap.base.odom.x
    snap = _run(robot, 2.0, 2.0)
    assert snap.mode == "idle" and snap.command.is_stop
    # After release the robot coasts at most for the command TTL.
    assert snap.base.odom.x - x_released <= config.limits.manual_speed * (
        config.limits.command_ttl + 0.2
    )


def test_manual_speed_and_forged_values_are_clipped(config: Config) -> None:
    robot, base = _robot(config)
    snap = _run(robot, 0.0, 3.0, lambda r, t: r.commands.put(ManualDrive(50.0, -50.0)))
    assert abs(snap.command.v) <= config.limits.max_speed
    assert abs(snap.command.w) <= math.radians(config.limits.max_turn_rate_deg) + 1e-12
    snap = _run(robot, 3.0, 1.0, lambda r, t: r.commands.put(ManualDrive(float("nan"), 0.0)))
    assert snap.command.v == 0.0


def test_estop_latches_until_released(config: Config) -> None:
    robot, base = _robot(config)
    _run(robot, 0.0, 1.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    robot.commands.put(EStop(True))
    snap = _run(robot, 1.0, 2.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.estop and snap.mode == "estop" and snap.command.is_stop
    x = snap.base.odom.x
    snap = _run(robot, 3.0, 1.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.base.odom.x == pytest.approx(x)
    robot.commands.put(EStop(False))
    snap = _run(robot, 4.0, 1.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert not snap.estop and snap.base.odom.x > x


def test_bumper_hit_stops_and_is_reported(config: Config) -> None:
    robot, base = _robot(config, bump_after_x=0.3)
    snap = _run(robot, 0.0, 4.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.stats.bumper_hits == 1
    assert snap.base.bumpers.any and snap.command.v <= 0.0
    assert any("bumper hit" in e.text for e in snap.events)


def test_stale_cameras_stop_motion(config: Config) -> None:
    robot, base = _robot(config, stall_after=1.0)
    snap = _run(robot, 0.0, 3.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.command.is_stop and "stale" in snap.stop_reason


def test_task_start_stop_and_manual_override(config: Config) -> None:
    import numpy as np

    def factory() -> ScriptedDrive:
        return ScriptedDrive(
            (DriveSegment(0.2, 0.0, 100.0),),
            np.random.default_rng(0),
            backoff_speed=0.1,
            turn_rate=0.1,
        )

    robot, base = _robot(config, tasks={"drive": factory})
    robot.commands.put(StartTask("explore"))
    snap = _run(robot, 0.0, 0.5)
    assert snap.mode == "idle" and any("not available" in e.text for e in snap.events)
    robot.commands.put(StartTask("drive"))
    snap = _run(robot, 0.5, 2.0)
    assert snap.mode == "drive" and snap.base.odom.x > 0.1
    robot.commands.put(ManualDrive(0.0, 1.0))
    snap = _run(robot, 2.5, 0.1)
    assert snap.mode == "manual"
    robot.commands.put(StartTask("drive"))
    robot.commands.put(StopTask())
    snap = _run(robot, 2.6, 0.5)
    assert snap.mode == "idle"
    robot.commands.put(Stop())
    robot.commands.put(SetHome())
    snap = _run(robot, 3.1, 0.1)
    assert snap.home is not None


def test_snapshots_are_numbered_and_trajectory_grows(config: Config) -> None:
    robot, base = _robot(config)
    first = robot.tick(0.0)
    snap = _run(robot, 0.05, 3.0, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    assert snap.seq > first.seq
    assert len(snap.trajectory.xy) > 10
    assert snap.trajectory.xy[-1, 0] == pytest.approx(snap.base.odom.x, abs=0.03)
    assert robot.latest() is snap


def test_close_stops_base(config: Config) -> None:
    robot, base = _robot(config)
    _run(robot, 0.0, 0.5, lambda r, t: r.commands.put(ManualDrive(1.0, 0.0)))
    robot.close()
    assert base.closed and base.commands[-1][1].is_stop
