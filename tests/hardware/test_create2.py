"""The Create 2 driver against the emulator over a real pseudo-terminal."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest

from robot.core.config import Config, load_config
from robot.core.errors import ConfigError, DeviceError
from robot.core.geometry import SE2
from robot.core.interfaces import Base
from robot.core.messages import VelocityCommand
from robot.hardware import create2_protocol as oi
from robot.hardware.create2 import Create2Base, wheel_speeds
from robot.hardware.create2_emulator import Create2Emulator, EmulatedCreate2Base
from tests.hardware.conftest import wait_until


def _cfg(**over: object) -> Config:
    return load_config(overrides=dict(over) if over else None)


@pytest.fixture()
def base(emulator: Create2Emulator, config: Config) -> Iterator[Create2Base]:
    b = Create2Base(config, port=emulator.port)
    b.open(time.monotonic())
    try:
        yield b
    finally:
        b.close()


def _drive_for(b: Create2Base, cmd: VelocityCommand, seconds: float, period: float = 0.05) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        b.command(cmd, time.monotonic())
        time.sleep(period)


def _drive_directs(emu: Create2Emulator) -> list[tuple[float, int, int]]:
    """(t, left, right) of every Drive Direct the emulator received."""
    out = []
    for c in emu.received():
        if c.opcode == oi.DRIVE_DIRECT:
            right, left = (int.from_bytes(c.data[i : i + 2], "big", signed=True) for i in (0, 2))
            out.append((c.t, left, right))
    return out


def _sent(emulator: Create2Emulator) -> int:
    return emulator.frames_sent + emulator.frames_corrupted


def _read_all(base: Create2Base) -> int:
    st = base.stats()
    return st.frames_ok + st.frames_corrupt


def _caught_up(base: Create2Base, emulator: Create2Emulator) -> None:
    """Wait for two more frames (they carry the current encoders) and for the
    driver to have read every frame sent so far."""
    n = _sent(emulator)
    assert wait_until(lambda: _sent(emulator) >= n + 2)
    n = _sent(emulator)
    assert wait_until(lambda: _read_all(base) >= n)


def _settle(base: Create2Base, emulator: Create2Emulator) -> None:
    """Stop the emulator's stream once it is current; let the driver read everything."""
    n = _sent(emulator)
    assert wait_until(lambda: _sent(emulator) >= n + 2)
    emulator.hold_stream(True)
    time.sleep(0.05)
    assert wait_until(lambda: _read_all(base) >= _sent(emulator))


# --------------------------------------------------------------------------- pure parts


def test_wheel_speeds_clip_and_keep_ratio() -> None:
    assert wheel_speeds(0.2, 0.0, 0.3, 1.0) == (200, 200)
    assert wheel_speeds(1.0, 0.0, 0.3, 1.0) == (300, 300)  # clipped to max_speed
    left, right = wheel_speeds(0.0, 1.0, 0.3, 0.5)  # w clipped to 0.5 rad/s
    assert (left, right) == (-59, 59)
    left, right = wheel_speeds(0.5, 3.0, 0.5, 4.0)  # one wheel over 500 mm/s
    assert max(abs(left), abs(right)) <= 500
    assert right / left == pytest.approx((500 + 352.5) / (500 - 352.5), rel=0.02)


# --------------------------------------------------------------------------- connect and drive


def test_open_reaches_safe_and_reports(base: Create2Base, emulator: Create2Emulator) -> None:
    assert isinstance(base, Base)
    s = base.read(time.monotonic())
    assert s.connected and s.mode == "safe" and emulator.mode == oi.MODE_SAFE
    assert s.capacity_mah == pytest.approx(2696) and s.voltage_mv > 12000
    assert s.fault == "" and base.health().ok
    ops = [c.opcode for c in emulator.received()]
    # Start before Safe, mode confirmed by packet-35 queries, then the stream.
    assert ops.index(oi.START) < ops.index(oi.SAFE) < ops.index(oi.STREAM)
    assert oi.SENSORS in ops[ops.index(oi.START) : ops.index(oi.SAFE)]


def test_command_sends_drive_direct_right_first(
    base: Create2Base, emulator: Create2Emulator
) -> None:
    base.command(VelocityCommand(0.1, 0.1), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() != (0, 0))
    left, right = emulator.wheel_speeds()
    expected = wheel_speeds(0.1, 0.1, 0.3, math.radians(10.0))
    assert (left, right) == expected and right > left
    _, l_sent, r_sent = _drive_directs(emulator)[-1]
    assert (l_sent, r_sent) == expected


def test_speed_limits_apply(base: Create2Base, emulator: Create2Emulator) -> None:
    base.command(VelocityCommand(2.0, 0.0), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() != (0, 0))
    assert emulator.wheel_speeds() == (300, 300)  # limits.max_speed = 0.30 m/s


def test_drives_and_integrates_odometry(base: Create2Base, emulator: Create2Emulator) -> None:
    _drive_for(base, VelocityCommand(0.2, 0.0), 0.5)
    base.command(VelocityCommand.stop(), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() == (0, 0))
    _caught_up(base, emulator)
    s = base.read(time.monotonic())
    true_l, true_r = emulator.true_travel_mm()
    assert true_l > 50
    assert abs(s.wheel_left_m * 1000 - true_l) < 1.0 and abs(s.wheel_right_m * 1000 - true_r) < 1.0
    assert s.odom.x == pytest.approx(true_l / 1000, abs=2e-3) and abs(s.odom.y) < 1e-3


def test_start_pose_is_the_odometry_origin(emulator: Create2Emulator, config: Config) -> None:
    b = Create2Base(config, port=emulator.port, start_pose=SE2(2.0, -1.0, math.pi / 2))
    b.open(time.monotonic())
    try:
        _drive_for(b, VelocityCommand(0.2, 0.0), 0.3)
        b.command(VelocityCommand.stop(), time.monotonic())
        assert wait_until(lambda: emulator.wheel_speeds() == (0, 0))
        _caught_up(b, emulator)
        s = b.read(time.monotonic())
        assert s.odom.x == pytest.approx(2.0, abs=2e-3)
        assert s.odom.y > -1.0 + 0.02
        assert s.odom.theta == pytest.approx(math.pi / 2, abs=1e-3)
    finally:
        b.close()


# --------------------------------------------------------------------------- link quality


def test_garbage_between_frames_loses_no_good_frame(
    base: Create2Base, emulator: Create2Emulator
) -> None:
    import numpy as np

    rng = np.random.default_rng(7)
    for _ in range(40):
        junk = rng.integers(0, 256, int(rng.integers(1, 30)), dtype=np.uint8).tobytes()
        emulator.inject_garbage(junk + bytes([19]))  # always include a false header
        time.sleep(0.02)
    _settle(base, emulator)
    st = base.stats()
    assert emulator.garbage_sent > 40
    assert st.frames_ok == emulator.frames_sent  # 0 lost good frames
    assert st.frames_corrupt == 0


def test_corrupt_frames_counted_and_never_applied(
    base: Create2Base, emulator: Create2Emulator
) -> None:
    for _ in range(10):
        base.command(VelocityCommand(0.25, 0.0), time.monotonic())
        emulator.corrupt_frames(2)
        time.sleep(0.05)
    base.command(VelocityCommand.stop(), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() == (0, 0))
    assert wait_until(lambda: emulator.frames_corrupted == 20)
    _settle(base, emulator)
    st = base.stats()
    assert st.frames_corrupt == 20 and st.frames_ok == emulator.frames_sent
    s = base.read(time.monotonic())
    true_l, true_r = emulator.true_travel_mm()
    # A corrupt frame carries a left encoder off by >= 85 counts (38 mm): had one
    # been applied, the odometry would be off by that much.
    assert abs(s.wheel_left_m * 1000 - true_l) < 1.0
    assert abs(s.wheel_right_m * 1000 - true_r) < 1.0


def test_odometry_10m_with_reversing_across_the_wrap(config: Config) -> None:
    # Physics runs 20x faster than the wall clock; encoders start near +32767
    # so forward and reverse both cross the 16-bit wrap.
    b = EmulatedCreate2Base(config, time_scale=20.0, encoders=(32000, 32000))
    b.open(time.monotonic())
    emu = b.emulator
    try:
        crossings = 0
        last = emu.encoders()

        def leg(cmd: VelocityCommand, metres: float) -> None:
            """Drive ``cmd`` until the wheels have travelled ``metres`` on average."""
            nonlocal crossings, last
            done, prev = 0.0, emu.true_travel_mm()
            while done < metres * 1000:
                b.command(cmd, time.monotonic())
                time.sleep(0.02)
                cur, now = emu.true_travel_mm(), emu.encoders()
                done += (abs(cur[0] - prev[0]) + abs(cur[1] - prev[1])) / 2
                crossings += sum(abs(n - o) > 32768 for n, o in zip(now, last, strict=True))
                prev, last = cur, now

        leg(VelocityCommand(0.3, 0.0), 4.0)
        leg(VelocityCommand(0.0, math.radians(10.0)), 0.3)
        leg(VelocityCommand(-0.3, 0.0), 6.0)
        b.command(VelocityCommand.stop(), time.monotonic())
        assert wait_until(lambda: emu.wheel_speeds() == (0, 0))
        _caught_up(b, emu)
        s = b.read(time.monotonic())
        true_l, true_r = emu.true_travel_mm()
        assert abs(true_l) + abs(true_r) > 2 * 1_500  # 4 m out, 6 m back
        assert crossings >= 2
        assert abs(s.wheel_left_m * 1000 - true_l) < 1.0
        assert abs(s.wheel_right_m * 1000 - true_r) < 1.0
        assert b.stats().frames_corrupt == 0
    finally:
        b.close()


# --------------------------------------------------------------------------- safety


def test_watchdog_stops_the_wheels(base: Create2Base, emulator: Create2Emulator) -> None:
    base.command(VelocityCommand(0.2, 0.0), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() != (0, 0))
    assert wait_until(lambda: emulator.wheel_speeds() == (0, 0), timeout=3.0)
    cmds = _drive_directs(emulator)
    moving = [c for c in cmds if (c[1], c[2]) != (0, 0)]
    stops = [c for c in cmds if (c[1], c[2]) == (0, 0) and c[0] > moving[-1][0]]
    latency = stops[0][0] - moving[-1][0]
    # The bar is 0.3 s + one stream period; tests allow scheduling slack on a
    # loaded machine (the exact figure is in `bench create2`).
    assert 0.3 - 0.1 <= latency < 0.3 + 0.6
    assert base.stats().watchdog_stops == 1


def test_renewed_commands_keep_driving(base: Create2Base, emulator: Create2Emulator) -> None:
    _drive_for(base, VelocityCommand(0.1, 0.0), 0.8, period=0.1)
    assert emulator.wheel_speeds() == (100, 100)
    assert base.stats().watchdog_stops == 0


def test_wheel_drop_drops_to_passive_and_stops_commanding(
    base: Create2Base, emulator: Create2Emulator
) -> None:
    base.command(VelocityCommand(0.1, 0.0), time.monotonic())
    emulator.set_wheel_drop(True, False)
    assert wait_until(lambda: "wheel drop" in base.read(time.monotonic()).fault)
    s = base.read(time.monotonic())
    assert s.mode == "passive" and s.wheel_drop and not s.can_drive and not base.health().ok
    n = len(_drive_directs(emulator))
    for _ in range(5):
        base.command(VelocityCommand(0.1, 0.0), time.monotonic())
    time.sleep(0.05)
    assert len(_drive_directs(emulator)) == n  # no drive commands while Passive
    assert emulator.wheel_speeds() == (0, 0)
    # Cause gone and no motion asked for: the driver re-enters Safe by itself.
    emulator.set_wheel_drop(False, False)
    base.command(VelocityCommand.stop(), time.monotonic())
    assert wait_until(lambda: base.read(time.monotonic()).mode == "safe", timeout=5.0)
    assert base.read(time.monotonic()).fault == ""


def test_charger_drop_is_reported(base: Create2Base, emulator: Create2Emulator) -> None:
    emulator.set_docked(True)
    assert wait_until(lambda: "charger" in base.read(time.monotonic()).fault)
    assert emulator.mode == oi.MODE_PASSIVE
    emulator.set_docked(False)


def test_close_stops_and_leaves_passive(emulator: Create2Emulator, config: Config) -> None:
    b = Create2Base(config, port=emulator.port)
    b.open(time.monotonic())
    b.command(VelocityCommand(0.2, 0.0), time.monotonic())
    assert wait_until(lambda: emulator.wheel_speeds() != (0, 0))
    b.close()
    assert emulator.wheel_speeds() == (0, 0)
    assert emulator.mode == oi.MODE_PASSIVE and b.closed_mode == "passive"
    s = b.read(time.monotonic())
    assert not s.connected
    b.close()  # idempotent


# --------------------------------------------------------------------------- disconnect


def test_disconnect_reports_and_reconnects(config: Config) -> None:
    cfg = load_config(
        overrides={"base.create2.reconnect_min": 0.05, "base.create2.reconnect_max": 0.2}
    )
    emu = Create2Emulator().start()
    b = Create2Base(cfg, port=emu.port)
    try:
        b.open(time.monotonic())
        b.command(VelocityCommand(0.1, 0.0), time.monotonic())
        emu.disconnect()
        assert wait_until(lambda: not b.read(time.monotonic()).connected)
        s = b.read(time.monotonic())  # never raises
        assert "disconnected" in s.fault and not b.health().ok
        b.command(VelocityCommand(0.1, 0.0), time.monotonic())  # no crash while down
        time.sleep(0.3)  # several failed reconnect attempts (the port is gone)
        assert not b.read(time.monotonic()).connected
        emu.reconnect()
        assert wait_until(lambda: b.read(time.monotonic()).connected, timeout=5.0)
        s = b.read(time.monotonic())
        assert s.mode == "safe" and s.fault == "" and b.stats().reconnects == 1
        assert emu.wheel_speeds() == (0, 0)  # re-initialised: stopped
        b.command(VelocityCommand(0.1, 0.0), time.monotonic())
        assert wait_until(lambda: emu.wheel_speeds() == (100, 100))
    finally:
        b.close()
        emu.stop()


def test_silent_robot_counts_as_link_down(config: Config) -> None:
    cfg = load_config(
        overrides={"base.create2.reconnect_min": 0.05, "base.create2.reconnect_max": 0.1}
    )
    emu = Create2Emulator().start()
    b = Create2Base(cfg, port=emu.port)
    try:
        b.open(time.monotonic())
        emu.hold_stream(True)
        assert wait_until(lambda: not b.read(time.monotonic()).connected)
        assert "no sensor frame" in b.read(time.monotonic()).fault
        emu.hold_stream(False)
        assert wait_until(lambda: b.read(time.monotonic()).connected, timeout=5.0)
    finally:
        b.close()
        emu.stop()


# --------------------------------------------------------------------------- bad config


def test_unknown_port_names_the_key(config: Config) -> None:
    b = Create2Base(config, port="/dev/does-not-exist-create2")
    with pytest.raises(DeviceError, match=r"base\.create2\.port.*does-not-exist"):
        b.open(time.monotonic())
    b2 = Create2Base(config, port="nosuchscheme://x")
    with pytest.raises(DeviceError, match=r"base\.create2\.port"):
        b2.open(time.monotonic())


def test_baud_not_spoken_by_the_oi_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match=r"base\.create2\.baud.*115200"):
        Create2Base(_cfg(**{"base.create2.baud": 115201}))


def test_wrong_baud_gives_a_clear_device_error(emulator: Create2Emulator) -> None:
    cfg = _cfg(**{"base.create2.baud": 57600, "base.create2.connect_timeout": 0.5})
    b = Create2Base(cfg, port=emulator.port)
    with pytest.raises(DeviceError, match=r"base\.create2\.baud") as e:
        b.open(time.monotonic())
    assert "57600" in str(e.value)


def test_reconnect_delays_must_be_ordered() -> None:
    with pytest.raises(ConfigError, match="reconnect_min"):
        Create2Base(_cfg(**{"base.create2.reconnect_min": 5.0, "base.create2.reconnect_max": 1.0}))


def test_command_before_open_and_bad_values(base: Create2Base, config: Config) -> None:
    with pytest.raises(RuntimeError):
        Create2Base(config).command(VelocityCommand(0.1, 0.0), 0.0)
    with pytest.raises(ValueError, match="finite"):
        base.command(VelocityCommand(math.nan, 0.0), time.monotonic())
