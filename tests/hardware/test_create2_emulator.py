"""The emulated Create 2, spoken to byte by byte through pyserial on its pty."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator

import pytest
import serial

from robot.core.geometry import SE2
from robot.hardware import create2_protocol as oi
from robot.hardware.create2_emulator import Create2Emulator, FreeSpaceBody
from tests.hardware.conftest import wait_until


@pytest.fixture()
def port(emulator: Create2Emulator) -> Iterator[serial.SerialBase]:
    link = serial.serial_for_url(emulator.port, baudrate=115200, timeout=0.5)
    try:
        yield link
    finally:
        link.close()


def _mode(link: serial.SerialBase) -> int:
    link.reset_input_buffer()
    link.write(oi.cmd_sensors(35))
    reply = link.read(1)
    assert len(reply) == 1
    return reply[0]


def _safe(link: serial.SerialBase, emu: Create2Emulator) -> None:
    link.write(oi.cmd_start() + oi.cmd_safe())
    assert wait_until(lambda: emu.mode == oi.MODE_SAFE)


def test_off_until_start_then_modes(port: serial.SerialBase, emulator: Create2Emulator) -> None:
    port.write(oi.cmd_sensors(35))
    assert port.read(1) == b""  # Off: only Start is heard
    port.write(oi.cmd_start())
    assert _mode(port) == oi.MODE_PASSIVE
    port.write(oi.cmd_safe())
    assert _mode(port) == oi.MODE_SAFE
    port.write(oi.cmd_full())
    assert _mode(port) == oi.MODE_FULL
    port.write(bytes([oi.POWER]))
    assert _mode(port) == oi.MODE_PASSIVE
    port.write(oi.cmd_stop())
    assert wait_until(lambda: emulator.mode == oi.MODE_OFF)


def test_drive_ignored_in_passive(port: serial.SerialBase, emulator: Create2Emulator) -> None:
    port.write(oi.cmd_start() + oi.cmd_drive_direct(left_mm_s=100, right_mm_s=100))
    assert _mode(port) == oi.MODE_PASSIVE
    assert emulator.wheel_speeds() == (0, 0)
    port.write(oi.cmd_safe())
    assert _mode(port) == oi.MODE_SAFE
    assert emulator.wheel_speeds() == (0, 0)  # the ignored command was not latched


def test_drive_direct_right_first_and_drive_radius_codes(
    port: serial.SerialBase, emulator: Create2Emulator
) -> None:
    _safe(port, emulator)
    port.write(oi.cmd_drive_direct(left_mm_s=-50, right_mm_s=120))
    assert wait_until(lambda: emulator.wheel_speeds() == (-50, 120))
    port.write(oi.cmd_drive_straight(200))
    assert wait_until(lambda: emulator.wheel_speeds() == (200, 200))
    port.write(oi.cmd_drive(100, oi.RADIUS_SPIN_CCW))
    assert wait_until(lambda: emulator.wheel_speeds() == (-100, 100))
    port.write(oi.cmd_drive(100, oi.RADIUS_SPIN_CW))
    assert wait_until(lambda: emulator.wheel_speeds() == (100, -100))
    port.write(oi.cmd_drive(-200, 500))  # the spec's example: back along a left arc
    assert wait_until(lambda: emulator.wheel_speeds() == (-153, -247))
    # A 2000 mm radius is an arc, not straight (a known trap of other drivers).
    port.write(oi.cmd_drive(200, 2000))
    assert wait_until(lambda: emulator.wheel_speeds()[0] != emulator.wheel_speeds()[1])


def test_wheel_drop_in_safe_drops_to_passive_but_not_in_full(
    port: serial.SerialBase, emulator: Create2Emulator
) -> None:
    _safe(port, emulator)
    port.write(oi.cmd_drive_straight(100))
    assert wait_until(lambda: emulator.wheel_speeds() == (100, 100))
    emulator.set_wheel_drop(False, True)
    assert wait_until(lambda: emulator.mode == oi.MODE_PASSIVE)
    assert emulator.wheel_speeds() == (0, 0)
    port.write(oi.cmd_safe())  # refused while the wheel hangs
    time.sleep(0.05)
    assert _mode(port) == oi.MODE_PASSIVE
    port.write(oi.cmd_full() + oi.cmd_drive_straight(100))
    assert wait_until(lambda: emulator.wheel_speeds() == (100, 100))
    assert emulator.mode == oi.MODE_FULL  # Full mode has no safety drop


def test_sensors_and_query_list_replies(port: serial.SerialBase, emulator: Create2Emulator) -> None:
    port.write(oi.cmd_start())
    assert _mode(port) == oi.MODE_PASSIVE
    emulator.press_bumpers(True, False)
    emulator.set_wheel_drop(False, True)
    time.sleep(0.05)
    port.write(oi.cmd_query_list([7, 26, 35]))
    reply = port.read(4)
    assert reply[0] == oi.BUMP_LEFT | oi.WHEEL_DROP_RIGHT
    assert int.from_bytes(reply[1:3], "big") == 2696 and reply[3] == oi.MODE_PASSIVE
    port.write(oi.cmd_sensors(100))
    group = port.read(80)
    assert len(group) == 80
    assert oi.decode_packet(100, group)[26] == 2696


def test_stream_frames_and_hooks(port: serial.SerialBase, emulator: Create2Emulator) -> None:
    port.write(oi.cmd_start() + oi.cmd_stream(oi.DRIVER_STREAM_IDS))
    parser = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    frames: list[oi.StreamFrame] = []

    def pump(n: int) -> None:
        deadline = time.monotonic() + 5.0
        while len(frames) < n and time.monotonic() < deadline:
            frames.extend(parser.feed(port.read(max(1, port.in_waiting))))

    pump(5)
    assert len(frames) >= 5 and frames[-1].values[35] == oi.MODE_PASSIVE
    emulator.corrupt_frames(3)
    emulator.inject_garbage(bytes([19, 5, 0, 19, 19]))
    pump(20)
    assert parser.frames_corrupt == 3
    port.write(oi.cmd_pause_stream())
    time.sleep(0.1)
    port.reset_input_buffer()
    time.sleep(0.1)
    assert port.in_waiting == 0  # paused: silence
    port.write(oi.cmd_pause_stream(resume=True))
    n = len(frames)
    pump(n + 2)
    assert len(frames) >= n + 2


def test_encoders_count_in_commanded_direction(
    port: serial.SerialBase, emulator: Create2Emulator
) -> None:
    start = emulator.encoders()
    emulator.push_wheels(-100.0, -100.0)  # pushed backwards by hand, no command
    enc = emulator.encoders()
    assert oi.encoder_delta(start[0], enc[0]) == pytest.approx(100 / oi.MM_PER_COUNT, abs=1)
    assert emulator.true_travel_mm() == (-100.0, -100.0)
    _safe(port, emulator)
    port.write(oi.cmd_drive_straight(-100))
    assert wait_until(lambda: emulator.wheel_speeds() == (-100, -100))
    before = emulator.encoders()
    emulator.push_wheels(50.0, 50.0)  # pushed forward while commanded backwards
    after = emulator.encoders()
    assert oi.encoder_delta(before[0], after[0]) < 0


def test_kinematics_and_battery_with_fast_clock() -> None:
    body = FreeSpaceBody(SE2(1.0, 0.0, 0.0))
    with Create2Emulator(body, time_scale=50.0) as emu:
        link = serial.serial_for_url(emu.port, baudrate=115200, timeout=0.5)
        try:
            link.write(
                oi.cmd_start() + oi.cmd_safe() + oi.cmd_drive_direct(left_mm_s=100, right_mm_s=200)
            )
            assert wait_until(lambda: emu.true_travel_mm()[1] > 2000)
            link.write(oi.cmd_drive_direct(left_mm_s=0, right_mm_s=0))
            assert wait_until(lambda: emu.wheel_speeds() == (0, 0))
            left, right = emu.true_travel_mm()
            pose = body.pose
            # Constant-curvature arc: heading change = (dr - dl) / wheelbase.
            assert pose.theta == pytest.approx(
                math.remainder((right - left) / oi.WHEELBASE_MM, 2 * math.pi), abs=1e-6
            )
            assert right == pytest.approx(2 * left, rel=0.02)
            assert emu.battery_mah < 2696.0 - 0.5
        finally:
            link.close()


def test_disconnect_is_an_unplugged_adapter_and_reconnect_returns(
    emulator: Create2Emulator,
) -> None:
    link = serial.serial_for_url(emulator.port, baudrate=115200, timeout=0.5)
    link.write(oi.cmd_start())
    assert _mode(link) == oi.MODE_PASSIVE
    emulator.disconnect()
    with pytest.raises(serial.SerialException):
        link.read(1)
    link.close()
    with pytest.raises(serial.SerialException):
        serial.serial_for_url(emulator.port, baudrate=115200)
    emulator.reconnect()
    link = serial.serial_for_url(emulator.port, baudrate=115200, timeout=0.5)
    try:
        assert _mode(link) == oi.MODE_PASSIVE  # the robot kept its state
    finally:
        link.close()


def test_wrong_baud_gets_no_answer(emulator: Create2Emulator) -> None:
    link = serial.serial_for_url(emulator.port, baudrate=19200, timeout=0.2)
    try:
        link.write(oi.cmd_start() + oi.cmd_sensors(35))
        assert link.read(1) == b""
        assert emulator.mode == oi.MODE_OFF
    finally:
        link.close()


def test_records_received_commands(port: serial.SerialBase, emulator: Create2Emulator) -> None:
    t0 = time.monotonic()
    port.write(oi.cmd_start() + oi.cmd_safe())
    assert wait_until(lambda: len(emulator.received()) >= 2)
    got = emulator.received()
    assert [c.opcode for c in got[:2]] == [oi.START, oi.SAFE]
    assert all(c.t >= t0 for c in got)


def test_carries_the_simulators_body_into_a_wall(config) -> None:  # noqa: ANN001
    # base.kind create2-emulator: the simulator's SimBody plugs straight into
    # the emulator; its bumper contacts come back through the serial stream.
    from robot.core.messages import VelocityCommand
    from robot.hardware.create2_emulator import EmulatedCreate2Base
    from robot.sim.body import SimBody
    from robot.sim.worldfile import load_world

    world = load_world("hallway")
    start = SE2(world.start.x, world.start.y, -math.pi / 2)  # facing the south wall
    body = SimBody(world, config.body, start)
    gap = body.clearance((start.x, start.y)) - body.radius
    base = EmulatedCreate2Base(config, body=body, time_scale=5.0)
    base.open(time.monotonic())
    try:
        assert base.read(time.monotonic()).odom == start  # odometry frame = world frame
        bumped = wait_until(
            lambda: (
                base.command(VelocityCommand(0.3, 0.0), time.monotonic()) is None
                and base.read(time.monotonic()).bumpers.any
            ),
            timeout=5.0,
            step=0.03,
        )
        assert bumped
        s = base.read(time.monotonic())
        assert s.bumpers.left and s.bumpers.right  # head-on
        assert body.last_contact.touching
        assert start.y - body.pose.y == pytest.approx(gap, abs=0.01)
        assert s.odom.y <= body.pose.y + 0.01  # wheels may slip on: odometry never lags behind
    finally:
        base.close()
