"""An emulated iRobot Create 2 speaking the Open Interface on a pseudo-terminal.

:class:`Create2Emulator` opens a pty pair, puts the device side in raw mode
(so 0x11/0x13/0x03/0x0D pass untouched), keeps its own device-side fd open
and publishes the device under a stable symlink (:attr:`Create2Emulator.port`)
that it re-points when the "cable" is plugged back in. Its own thread
implements the OI as the driver sees it:

- modes Off/Passive/Safe/Full and their rules: Start, Safe, Full, Stop,
  Power/cleaning/dock (-> Passive), Reset; drive commands are ignored
  outside Safe/Full; in Safe a wheel drop, a cliff or the charger stops the
  motors and drops to Passive;
- Drive (with the straight and spin radius codes), Drive Direct (right wheel
  first), Drive PWM, Sensors, Query List, Stream, Pause/Resume;
- the 15 ms stream, the wheel kinematics, 16-bit encoders that count in the
  COMMANDED direction, bumps from the body it carries, battery drain and
  charging.

Motion goes through the :class:`EmulatedBody` protocol: ``step(v_left,
v_right, dt)`` returns a contact with ``bump_left``/``bump_right``.
:class:`FreeSpaceBody` is the default; the simulator's body, whose contact
has those fields, plugs in directly.

Test hooks inject garbage bytes between frames, corrupt frame checksums,
disconnect and reconnect the port, drop wheels, press bumpers, dock, turn
the wheels by hand, and read the TRUE wheel travel and the received
commands with their time stamps. ``time_scale`` speeds up the physics
clock (the stream keeps its 15 ms wall-clock period).
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import shutil
import struct
import tempfile
import termios
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.hardware import create2_protocol as oi
from robot.hardware.create2 import Create2Base

RESET_BANNER = b"bl-start\r\nSTR730\r\nbootloader id: #x47186549 82ECCFFF\r\n" + (
    b"bootloader info rev: #xF000\r\nbootloader rev: #x0001\r\n2007-05-14-1715-L   \r\n"
    b"Roomba by iRobot!\r\nstr730\r\n2015-01-27-1516-L   \r\nbattery-current-zero 252\r\n"
)
"""What the OI prints after Reset (firmware banner)."""

CHARGE_CURRENT_MA = 1500.0
"""Charging current on the dock, mA."""


class BodyContact(Protocol):
    """What a body step reports: the bumper switches."""

    @property
    def bump_left(self) -> bool: ...

    @property
    def bump_right(self) -> bool: ...


class EmulatedBody(Protocol):
    """The physical robot the emulator moves.

    ``step`` moves the body with the actual wheel speeds (m/s, left and
    right) for ``dt`` seconds of emulated time and returns the bumper state.
    The simulator's body (``robot.sim.body.SimBody``) satisfies it.
    """

    def step(self, v_left: float, v_right: float, dt: float) -> BodyContact: ...


@dataclass(frozen=True)
class FreeContact:
    """No contact."""

    bump_left: bool = False
    bump_right: bool = False


class FreeSpaceBody:
    """A differential-drive body in empty space (never bumps)."""

    def __init__(self, pose: SE2 | None = None, wheelbase: float = oi.WHEELBASE_MM / 1000.0):
        self.pose = pose or SE2()
        """True pose, metres/radians."""
        self._b = wheelbase

    def step(self, v_left: float, v_right: float, dt: float) -> FreeContact:
        v = 0.5 * (v_left + v_right)
        w = (v_right - v_left) / self._b
        th = self.pose.theta
        if abs(w) < 1e-12:
            dx, dy = v * dt * math.cos(th), v * dt * math.sin(th)
        else:
            dx = v / w * (math.sin(th + w * dt) - math.sin(th))
            dy = -v / w * (math.cos(th + w * dt) - math.cos(th))
        self.pose = SE2(self.pose.x + dx, self.pose.y + dy, th + w * dt)
        return FreeContact()


@dataclass(frozen=True)
class ReceivedCommand:
    """One OI command as the emulated robot received it."""

    t: float
    """time.monotonic() when its last byte was read, s."""
    opcode: int
    data: bytes
    mode: int
    """OI mode when it arrived (before it took effect)."""


@dataclass(frozen=True)
class DriveEvent:
    """A change of the wheel speeds the emulated motors execute."""

    t: float
    """time.monotonic() of the change, s."""
    left_mm_s: int
    right_mm_s: int
    cause: str
    """'command', 'mode' (left Safe/Full), 'safety' (drop to Passive)."""


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


class Create2Emulator:
    """An emulated Create 2 on a pseudo-terminal (see the module docstring)."""

    def __init__(
        self,
        body: EmulatedBody | None = None,
        *,
        baud: int = oi.DEFAULT_BAUD,
        time_scale: float = 1.0,
        capacity_mah: float = 2696.0,
        charge_mah: float | None = None,
        idle_ma: float = 400.0,
        drive_ma: float = 600.0,
        encoders: tuple[int, int] = (0, 0),
        max_step: float = 0.01,
        link_path: str | Path | None = None,
        seed: int = 0,
    ) -> None:
        if baud not in oi.BAUD_CODES:
            raise ValueError(f"Create2Emulator: unsupported baud {baud}")
        if not (time_scale > 0 and max_step > 0 and capacity_mah > 0):
            raise ValueError("Create2Emulator: time_scale, max_step, capacity_mah must be > 0")
        self.body: EmulatedBody = body if body is not None else FreeSpaceBody()
        self._baud = baud
        self._speed_code = getattr(termios, f"B{baud}")
        self._scale = time_scale
        self._max_step = max_step
        self._capacity = float(capacity_mah)
        self._charge = float(capacity_mah if charge_mah is None else charge_mah)
        self._idle_ma = idle_ma
        self._drive_ma = drive_ma
        self._rng = np.random.default_rng(seed)
        self._link_path = Path(link_path) if link_path is not None else None
        self._tmpdir: Path | None = None

        self._lock = threading.RLock()
        self._stop_evt = threading.Event()
        self._thread: threading.Thread | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._cmds = oi.CommandParser()

        self._mode = oi.MODE_OFF
        self._wheels = (0, 0)  # executed (left, right) mm/s
        self._requested = (0, 0, 0)  # velocity, radius, last Drive
        self._enc_acc = [float(encoders[0]), float(encoders[1])]
        self._true = [0.0, 0.0]
        self._dist_acc = 0.0
        self._angle_acc = 0.0
        self._current_ma = 0.0
        self._bumps = (False, False)
        self._forced_bumps = (False, False)
        self._drop = (False, False)
        self._cliff = False
        self._docked = False

        self._stream_ids: tuple[int, ...] = ()
        self._streaming = False
        self._hold = False
        self._garbage: deque[bytes] = deque()
        self._corrupt_pending = 0
        self._baud_ok = True

        self._received: deque[ReceivedCommand] = deque(maxlen=100_000)
        self._drive_events: deque[DriveEvent] = deque(maxlen=100_000)
        self.frames_sent = 0
        """Good stream frames written."""
        self.frames_corrupted = 0
        """Frames written with a deliberately bad checksum."""
        self.garbage_sent = 0
        """Injected garbage bytes written."""
        self.bytes_dropped = 0
        """Output lost because nobody read the port (buffer full) or it was unplugged."""

    @classmethod
    def from_config(
        cls, config: Config, body: EmulatedBody | None = None, **kwargs: object
    ) -> Create2Emulator:
        """An emulator with the simulator's battery figures (``sim.battery_*``)."""
        s = config.sim
        return cls(
            body,
            capacity_mah=s.battery_capacity_mah,
            idle_ma=s.battery_drain_ma,
            drive_ma=s.battery_drive_ma,
            **kwargs,  # type: ignore[arg-type]
        )

    # ------------------------------------------------------------------ lifecycle

    @property
    def port(self) -> str:
        """Stable path of the emulated serial device (a symlink to the current pty)."""
        if self._link_path is None:
            raise RuntimeError("Create2Emulator.port: start() the emulator first")
        return str(self._link_path)

    def start(self) -> Create2Emulator:
        if self._thread is not None:
            return self
        if self._link_path is None:
            self._tmpdir = Path(tempfile.mkdtemp(prefix="create2-emu-"))
            self._link_path = self._tmpdir / "tty"
        self._plug()
        self._thread = threading.Thread(target=self._run, name="create2-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop_evt.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._lock:
            self._unplug()
        if self._tmpdir is not None:
            shutil.rmtree(self._tmpdir, ignore_errors=True)
            self._tmpdir = None

    def __enter__(self) -> Create2Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _plug(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        attrs = termios.tcgetattr(slave)
        attrs[4] = attrs[5] = self._speed_code
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        os.set_blocking(master, False)
        assert self._link_path is not None
        tmp = self._link_path.with_name(self._link_path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self._link_path)
        self._master, self._slave = master, slave
        self._cmds.reset()

    def _unplug(self) -> None:
        for fd in (self._master, self._slave):
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = None
        if self._link_path is not None:
            with contextlib.suppress(FileNotFoundError):
                self._link_path.unlink()

    # ------------------------------------------------------------------ hooks

    def disconnect(self) -> None:
        """Unplug the cable: close the pty (the client sees EIO) and remove the port.

        Like a real Create 2, the robot keeps executing its last drive command.
        """
        with self._lock:
            self._unplug()

    def reconnect(self) -> None:
        """Plug the cable back in: a fresh pty behind the same :attr:`port` path."""
        with self._lock:
            if self._master is None:
                self._plug()

    @property
    def plugged(self) -> bool:
        with self._lock:
            return self._master is not None

    def inject_garbage(self, data: bytes) -> None:
        """Write ``data`` right after the next stream frame (between frames)."""
        with self._lock:
            self._garbage.append(bytes(data))

    def corrupt_frames(self, count: int = 1) -> None:
        """Send the next ``count`` frames with a changed encoder byte and the old checksum."""
        with self._lock:
            self._corrupt_pending += int(count)

    def hold_stream(self, hold: bool) -> None:
        """Stop (or resume) sending frames without the driver knowing."""
        with self._lock:
            self._hold = hold

    def set_wheel_drop(self, left: bool, right: bool) -> None:
        with self._lock:
            self._drop = (left, right)

    def set_cliff(self, cliff: bool) -> None:
        with self._lock:
            self._cliff = cliff

    def set_docked(self, docked: bool) -> None:
        """On the charger: charging, and Safe mode drops to Passive."""
        with self._lock:
            self._docked = docked

    def press_bumpers(self, left: bool, right: bool) -> None:
        """Hold the bumper switches (in addition to the body's contacts)."""
        with self._lock:
            self._forced_bumps = (left, right)

    def push_wheels(self, left_mm: float, right_mm: float) -> None:
        """Turn the wheels by hand: the true travel follows the push, but the
        encoders count in the commanded direction (up when the command is zero)."""
        with self._lock:
            for i, d in enumerate((left_mm, right_mm)):
                self._true[i] += d
                direction = _sign(self._wheels[i]) or 1.0
                self._enc_acc[i] += direction * abs(d) / oi.MM_PER_COUNT

    # ------------------------------------------------------------------ observation

    @property
    def mode(self) -> int:
        with self._lock:
            return self._mode

    @property
    def mode_name(self) -> str:
        return oi.OI_MODES[self.mode]

    def true_travel_mm(self) -> tuple[float, float]:
        """TRUE cumulative (left, right) wheel travel, mm, signed."""
        with self._lock:
            return (self._true[0], self._true[1])

    def encoders(self) -> tuple[int, int]:
        """The encoder values the robot reports now (wrapped 16-bit)."""
        with self._lock:
            return self._encoder_values()

    def wheel_speeds(self) -> tuple[int, int]:
        """(left, right) wheel speeds the motors execute, mm/s."""
        with self._lock:
            return self._wheels

    @property
    def battery_mah(self) -> float:
        with self._lock:
            return self._charge

    def received(self) -> list[ReceivedCommand]:
        """Commands received so far, with their arrival times."""
        with self._lock:
            return list(self._received)

    def drive_events(self) -> list[DriveEvent]:
        """Every change of the executed wheel speeds, with its time and cause."""
        with self._lock:
            return list(self._drive_events)

    # ------------------------------------------------------------------ the robot

    def _run(self) -> None:
        next_frame = time.monotonic() + oi.STREAM_PERIOD
        last = time.monotonic()
        while not self._stop_evt.is_set():
            timeout = max(0.0, next_frame - time.monotonic())
            with self._lock:
                fd = self._master
            data = b""
            if fd is None:
                self._stop_evt.wait(timeout)
            else:
                try:
                    ready, _, _ = select.select([fd], [], [], timeout)
                    if ready:
                        data = os.read(fd, 4096)
                except (OSError, ValueError):
                    data = b""
            now = time.monotonic()
            with self._lock:
                self._physics((now - last) * self._scale, now)
                last = now
                if data:
                    self._receive(data, now)
                if now >= next_frame:
                    if self._streaming and not self._hold and self._mode != oi.MODE_OFF:
                        self._send_frame()
                    next_frame += oi.STREAM_PERIOD
                    if next_frame < now:
                        next_frame = now + oi.STREAM_PERIOD

    def _write(self, data: bytes) -> None:
        fd = self._master
        if fd is None:
            self.bytes_dropped += len(data)
            return
        try:
            n = os.write(fd, data)
        except (BlockingIOError, OSError):
            n = 0
        self.bytes_dropped += len(data) - n

    def _receive(self, data: bytes, now: float) -> None:
        slave = self._slave
        if slave is not None:
            try:
                speed = termios.tcgetattr(slave)[5]
            except termios.error:
                speed = self._speed_code
            self._baud_ok = speed == self._speed_code
        if not self._baud_ok:
            # At the wrong baud rate the robot's UART receives framing errors.
            return
        for op, payload in self._cmds.feed(data):
            self._received.append(ReceivedCommand(now, op, payload, self._mode))
            self._execute(op, payload, now)

    def _set_wheels(self, left: int, right: int, now: float, cause: str) -> None:
        if (left, right) != self._wheels:
            self._wheels = (left, right)
            self._drive_events.append(DriveEvent(now, left, right, cause))

    def _set_mode(self, mode: int, now: float, cause: str = "mode") -> None:
        self._mode = mode
        if mode not in (oi.MODE_SAFE, oi.MODE_FULL):
            self._set_wheels(0, 0, now, cause)

    def _safety_condition(self) -> bool:
        return self._drop[0] or self._drop[1] or self._cliff or self._docked

    def _execute(self, op: int, data: bytes, now: float) -> None:
        mode = self._mode
        if op == oi.START:
            self._set_mode(oi.MODE_PASSIVE, now)
            return
        if op == oi.RESET:
            self._set_mode(oi.MODE_OFF, now)
            self._streaming = False
            self._write(RESET_BANNER)
            return
        if mode == oi.MODE_OFF or op == oi.BAUD:
            return  # Off: the OI listens for Start only; baud changes are moot on a pty
        if op in (oi.SAFE, oi.CONTROL):
            self._set_mode(oi.MODE_SAFE, now)
            if self._safety_condition():
                self._set_mode(oi.MODE_PASSIVE, now, "safety")
        elif op == oi.FULL:
            self._set_mode(oi.MODE_FULL, now)
        elif op in (oi.POWER, oi.SPOT, oi.CLEAN, oi.MAX_CLEAN, oi.SEEK_DOCK):
            self._set_mode(oi.MODE_PASSIVE, now)
        elif op == oi.STOP:
            self._set_mode(oi.MODE_OFF, now)
            self._streaming = False
        elif op in (oi.DRIVE, oi.DRIVE_DIRECT, oi.DRIVE_PWM):
            if mode in (oi.MODE_SAFE, oi.MODE_FULL):
                left, right = self._drive_wheels(op, data)
                self._set_wheels(left, right, now, "command")
        elif op == oi.SENSORS:
            pid = data[0]
            if oi.is_known_packet(pid):
                self._write(oi.encode_packet(pid, self._values()))
        elif op == oi.QUERY_LIST:
            ids = [pid for pid in data[1:] if oi.is_known_packet(pid)]
            values = self._values()
            self._write(b"".join(oi.encode_packet(pid, values) for pid in ids))
        elif op == oi.STREAM:
            self._stream_ids = tuple(pid for pid in data[1:] if oi.is_known_packet(pid))
            self._streaming = bool(self._stream_ids)
        elif op == oi.PAUSE_RESUME_STREAM:
            self._streaming = bool(data[0]) and bool(self._stream_ids)
        # Song, Play and unknown opcodes: accepted and ignored.

    def _drive_wheels(self, op: int, data: bytes) -> tuple[int, int]:
        a, b = struct.unpack(">hh", data)
        lim = oi.MAX_WHEEL_SPEED_MM_S
        if op == oi.DRIVE_DIRECT:
            right, left = a, b
            self._requested = (0, 0, 0)
            return int(np.clip(left, -lim, lim)), int(np.clip(right, -lim, lim))
        if op == oi.DRIVE_PWM:
            right, left = (int(round(np.clip(x, -255, 255) / 255 * lim)) for x in (a, b))
            return left, right
        v, radius = int(np.clip(a, -lim, lim)), b
        self._requested = (v, radius, 1)
        if radius in (oi.RADIUS_STRAIGHT, oi.RADIUS_STRAIGHT_ALT):
            return v, v
        if radius == oi.RADIUS_SPIN_CW:
            return v, -v
        if radius == oi.RADIUS_SPIN_CCW:
            return -v, v
        r = float(np.clip(radius, -oi.MAX_RADIUS_MM, oi.MAX_RADIUS_MM))
        half = oi.WHEELBASE_MM / 2.0
        # v is the speed of the centre; the outer wheel is capped at 500 mm/s.
        left, right = v * (r - half) / r, v * (r + half) / r
        peak = max(abs(left), abs(right))
        if peak > lim:
            left, right = left * lim / peak, right * lim / peak
        return int(round(left)), int(round(right))

    def _physics(self, dt: float, now: float) -> None:
        if dt <= 0:
            return
        if self._mode == oi.MODE_SAFE and self._safety_condition():
            self._set_mode(oi.MODE_PASSIVE, now, "safety")
        vl, vr = self._wheels
        remaining = dt
        contact_l = contact_r = False
        while remaining > 1e-12:
            h = min(self._max_step, remaining)
            c = self.body.step(vl / 1000.0, vr / 1000.0, h)
            contact_l |= bool(c.bump_left)
            contact_r |= bool(c.bump_right)
            remaining -= h
        self._bumps = (contact_l, contact_r)
        # The wheels turn at the executed speed whether or not the body moves
        # (they slip against a wall); the encoders count that rotation.
        for i, v in enumerate((vl, vr)):
            d = v * dt
            self._true[i] += d
            self._enc_acc[i] += d / oi.MM_PER_COUNT
        dl, dr = vl * dt, vr * dt
        self._dist_acc += 0.5 * (dl + dr)
        self._angle_acc += math.degrees((dr - dl) / oi.WHEELBASE_MM)
        speed_frac = (abs(vl) + abs(vr)) / (2.0 * oi.MAX_WHEEL_SPEED_MM_S)
        if self._docked:
            self._current_ma = CHARGE_CURRENT_MA if self._charge < self._capacity else 0.0
        else:
            self._current_ma = -(self._idle_ma + self._drive_ma * speed_frac)
        self._charge = min(max(self._charge + self._current_ma * dt / 3600.0, 0.0), self._capacity)

    def _encoder_values(self) -> tuple[int, int]:
        return (
            oi.wrap_s16(math.floor(self._enc_acc[0])),
            oi.wrap_s16(math.floor(self._enc_acc[1])),
        )

    def _values(self) -> dict[int, int]:
        bl = self._bumps[0] or self._forced_bumps[0]
        br = self._bumps[1] or self._forced_bumps[1]
        enc_l, enc_r = self._encoder_values()
        frac = self._charge / self._capacity
        full = self._charge >= self._capacity
        charging = (3 if full else 2) if self._docked else 0  # trickle when full
        cliff = 1 if self._cliff else 0
        v_req, r_req, _ = self._requested
        values = {
            7: oi.bumps_byte(
                bump_left=bl, bump_right=br, drop_left=self._drop[0], drop_right=self._drop[1]
            ),
            9: cliff,
            10: cliff,
            11: cliff,
            12: cliff,
            19: int(round(self._dist_acc)),
            20: int(round(self._angle_acc)),
            21: charging,
            22: int(round(13000 + 3800 * frac)),
            23: int(round(self._current_ma)),
            24: 25,
            25: int(round(self._charge)),
            26: int(round(self._capacity)),
            34: 2 if self._docked else 0,
            35: self._mode,
            38: len(self._stream_ids),
            39: v_req,
            40: r_req,
            41: self._wheels[1],
            42: self._wheels[0],
            43: enc_l,
            44: enc_r,
        }
        return values

    def _send_frame(self) -> None:
        values = self._values()
        if 19 in self._stream_ids or 20 in self._stream_ids:
            self._dist_acc = self._angle_acc = 0.0
        frame = bytearray(oi.encode_stream_frame(self._stream_ids, values))
        if not self._baud_ok:
            # The robot talks at its own baud: the client reads noise.
            self._write(self._rng.integers(0, 256, len(frame), dtype=np.uint8).tobytes())
            return
        if self._corrupt_pending > 0:
            self._corrupt_pending -= 1
            frame[self._corrupt_index()] ^= 0x55
            self.frames_corrupted += 1
        else:
            self.frames_sent += 1
        self._write(bytes(frame))
        while self._garbage:
            junk = self._garbage.popleft()
            self.garbage_sent += len(junk)
            self._write(junk)

    def _corrupt_index(self) -> int:
        """Position of a data byte to spoil: the left encoder's high byte if streamed."""
        pos = 2
        for pid in self._stream_ids:
            if pid == 43:
                return pos + 1
            pos += 1 + oi.packet_size(pid)
        return 3


class EmulatedCreate2Base(Create2Base):
    """The Create 2 driver talking to its own :class:`Create2Emulator` over a pty.

    ``base.kind: create2-emulator``: the whole serial path is exercised
    without a robot. ``body`` is what the emulator moves: pass the
    simulator's ``robot.sim.body.SimBody`` (its ``step`` already has the
    :class:`EmulatedBody` signature and its contact the bumper fields) so the
    simulated cameras follow the robot. The odometry starts at
    ``start_pose``, by default the body's ``pose`` when it has one (odometry
    frame == world frame at the start, as with the simulator's base).
    ``open`` starts the emulator; ``close`` stops it after the driver has
    left it in Passive.
    """

    def __init__(
        self,
        config: Config,
        *,
        body: EmulatedBody | None = None,
        start_pose: SE2 | None = None,
        time_scale: float = 1.0,
        encoders: tuple[int, int] = (0, 0),
    ) -> None:
        self.emulator = Create2Emulator.from_config(
            config, body, time_scale=time_scale, encoders=encoders
        )
        if start_pose is None:
            pose = getattr(body, "pose", None)
            start_pose = pose if isinstance(pose, SE2) else None
        super().__init__(config, start_pose=start_pose, port="<emulator not started>")

    def open(self, t: float) -> None:
        self.emulator.start()
        self._port = self.emulator.port
        try:
            super().open(t)
        except BaseException:
            self.emulator.stop()
            raise

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.emulator.stop()
