"""iRobot Create 2 base driver over a serial port (Open Interface).

:class:`Create2Base` implements :class:`robot.core.interfaces.Base`:

- ``open`` opens the port with ``serial.serial_for_url`` (device paths and
  pyserial URLs), sends Start and Safe and confirms each mode by polling
  packet 35 with a timeout, then starts a 15 ms sensor stream;
- a background reader thread feeds the stream to a resynchronising
  :class:`~robot.hardware.create2_protocol.StreamParser` and integrates
  odometry from the 16-bit encoders (wrap-safe both ways);
- ``command`` turns (v, w) into Drive Direct wheel speeds within the speed
  limits; a watchdog thread stops the wheels when no command arrived for
  ``base.watchdog`` seconds, because the robot itself drives on forever;
- a drop to Passive (wheel drop, cliff, charger) stops commanding and is
  reported in ``BaseState.fault``; Safe is re-entered once the cause is gone
  and no motion is being asked for;
- a lost link (unplugged adapter, silent robot) is reported with
  ``connected=False`` and the port is reopened with exponential backoff;
- ``close`` stops the wheels and leaves the robot in Passive mode.

The hardware layer is the one place that reads ``time.monotonic``: state
stamps and the watchdog use it, so callers should pass monotonic times too.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass

import serial

from robot.core.config import Config
from robot.core.errors import ConfigError, DeviceError
from robot.core.geometry import SE2
from robot.core.messages import BaseState, Bumpers, DeviceHealth, VelocityCommand
from robot.hardware import create2_protocol as oi
from robot.hardware.create2_odometry import EncoderOdometry, VelocityEstimator

READ_TIMEOUT = 0.01
"""Serial read timeout of the reader loop, s (below one 15 ms stream period)."""
WRITE_TIMEOUT = 0.2
"""A write blocked this long means the link is broken, s."""
POLL_REPLY_TIMEOUT = 0.05
"""Wait for the one-byte reply to a packet-35 query, s."""
QUIET_GAP = 0.05
"""Silence that proves a paused stream has drained, s (over three stream periods)."""
CLOSE_TIMEOUT = 1.0
"""Longest wait for Passive mode to be confirmed at close, s."""


@dataclass(frozen=True)
class Create2Stats:
    """Link counters since the driver was created."""

    frames_ok: int
    """Stream frames with a good checksum (all applied)."""
    frames_corrupt: int
    """Well-formed frames rejected by their checksum (never applied)."""
    false_headers: int
    """Candidate headers rejected by length or packet id."""
    bytes_skipped: int
    """Bytes discarded while resynchronising."""
    reconnects: int
    """Successful reconnections after a lost link."""
    watchdog_stops: int
    """Times the watchdog stopped the wheels."""


def wheel_speeds(
    v: float,
    w: float,
    max_speed: float,
    max_turn_rate: float,
    wheelbase_mm: float = oi.WHEELBASE_MM,
) -> tuple[int, int]:
    """(left, right) Drive Direct speeds, mm/s, for body velocity (v m/s, w rad/s).

    v and w are first clipped to the configured limits, then both wheels are
    scaled down together if one would exceed the OI's 500 mm/s, which keeps
    the turn radius.
    """
    v = min(max(v, -max_speed), max_speed)
    w = min(max(w, -max_turn_rate), max_turn_rate)
    half = w * wheelbase_mm / 2.0
    vl, vr = v * 1000.0 - half, v * 1000.0 + half
    peak = max(abs(vl), abs(vr))
    if peak > oi.MAX_WHEEL_SPEED_MM_S:
        scale = oi.MAX_WHEEL_SPEED_MM_S / peak
        vl, vr = vl * scale, vr * scale
    return int(round(vl)), int(round(vr))


def drop_cause(s: oi.Create2Sensors) -> str:
    """Why the OI left Safe mode, as far as the streamed packets tell."""
    causes = []
    if s.wheel_drop:
        causes.append("wheel drop")
    if s.cliff:
        causes.append("cliff")
    if s.charging_state != 0:
        causes.append(f"charger ({oi.CHARGING_STATES.get(s.charging_state, s.charging_state)})")
    return ", ".join(causes) if causes else "unknown cause (button or low battery?)"


class Create2Base:
    """A Create 2 (or Roomba 600) behind the :class:`~robot.core.interfaces.Base` interface.

    ``start_pose`` is the pose of the odometry frame's first reading
    (default identity). ``port`` overrides ``base.create2.port`` (used by
    the emulator, which makes its own pseudo-terminal).
    """

    def __init__(
        self, config: Config, *, start_pose: SE2 | None = None, port: str | None = None
    ) -> None:
        c = config.base.create2
        if c.baud not in oi.BAUD_CODES:
            raise ConfigError(
                "config.yaml",
                "base.create2.baud",
                f"{c.baud} is not an Open Interface baud rate (a Create 2 talks 115200; "
                f"supported: {', '.join(str(b) for b in oi.BAUD_CODES)})",
            )
        if c.reconnect_min > c.reconnect_max:
            raise ConfigError(
                "config.yaml",
                "base.create2.reconnect_min",
                f"must not exceed reconnect_max ({c.reconnect_min} > {c.reconnect_max})",
            )
        target = port if port is not None else c.port
        if not target.strip():
            raise ConfigError("config.yaml", "base.create2.port", "empty device path or URL")
        self._c = c
        self._port = target
        self._watchdog = config.base.watchdog
        self._max_v = config.limits.max_speed
        self._max_w = math.radians(config.limits.max_turn_rate_deg)

        self._lock = threading.Lock()  # sensor state, odometry, link status
        self._write_lock = threading.Lock()  # one write() per command, in order
        self._cmd_cond = threading.Condition()  # commands and the watchdog
        self._stop = threading.Event()

        self._link: serial.SerialBase | None = None
        self._parser = oi.StreamParser(oi.DRIVER_STREAM_IDS)
        self._odom = EncoderOdometry(start_pose or SE2())
        self._vel = VelocityEstimator(c.velocity_window)
        self._sensors: oi.Create2Sensors | None = None
        self._frame_t = -math.inf
        self._v = 0.0
        self._w = 0.0
        self._connected = False
        self._fault = ""
        self._status = "not opened"
        self._dropped = False
        self._safe_attempt_t = -math.inf
        self._broken: str | None = None
        self._reconnects = 0
        self._watchdog_stops = 0
        self._backoff = c.reconnect_min

        self._cmd_t = -math.inf
        self._motion_t = -math.inf
        self._moving = False

        self._opened = False
        self._closed = False
        self._reader: threading.Thread | None = None
        self._dog: threading.Thread | None = None
        self.closed_mode: str | None = None
        """OI mode read back at close ('passive' when confirmed), None before."""

    # ------------------------------------------------------------------ interface

    @property
    def port(self) -> str:
        return self._port

    def open(self, t: float) -> None:
        """Connect (Start, Safe, stream) or raise DeviceError naming the port key."""
        if self._opened:
            return
        link = self._connect()
        with self._write_lock:
            self._link = link
        with self._lock:
            self._connected = True
            self._status = "connected"
        self._opened = True
        self._reader = threading.Thread(target=self._run_reader, name="create2-reader", daemon=True)
        self._dog = threading.Thread(
            target=self._run_watchdog, name="create2-watchdog", daemon=True
        )
        self._reader.start()
        self._dog.start()

    def command(self, cmd: VelocityCommand, t: float) -> None:
        """Drive at ``cmd`` (clipped to the limits) for up to ``base.watchdog`` s."""
        if not self._opened or self._closed:
            raise RuntimeError("Create2Base.command: the base is not open")
        if not (math.isfinite(cmd.v) and math.isfinite(cmd.w)):
            self.command(VelocityCommand.stop(), t)
            raise ValueError(f"Create2Base.command: v and w must be finite, got {cmd}")
        left, right = wheel_speeds(cmd.v, cmd.w, self._max_v, self._max_w)
        moving = (left, right) != (0, 0)
        with self._cmd_cond:
            now = time.monotonic()
            self._cmd_t = now
            if moving:
                self._motion_t = now
            with self._lock:
                allowed = self._connected and not self._dropped and self._sensors is not None
                allowed = allowed and self._sensors.mode in (oi.MODE_SAFE, oi.MODE_FULL)
            if not allowed:
                # In Passive the robot ignores drive commands and has already
                # stopped its motors; while disconnected nothing can be sent.
                self._moving = False
                return
            if self._write(oi.cmd_drive_direct(left_mm_s=left, right_mm_s=right)):
                self._moving = moving
            self._cmd_cond.notify_all()

    def read(self, t: float) -> BaseState:
        """Latest state; never raises after open (``connected=False`` when down)."""
        with self._lock:
            s = self._sensors
            travel = self._odom.travel
            stamp = self._frame_t if math.isfinite(self._frame_t) else t
            fresh = self._connected and time.monotonic() - self._frame_t <= self._c.link_timeout
            return BaseState(
                t=stamp,
                odom=self._odom.pose,
                v=self._v if fresh else 0.0,
                w=self._w if fresh else 0.0,
                bumpers=Bumpers(s.bump_left, s.bump_right) if s else Bumpers(),
                wheel_drop=s.wheel_drop if s else False,
                battery_mah=float(s.charge_mah) if s else 0.0,
                capacity_mah=float(s.capacity_mah) if s else 0.0,
                voltage_mv=float(s.voltage_mv) if s else 0.0,
                mode=s.mode_name if s else "off",
                connected=self._connected,
                wheel_left_m=travel.left_mm / 1000.0,
                wheel_right_m=travel.right_mm / 1000.0,
                fault=self._fault,
            )

    def health(self) -> DeviceHealth:
        with self._lock:
            s = self._sensors
            age = time.monotonic() - self._frame_t
            if not self._connected:
                return DeviceHealth(False, f"create2 {self._port}: {self._fault or self._status}")
            if age > self._c.link_timeout:
                return DeviceHealth(False, f"create2 {self._port}: no sensor frame for {age:.2f} s")
            if self._fault:
                return DeviceHealth(False, f"create2 {self._port}: {self._fault}")
            assert s is not None
            p = self._parser
            return DeviceHealth(
                True,
                f"create2 {self._port}: {s.mode_name}, {s.voltage_mv / 1000:.1f} V, "
                f"{s.charge_mah}/{s.capacity_mah} mAh, frames ok {p.frames_ok} "
                f"corrupt {p.frames_corrupt}",
            )

    def close(self) -> None:
        """Stop the wheels, pause the stream, go Passive, release the port."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        with self._cmd_cond:
            self._cmd_cond.notify_all()
        link = self._link
        if link is not None:
            with contextlib.suppress(AttributeError, serial.SerialException, OSError):
                link.cancel_read()
        for th in (self._reader, self._dog):
            if th is not None:
                th.join(timeout=2.0 + self._c.connect_timeout)
        with self._write_lock:
            link, self._link = self._link, None
        if link is not None:
            self.closed_mode = self._shutdown(link)
        with self._lock:
            self._connected = False
            self._status = "closed"

    # ------------------------------------------------------------------ extras

    def stats(self) -> Create2Stats:
        with self._lock:
            p = self._parser
            return Create2Stats(
                frames_ok=p.frames_ok,
                frames_corrupt=p.frames_corrupt,
                false_headers=p.false_headers,
                bytes_skipped=p.bytes_skipped,
                reconnects=self._reconnects,
                watchdog_stops=self._watchdog_stops,
            )

    def sensors(self) -> oi.Create2Sensors | None:
        """The latest decoded stream frame (None before the first)."""
        with self._lock:
            return self._sensors

    # ------------------------------------------------------------------ link set-up

    def _open_port(self) -> serial.SerialBase:
        try:
            return serial.serial_for_url(
                self._port,
                baudrate=self._c.baud,
                timeout=POLL_REPLY_TIMEOUT,
                write_timeout=WRITE_TIMEOUT,
                xonxoff=False,  # the stream header 19 is XOFF
                rtscts=False,
                dsrdtr=False,
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            raise DeviceError(
                f"base.create2.port: cannot open {self._port!r}: {exc} "
                "(is the robot's USB serial cable plugged in? "
                "`python -m serial.tools.list_ports` lists the ports)"
            ) from None

    def _connect(self) -> serial.SerialBase:
        """Open the port and bring the OI to Safe with a running stream."""
        link = self._open_port()
        try:
            self._handshake(link)
        except BaseException:
            with contextlib.suppress(serial.SerialException, OSError):
                link.close()
            raise
        return link

    def _handshake(self, link: serial.SerialBase) -> None:
        c = self._c
        no_answer = (
            f"base.create2: no answer from the robot on {self._port} at {c.baud} baud within "
            f"{c.connect_timeout} s: is it switched on, and does base.create2.baud match "
            "the robot (115200 unless changed with the Baud command)?"
        )
        try:
            link.write(oi.cmd_pause_stream())
            self._drain(link, time.monotonic() + c.connect_timeout, no_answer)
            link.write(oi.cmd_start())
            if self._poll_mode(link, (oi.MODE_PASSIVE,)) is None:
                raise DeviceError(no_answer)
            link.write(oi.cmd_safe())
            self._poll_mode(link, (oi.MODE_SAFE, oi.MODE_FULL))
            link.write(oi.cmd_drive_direct(left_mm_s=0, right_mm_s=0))
            link.write(oi.cmd_stream(oi.DRIVER_STREAM_IDS))
            link.timeout = READ_TIMEOUT
            deadline = time.monotonic() + c.connect_timeout
            with self._lock:
                self._parser.reset()
                self._odom.rebase()
                self._vel.reset()
            while time.monotonic() < deadline and not self._stop.is_set():
                data = link.read(max(1, link.in_waiting))
                if data and self._feed(data, time.monotonic()):
                    return
            raise DeviceError(
                f"base.create2: the robot on {self._port} answered but sent no valid sensor "
                f"stream within {c.connect_timeout} s (another program on the port?)"
            )
        except (serial.SerialException, OSError) as exc:
            raise DeviceError(f"base.create2.port: {self._port}: link failed: {exc}") from None

    def _drain(self, link: serial.SerialBase, deadline: float, problem: str) -> None:
        """Read until the line has been quiet for QUIET_GAP (a paused stream drained)."""
        link.timeout = QUIET_GAP
        while not self._stop.is_set():
            if not link.read(4096):
                return
            if time.monotonic() > deadline:
                raise DeviceError(problem + " (the line never went quiet: wrong baud rate?)")

    def _poll_mode(self, link: serial.SerialBase, want: tuple[int, ...]) -> int | None:
        """Query packet 35 until it reads one of ``want``; the last mode seen, or None."""
        link.timeout = POLL_REPLY_TIMEOUT
        deadline = time.monotonic() + self._c.connect_timeout
        seen: int | None = None
        while time.monotonic() < deadline and not self._stop.is_set():
            link.write(oi.cmd_sensors(35))
            reply = link.read(1)
            if reply and reply[0] in oi.OI_MODES:
                seen = reply[0]
                if seen in want:
                    return seen
        return seen

    def _shutdown(self, link: serial.SerialBase) -> str | None:
        """Stop, pause the stream, Start (= Passive) and read the mode back."""
        try:
            link.write(oi.cmd_drive_direct(left_mm_s=0, right_mm_s=0))
            link.write(oi.cmd_pause_stream())
            link.write(oi.cmd_start())
            deadline = time.monotonic() + CLOSE_TIMEOUT
            link.timeout = QUIET_GAP
            while link.read(4096) and time.monotonic() < deadline:
                pass
            link.timeout = POLL_REPLY_TIMEOUT
            while time.monotonic() < deadline:
                link.write(oi.cmd_sensors(35))
                reply = link.read(1)
                if reply and reply[0] == oi.MODE_PASSIVE:
                    return oi.OI_MODES[oi.MODE_PASSIVE]
            return None
        except (serial.SerialException, OSError):
            return None
        finally:
            with contextlib.suppress(serial.SerialException, OSError):
                link.close()

    # ------------------------------------------------------------------ threads

    def _write(self, data: bytes) -> bool:
        """Write one command in one write(); False (and the link flagged) on failure."""
        with self._write_lock:
            link = self._link
            if link is None:
                return False
            try:
                link.write(data)
                return True
            except (serial.SerialException, OSError) as exc:
                self._broken = f"write failed: {exc}"
                return False

    def _feed(self, data: bytes, now: float) -> bool:
        """Parse received bytes and apply every good frame; True if any."""
        with self._lock:
            frames = self._parser.feed(data)
        for frame in frames:
            self._apply(oi.sensors_from_values(frame.values), now)
        return bool(frames)

    def _apply(self, s: oi.Create2Sensors, now: float) -> None:
        send_safe = False
        with self._lock:
            self._odom.update(s.encoder_left, s.encoder_right)
            travel = self._odom.travel
            self._v, self._w = self._vel.update(now, travel.left_mm, travel.right_mm)
            self._sensors = s
            self._frame_t = now
            if s.mode in (oi.MODE_SAFE, oi.MODE_FULL):
                self._dropped = False
                self._fault = ""
            else:
                cause = drop_cause(s)
                self._fault = f"dropped to {s.mode_name}: {cause}"
                self._dropped = True
                cause_gone = not (s.wheel_drop or s.cliff or s.charging_state != 0)
                idle = now - self._motion_t > self._watchdog
                if (
                    cause_gone
                    and idle
                    and s.mode == oi.MODE_PASSIVE
                    and now - self._safe_attempt_t >= self._c.reconnect_min
                ):
                    self._safe_attempt_t = now
                    send_safe = True
        if self._dropped:
            with self._cmd_cond:
                self._moving = False
        if send_safe:
            self._write(oi.cmd_safe())

    def _link_lost(self, why: str) -> None:
        with self._write_lock:
            link, self._link = self._link, None
            self._broken = None
        if link is not None:
            with contextlib.suppress(serial.SerialException, OSError):
                link.close()
        with self._lock:
            self._connected = False
            self._fault = f"disconnected: {why}"
            self._status = "reconnecting"
            self._parser.reset()
            self._odom.rebase()
            self._vel.reset()
            self._v = self._w = 0.0
        with self._cmd_cond:
            self._moving = False
        self._backoff = self._c.reconnect_min

    def _run_reader(self) -> None:
        while not self._stop.is_set():
            link = self._link
            if link is None:
                self._try_reconnect()
                continue
            try:
                data = link.read(max(1, link.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                # TypeError/AttributeError: pyserial internals after a concurrent close.
                if self._stop.is_set():
                    break
                self._link_lost(f"read failed: {exc}")
                continue
            now = time.monotonic()
            if data:
                self._feed(data, now)
            if self._broken is not None:
                self._link_lost(self._broken)
            elif now - self._frame_t > self._c.link_timeout:
                self._link_lost(
                    f"no sensor frame for {now - self._frame_t:.2f} s "
                    "(robot switched off, or its OI went Off?)"
                )

    def _try_reconnect(self) -> None:
        delay = self._backoff
        with self._lock:
            self._status = f"reconnecting in {delay:.2f} s"
        if self._stop.wait(delay):
            return
        try:
            link = self._connect()
        except (DeviceError, serial.SerialException, OSError) as exc:
            self._backoff = min(2.0 * self._backoff, self._c.reconnect_max)
            with self._lock:
                self._fault = f"disconnected: {exc}"
            return
        if self._stop.is_set():
            self._shutdown(link)
            return
        with self._write_lock:
            self._link = link
        with self._lock:
            self._connected = True
            self._reconnects += 1
            self._status = "connected"
            if not self._dropped:
                self._fault = ""
        self._backoff = self._c.reconnect_min

    def _run_watchdog(self) -> None:
        with self._cmd_cond:
            while not self._stop.is_set():
                if not self._moving:
                    self._cmd_cond.wait()
                    continue
                remaining = self._cmd_t + self._watchdog - time.monotonic()
                if remaining > 0:
                    self._cmd_cond.wait(remaining)
                    continue
                self._write(oi.cmd_drive_direct(left_mm_s=0, right_mm_s=0))
                self._moving = False
                with self._lock:
                    self._watchdog_stops += 1
