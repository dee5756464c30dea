"""The safety layer: limits, E-stop, stale sensors, bumpers, ramps."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robot.core.config import Config
from robot.core.messages import BaseState, Bumpers, VelocityCommand
from robot.runtime.safety import SafetyFilter, clip_to_limits
from tests.runtime.support import base_state


def _state(t: float = 0.0, **kw: object) -> BaseState:
    return base_state(t, **kw)


def _settle(f: SafetyFilter, cmd: VelocityCommand, t0: float = 0.0, **kw: object):
    out = None
    for k in range(200):
        t = t0 + k * 0.05
        out = f.update(cmd, _state(t), t, estop=False, camera_t=t, **kw)  # type: ignore[arg-type]
    return out


@given(st.floats(-10, 10), st.floats(-10, 10))
def test_clip_never_exceeds_limits(v: float, w: float) -> None:
    from robot.core.config import load_config

    lim = load_config().limits
    c = clip_to_limits(VelocityCommand(v, w), lim)
    assert abs(c.v) <= lim.max_speed + 1e-12
    assert abs(c.w) <= math.radians(lim.max_turn_rate_deg) + 1e-12


def test_passes_within_limits_after_ramp(config: Config) -> None:
    f = SafetyFilter(config.limits)
    out = _settle(f, VelocityCommand(0.2, 0.1))
    assert out is not None and out.command == VelocityCommand(0.2, 0.1) and out.reason == ""


def test_acceleration_is_limited(config: Config) -> None:
    f = SafetyFilter(config.limits)
    f.update(VelocityCommand(), _state(0.0), 0.0, estop=False, camera_t=0.0)
    out = f.update(VelocityCommand(0.3, 0.0), _state(0.05), 0.05, estop=False, camera_t=0.05)
    assert out.command.v == pytest.approx(config.limits.max_accel * 0.05)


def test_stops_at_once(config: Config) -> None:
    f = SafetyFilter(config.limits)
    _settle(f, VelocityCommand(0.3, 0.0))
    out = f.update(VelocityCommand(), _state(20.0), 20.0, estop=False, camera_t=20.0)
    assert out.command.is_stop


@pytest.mark.parametrize(
    ("state_kw", "estop", "camera_age", "reason"),
    [
        ({}, True, 0.0, "E-stop"),
        ({"connected": False}, False, 0.0, "disconnected"),
        ({"mode": "passive"}, False, 0.0, "cannot drive"),
        ({"wheel_drop": True}, False, 0.0, "cannot drive"),
        ({}, False, 5.0, "camera images stale"),
    ],
)
def test_blocks_motion(
    config: Config, state_kw: dict, estop: bool, camera_age: float, reason: str
) -> None:
    f = SafetyFilter(config.limits)
    t = 10.0
    out = f.update(
        VelocityCommand(0.2, 0.0), _state(t, **state_kw), t, estop=estop, camera_t=t - camera_age
    )
    assert out.command.is_stop and reason in out.reason


def test_stale_base_state(config: Config) -> None:
    f = SafetyFilter(config.limits)
    out = f.update(VelocityCommand(0.2, 0.0), _state(0.0), 5.0, estop=False, camera_t=5.0)
    assert out.command.is_stop and "stale" in out.reason


def test_no_images_yet(config: Config) -> None:
    f = SafetyFilter(config.limits)
    out = f.update(VelocityCommand(0.2, 0.0), _state(0.0), 0.0, estop=False, camera_t=None)
    assert out.command.is_stop and "no camera" in out.reason


def test_bumper_blocks_forward_but_allows_backing_off(config: Config) -> None:
    f = SafetyFilter(config.limits)
    pressed = _state(1.0, bumpers=Bumpers(left=True))
    out = f.update(VelocityCommand(0.2, 0.1), pressed, 1.0, estop=False, camera_t=1.0)
    assert out.command.v == 0.0 and "bumper" in out.reason
    for k in range(40):
        t = 1.0 + k * 0.05
        out = f.update(
            VelocityCommand(-0.1, 0.0),
            _state(t, bumpers=Bumpers(left=True)),
            t,
            estop=False,
            camera_t=t,
        )
    assert out.command.v == pytest.approx(-0.1)
