"""One behaviour suite for every implementation of robot.core.interfaces.Base.

Each test gets ``make_base``, a factory returning a fresh, unopened base
built from the repository config, and drives it on the monotonic clock
(``t = time.monotonic()``), as the runtime does on hardware.

To add an implementation, add one entry to ``FACTORIES``, e.g.
``"sim": lambda cfg: SimBase(cfg, ...)``.

Margins are generous: the suite runs on a loaded 2-core machine; exact
figures live in the benchmarks (``python launch.py bench create2``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.interfaces import Base
from robot.core.messages import BaseState, VelocityCommand
from robot.hardware.create2_emulator import EmulatedCreate2Base


def _create2_emulator(config: Config) -> Base:
    """The serial driver talking to the emulated Create 2 over a real pty."""
    return EmulatedCreate2Base(config)


def _sim(config: Config) -> Base:
    """The simulator's base in the configured world."""
    from robot.sim.base import SimBase
    from robot.sim.worldfile import load_world

    return SimBase(config, load_world(config.sim.world), np.random.default_rng(config.sim.seed))


FACTORIES: dict[str, Callable[[Config], Base]] = {
    "create2-emulator": _create2_emulator,
    "sim": _sim,
}
"""Base kind -> factory of an unopened base."""

MODES = ("sim", "off", "passive", "safe", "full")


@pytest.fixture(params=sorted(FACTORIES))
def make_base(request: pytest.FixtureRequest, config: Config) -> Iterator[Callable[[], Base]]:
    made: list[Base] = []

    def factory() -> Base:
        b = FACTORIES[request.param](config)
        made.append(b)
        return b

    yield factory
    for b in made:
        b.close()


def _now() -> float:
    return time.monotonic()


def _opened(make_base: Callable[[], Base]) -> Base:
    b = make_base()
    b.open(_now())
    return b


def _moved(start: BaseState, now: BaseState) -> SE2:
    """Motion since ``start`` in the robot frame at ``start`` (odometry frames may differ)."""
    return start.odom.between(now.odom)


def _drive(b: Base, cmd: VelocityCommand, seconds: float, period: float = 0.05) -> list[BaseState]:
    """Renew ``cmd`` every ``period`` for ``seconds``; the states read meanwhile."""
    states = []
    end = _now() + seconds
    while _now() < end:
        b.command(cmd, _now())
        time.sleep(period)
        states.append(b.read(_now()))
    return states


def _idle(b: Base, seconds: float, period: float = 0.05) -> list[BaseState]:
    states = []
    end = _now() + seconds
    while _now() < end:
        time.sleep(period)
        states.append(b.read(_now()))
    return states


def test_implements_the_interface_and_reports_sane_state(make_base: Callable[[], Base]) -> None:
    b = _opened(make_base)
    assert isinstance(b, Base)
    s = b.read(_now())
    assert s.connected and s.can_drive and s.mode in MODES and s.fault == ""
    assert all(np.isfinite(s.odom.as_tuple()))
    _idle(b, 0.2)
    assert _moved(s, b.read(_now())).as_tuple() == pytest.approx((0.0, 0.0, 0.0), abs=1e-6)
    assert s.capacity_mah > 0 and 0 <= s.battery_mah <= s.capacity_mah
    assert s.voltage_mv > 0
    assert not s.bumpers.any and not s.wheel_drop
    assert b.health().ok


def test_drives_forward(make_base: Callable[[], Base], config: Config) -> None:
    b = _opened(make_base)
    s0 = b.read(_now())
    states = _drive(b, VelocityCommand(0.2, 0.0), 1.0)
    s = b.read(_now())
    m = _moved(s0, s)
    assert 0.1 < m.x < 0.35
    assert abs(m.y) < 0.02 and abs(m.theta) < 0.05
    assert s.wheel_left_m - s0.wheel_left_m > 0.1 and s.wheel_right_m - s0.wheel_right_m > 0.1
    cruise = [st.v for st in states[len(states) // 2 :]]  # after any acceleration ramp
    assert float(np.median(cruise)) == pytest.approx(0.2, rel=0.25)
    assert all(b2.t >= a.t for a, b2 in zip(states, states[1:], strict=False))


def test_turns_left_in_place(make_base: Callable[[], Base], config: Config) -> None:
    b = _opened(make_base)
    s0 = b.read(_now())
    w = math.radians(config.limits.max_turn_rate_deg)
    _drive(b, VelocityCommand(0.0, w), 1.0)
    s = b.read(_now())
    m = _moved(s0, s)
    assert 0.5 * w < m.theta < 1.6 * w
    assert math.hypot(m.x, m.y) < 0.02
    assert s.wheel_right_m - s0.wheel_right_m > s.wheel_left_m - s0.wheel_left_m


def test_speed_is_clipped_to_the_limits(make_base: Callable[[], Base], config: Config) -> None:
    b = _opened(make_base)
    s0 = b.read(_now())
    t0 = _now()
    states = _drive(b, VelocityCommand(5.0, 0.0), 0.8)
    elapsed = _now() - t0
    s = b.read(_now())
    assert 0.0 < _moved(s0, s).x <= config.limits.max_speed * elapsed * 1.15 + 0.01
    assert float(np.median([st.v for st in states])) <= config.limits.max_speed * 1.15


def test_watchdog_stops_without_new_commands(make_base: Callable[[], Base], config: Config) -> None:
    b = _opened(make_base)
    s0 = b.read(_now())
    b.command(VelocityCommand(0.2, 0.0), _now())
    _idle(b, config.base.watchdog + 0.7)
    x_stop = _moved(s0, b.read(_now())).x
    assert 0.0 < x_stop < 0.2 * (config.base.watchdog + 0.3)
    _idle(b, 0.3)
    s = b.read(_now())
    assert _moved(s0, s).x == pytest.approx(x_stop, abs=1e-3)
    assert abs(s.v) < 0.02


def test_stop_command_stops(make_base: Callable[[], Base], config: Config) -> None:
    b = _opened(make_base)
    s0 = b.read(_now())
    _drive(b, VelocityCommand(0.2, 0.0), 0.4)
    b.command(VelocityCommand.stop(), _now())
    _idle(b, 0.2 / config.limits.max_accel + 0.2)  # a base may ramp down within its limits
    x = _moved(s0, b.read(_now())).x
    assert x > 0.01
    _idle(b, 0.3)
    assert _moved(s0, b.read(_now())).x == pytest.approx(x, abs=1e-3)


def test_close_is_safe_and_idempotent(make_base: Callable[[], Base]) -> None:
    b = _opened(make_base)
    b.command(VelocityCommand(0.1, 0.0), _now())
    b.close()
    b.close()
