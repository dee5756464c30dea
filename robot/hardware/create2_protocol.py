"""The iRobot Create 2 Open Interface (OI): opcodes, sensor packets, framing.

Pure byte-level code shared by the driver (``create2.py``) and the emulator
(``create2_emulator.py``); no I/O. Facts come from iRobot's "Create 2 Open
Interface Specification based on the Roomba 600" (August 2016), summarised
in ``../shared/docs/create2-open-interface.md``; page numbers below are the
specification's.

- Commands are one opcode byte followed by data bytes; 16-bit values are
  big-endian (p.8-14).
- Sensor packets have fixed sizes and signedness (p.23-31); group packets
  (0-6, 100-107) are their members concatenated.
- The stream (opcode 148) sends a frame every 15 ms:
  ``[19][n][id1][data1...][id2][data2...]...[checksum]`` where the sum of all
  bytes of the frame is 0 modulo 256 (p.22). :class:`StreamParser` decodes
  such frames from an arbitrary byte stream, resynchronising after garbage.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Final

# --------------------------------------------------------------------------- opcodes

RESET: Final = 7
START: Final = 128
BAUD: Final = 129
CONTROL: Final = 130
SAFE: Final = 131
FULL: Final = 132
POWER: Final = 133
SPOT: Final = 134
CLEAN: Final = 135
MAX_CLEAN: Final = 136
DRIVE: Final = 137
SONG: Final = 140
PLAY: Final = 141
SENSORS: Final = 142
SEEK_DOCK: Final = 143
DRIVE_DIRECT: Final = 145
DRIVE_PWM: Final = 146
STREAM: Final = 148
QUERY_LIST: Final = 149
PAUSE_RESUME_STREAM: Final = 150
STOP: Final = 173

FIXED_DATA_BYTES: Final[Mapping[int, int]] = {
    RESET: 0,
    START: 0,
    BAUD: 1,
    CONTROL: 0,
    SAFE: 0,
    FULL: 0,
    POWER: 0,
    SPOT: 0,
    CLEAN: 0,
    MAX_CLEAN: 0,
    DRIVE: 4,
    PLAY: 1,
    SENSORS: 1,
    SEEK_DOCK: 0,
    DRIVE_DIRECT: 4,
    DRIVE_PWM: 4,
    PAUSE_RESUME_STREAM: 1,
    STOP: 0,
}
"""Data bytes after each fixed-length opcode (Song, Stream and Query List vary)."""

VARIABLE_OPCODES: Final = frozenset({SONG, STREAM, QUERY_LIST})
"""Opcodes whose data length is given by their first data byte(s)."""

BAUD_CODES: Final[Mapping[int, int]] = {
    300: 0,
    600: 1,
    1200: 2,
    2400: 3,
    4800: 4,
    9600: 5,
    14400: 6,
    19200: 7,
    28800: 8,
    38400: 9,
    57600: 10,
    115200: 11,
}
"""Baud rate -> code of the Baud command (p.9). A Create 2 starts at 115200."""

DEFAULT_BAUD: Final = 115200

# --------------------------------------------------------------------------- limits and geometry

MAX_WHEEL_SPEED_MM_S: Final = 500
"""Largest wheel speed of Drive / Drive Direct, mm/s (p.13-14)."""
MAX_RADIUS_MM: Final = 2000
"""Largest turn radius of Drive, mm (p.13)."""
RADIUS_STRAIGHT: Final = -32768
"""Drive radius code 0x8000 (as a signed 16-bit value): drive straight."""
RADIUS_STRAIGHT_ALT: Final = 32767
"""Drive radius code 0x7FFF: also straight."""
RADIUS_SPIN_CW: Final = -1
"""Drive radius code 0xFFFF: turn in place clockwise."""
RADIUS_SPIN_CCW: Final = 1
"""Drive radius code 0x0001: turn in place counter-clockwise."""

MM_PER_COUNT: Final = 3.141592653589793 * 72.0 / 508.8
"""Wheel travel per encoder count, mm (pi * 72 mm wheel / 508.8 counts, p.31)."""
WHEELBASE_MM: Final = 235.0
"""Distance between the drive wheels, mm."""

STREAM_PERIOD: Final = 0.015
"""The OI sends one stream frame every 15 ms, s (p.22)."""
STREAM_MAX_FRAME_BYTES: Final = 172
"""At 115200 baud at most 172 bytes fit in one 15 ms period (p.22)."""
STREAM_HEADER: Final = 19

# --------------------------------------------------------------------------- modes

OI_MODES: Final[Mapping[int, str]] = {0: "off", 1: "passive", 2: "safe", 3: "full"}
"""Packet 35 value -> mode name (p.31)."""
MODE_OFF: Final = 0
MODE_PASSIVE: Final = 1
MODE_SAFE: Final = 2
MODE_FULL: Final = 3

CHARGING_STATES: Final[Mapping[int, str]] = {
    0: "not charging",
    1: "reconditioning charging",
    2: "full charging",
    3: "trickle charging",
    4: "waiting",
    5: "charging fault",
}
"""Packet 21 value -> charging state (p.26)."""

# --------------------------------------------------------------------------- sensor packets


@dataclass(frozen=True)
class PacketSpec:
    """One sensor packet: its size and how to decode it."""

    id: int
    name: str
    size: int
    """Data bytes: 1 or 2 (groups are described by :data:`GROUPS`)."""
    signed: bool


def _p(pid: int, name: str, size: int, signed: bool = False) -> PacketSpec:
    return PacketSpec(pid, name, size, signed)


PACKETS: Final[Mapping[int, PacketSpec]] = {
    p.id: p
    for p in (
        _p(7, "bumps_wheel_drops", 1),
        _p(8, "wall", 1),
        _p(9, "cliff_left", 1),
        _p(10, "cliff_front_left", 1),
        _p(11, "cliff_front_right", 1),
        _p(12, "cliff_right", 1),
        _p(13, "virtual_wall", 1),
        _p(14, "wheel_overcurrents", 1),
        _p(15, "dirt_detect", 1),
        _p(16, "unused_16", 1),
        _p(17, "ir_omni", 1),
        _p(18, "buttons", 1),
        _p(19, "distance", 2, True),
        _p(20, "angle", 2, True),
        _p(21, "charging_state", 1),
        _p(22, "voltage", 2),
        _p(23, "current", 2, True),
        _p(24, "temperature", 1, True),
        _p(25, "battery_charge", 2),
        _p(26, "battery_capacity", 2),
        _p(27, "wall_signal", 2),
        _p(28, "cliff_left_signal", 2),
        _p(29, "cliff_front_left_signal", 2),
        _p(30, "cliff_front_right_signal", 2),
        _p(31, "cliff_right_signal", 2),
        _p(32, "unused_32", 1),
        _p(33, "unused_33", 2),
        _p(34, "charging_sources", 1),
        _p(35, "oi_mode", 1),
        _p(36, "song_number", 1),
        _p(37, "song_playing", 1),
        _p(38, "stream_packets", 1),
        _p(39, "requested_velocity", 2, True),
        _p(40, "requested_radius", 2, True),
        _p(41, "requested_right_velocity", 2, True),
        _p(42, "requested_left_velocity", 2, True),
        _p(43, "left_encoder_counts", 2, True),
        _p(44, "right_encoder_counts", 2, True),
        _p(45, "light_bumper", 1),
        _p(46, "light_bump_left", 2),
        _p(47, "light_bump_front_left", 2),
        _p(48, "light_bump_center_left", 2),
        _p(49, "light_bump_center_right", 2),
        _p(50, "light_bump_front_right", 2),
        _p(51, "light_bump_right", 2),
        _p(52, "ir_left", 1),
        _p(53, "ir_right", 1),
        _p(54, "left_motor_current", 2, True),
        _p(55, "right_motor_current", 2, True),
        _p(56, "main_brush_current", 2, True),
        _p(57, "side_brush_current", 2, True),
        _p(58, "stasis", 1),
    )
}
"""Single sensor packets 7-58 (p.23-31)."""

GROUPS: Final[Mapping[int, tuple[int, ...]]] = {
    0: tuple(range(7, 27)),
    1: tuple(range(7, 17)),
    2: tuple(range(17, 21)),
    3: tuple(range(21, 27)),
    4: tuple(range(27, 35)),
    5: tuple(range(35, 43)),
    6: tuple(range(7, 43)),
    100: tuple(range(7, 59)),
    101: tuple(range(43, 59)),
    106: tuple(range(46, 52)),
    107: tuple(range(54, 59)),
}
"""Group packet id -> member packet ids, sent concatenated in this order (p.23)."""

BUMP_RIGHT: Final = 0x01
BUMP_LEFT: Final = 0x02
WHEEL_DROP_RIGHT: Final = 0x04
WHEEL_DROP_LEFT: Final = 0x08

DRIVER_STREAM_IDS: Final[tuple[int, ...]] = (7, 9, 10, 11, 12, 21, 22, 23, 25, 26, 35, 43, 44)
"""Packets the base driver streams: bumps and wheel drops, the four cliff
sensors (to name the cause of a drop to Passive), charging state, voltage,
current, charge, capacity, OI mode and both encoders."""


def packet_size(pid: int) -> int:
    """Data bytes of packet or group ``pid``; KeyError for an unknown id."""
    if pid in PACKETS:
        return PACKETS[pid].size
    return sum(PACKETS[m].size for m in GROUPS[pid])


def is_known_packet(pid: int) -> bool:
    return pid in PACKETS or pid in GROUPS


def members(pid: int) -> tuple[int, ...]:
    """Single packets carried by ``pid`` (itself, or a group's members)."""
    return GROUPS.get(pid, (pid,))


def stream_frame_size(ids: Sequence[int]) -> int:
    """Bytes of one stream frame carrying ``ids``: header, n, ids, data, checksum."""
    return 3 + sum(1 + packet_size(pid) for pid in ids)


def encode_packet(pid: int, values: Mapping[int, int]) -> bytes:
    """Data bytes of packet or group ``pid`` from single-packet values.

    Values are clipped to the packet's range, as the robot's counters are
    (encoders wrap instead: pass them already wrapped or use :func:`wrap_s16`).
    """
    out = bytearray()
    for m in members(pid):
        spec = PACKETS[m]
        v = int(values.get(m, 0))
        if spec.size == 1:
            out += struct.pack(">b" if spec.signed else ">B", _clip_int(v, 1, spec.signed))
        else:
            out += struct.pack(">h" if spec.signed else ">H", _clip_int(v, 2, spec.signed))
    return bytes(out)


def decode_packet(pid: int, data: bytes | bytearray | memoryview) -> dict[int, int]:
    """Single-packet values from the data bytes of packet or group ``pid``."""
    size = packet_size(pid)
    if len(data) != size:
        raise ValueError(f"packet {pid}: expected {size} data bytes, got {len(data)}")
    out: dict[int, int] = {}
    pos = 0
    for m in members(pid):
        spec = PACKETS[m]
        chunk = bytes(data[pos : pos + spec.size])
        if spec.size == 1:
            out[m] = struct.unpack(">b" if spec.signed else ">B", chunk)[0]
        else:
            out[m] = struct.unpack(">h" if spec.signed else ">H", chunk)[0]
        pos += spec.size
    return out


def _clip_int(v: int, size: int, signed: bool) -> int:
    bits = 8 * size
    lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, (1 << bits) - 1)
    return min(max(v, lo), hi)


def wrap_s16(value: int) -> int:
    """A cumulative counter as the robot reports it: wrapped to -32768..32767."""
    return ((int(value) + 0x8000) & 0xFFFF) - 0x8000


def encoder_delta(old: int, new: int) -> int:
    """Signed change of a 16-bit counter, wrap-safe in both directions, counts."""
    return ((new - old + 0x8000) & 0xFFFF) - 0x8000


def checksum(data: bytes | bytearray) -> int:
    """The byte that makes the sum of ``data`` plus itself 0 modulo 256."""
    return (-sum(data)) & 0xFF


def encode_stream_frame(ids: Sequence[int], values: Mapping[int, int]) -> bytes:
    """One stream frame (p.22) carrying ``ids`` with single-packet ``values``."""
    body = bytearray()
    for pid in ids:
        body.append(pid)
        body += encode_packet(pid, values)
    frame = bytearray([STREAM_HEADER, len(body)]) + body
    frame.append(checksum(frame))
    return bytes(frame)


# --------------------------------------------------------------------------- commands


def _s16(name: str, value: int, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be in [{lo}, {hi}], got {value}")
    return value


def cmd_start() -> bytes:
    return bytes([START])


def cmd_safe() -> bytes:
    return bytes([SAFE])


def cmd_full() -> bytes:
    return bytes([FULL])


def cmd_stop() -> bytes:
    """OI Stop (173): the OI goes Off and stops answering until Start."""
    return bytes([STOP])


def cmd_baud(baud: int) -> bytes:
    if baud not in BAUD_CODES:
        raise ValueError(f"unsupported OI baud rate {baud} (supported: {sorted(BAUD_CODES)})")
    return bytes([BAUD, BAUD_CODES[baud]])


def cmd_drive(velocity_mm_s: int, radius_mm: int) -> bytes:
    """Drive (137): velocity and radius, big-endian signed 16-bit each.

    ``radius_mm`` is a radius in [-2000, 2000] or one of the special codes
    :data:`RADIUS_STRAIGHT` (0x8000), :data:`RADIUS_STRAIGHT_ALT` (0x7FFF),
    :data:`RADIUS_SPIN_CW` (0xFFFF) and :data:`RADIUS_SPIN_CCW` (0x0001).
    """
    v = _s16("velocity_mm_s", velocity_mm_s, -MAX_WHEEL_SPEED_MM_S, MAX_WHEEL_SPEED_MM_S)
    if radius_mm not in (RADIUS_STRAIGHT, RADIUS_STRAIGHT_ALT):
        _s16("radius_mm", radius_mm, -MAX_RADIUS_MM, MAX_RADIUS_MM)
    return struct.pack(">Bhh", DRIVE, v, radius_mm)


def cmd_drive_straight(velocity_mm_s: int) -> bytes:
    """Drive straight with the 0x8000 radius code (not a 2000 mm arc)."""
    return cmd_drive(velocity_mm_s, RADIUS_STRAIGHT)


def cmd_drive_direct(*, left_mm_s: int, right_mm_s: int) -> bytes:
    """Drive Direct (145): wheel speeds, RIGHT wheel first, ``>hh`` (p.14)."""
    lo, hi = -MAX_WHEEL_SPEED_MM_S, MAX_WHEEL_SPEED_MM_S
    r = _s16("right_mm_s", right_mm_s, lo, hi)
    left = _s16("left_mm_s", left_mm_s, lo, hi)
    return struct.pack(">Bhh", DRIVE_DIRECT, r, left)


def cmd_sensors(pid: int) -> bytes:
    """Sensors (142): ask once for packet ``pid``; the reply is its data bytes only."""
    if not is_known_packet(pid):
        raise ValueError(f"unknown sensor packet {pid}")
    return bytes([SENSORS, pid])


def cmd_query_list(ids: Sequence[int]) -> bytes:
    """Query List (149): the reply is the packets' data concatenated, no ids."""
    _check_ids(ids)
    return bytes([QUERY_LIST, len(ids), *ids])


def cmd_stream(ids: Sequence[int]) -> bytes:
    """Stream (148): start a 15 ms stream of ``ids`` (frame must fit 172 bytes)."""
    _check_ids(ids)
    size = stream_frame_size(ids)
    if size > STREAM_MAX_FRAME_BYTES:
        raise ValueError(
            f"stream frame of {size} bytes exceeds {STREAM_MAX_FRAME_BYTES} bytes per 15 ms"
        )
    return bytes([STREAM, len(ids), *ids])


def cmd_pause_stream(resume: bool = False) -> bytes:
    """Pause (0) or resume (1) the stream (150)."""
    return bytes([PAUSE_RESUME_STREAM, 1 if resume else 0])


def _check_ids(ids: Sequence[int]) -> None:
    if not 0 < len(ids) < 256:
        raise ValueError(f"need 1-255 packet ids, got {len(ids)}")
    for pid in ids:
        if not is_known_packet(pid):
            raise ValueError(f"unknown sensor packet {pid}")


# --------------------------------------------------------------------------- stream parser


@dataclass(frozen=True)
class StreamFrame:
    """One stream frame whose checksum was good."""

    values: Mapping[int, int]
    """Single-packet id -> decoded value (groups expanded)."""
    ids: tuple[int, ...]
    """Packet ids in the frame, in order (groups not expanded)."""


class StreamParser:
    """Frames from the OI stream, resynchronising after garbage (p.22).

    Bytes are buffered. At a candidate header (19) the parser checks the
    length byte, each packet id and finally the checksum; on any failure it
    drops ONE byte and searches for the next 19, so a false header inside
    data or a garbage byte costs no good frame. A frame's values are
    returned only after its checksum is good.

    ``expected_ids`` (the ids asked for with Stream) makes the check
    stricter: a frame must carry exactly those ids in that order.
    """

    def __init__(self, expected_ids: Sequence[int] | None = None) -> None:
        self._buf = bytearray()
        self._expected: tuple[int, ...] | None = None
        self._expected_n: int | None = None
        self.set_expected(expected_ids)
        self.frames_ok = 0
        """Frames with a good checksum."""
        self.frames_corrupt = 0
        """Well-formed candidate frames rejected by their checksum."""
        self.false_headers = 0
        """Candidate headers rejected by length or packet id (resynchronised)."""
        self.bytes_skipped = 0
        """Bytes discarded while searching for a header."""

    def set_expected(self, ids: Sequence[int] | None) -> None:
        """Frames must carry exactly ``ids`` (None: any known packets)."""
        if ids is None:
            self._expected, self._expected_n = None, None
        else:
            self._expected = tuple(ids)
            self._expected_n = stream_frame_size(ids) - 3

    def reset(self) -> None:
        """Forget buffered bytes (after a reconnect); counters are kept."""
        self._buf.clear()

    @property
    def buffered(self) -> int:
        """Bytes waiting for the rest of a frame."""
        return len(self._buf)

    def feed(self, data: bytes | bytearray) -> list[StreamFrame]:
        """Add received bytes; return the frames completed by them."""
        self._buf += data
        frames: list[StreamFrame] = []
        buf = self._buf
        while buf:
            start = buf.find(STREAM_HEADER)
            if start < 0:
                self.bytes_skipped += len(buf)
                buf.clear()
                break
            if start:
                self.bytes_skipped += start
                del buf[:start]
            verdict, frame = self._try_frame(buf)
            if verdict == "wait":
                break
            if verdict == "ok":
                assert frame is not None
                self.frames_ok += 1
                frames.append(frame)
                del buf[: 3 + buf[1]]
                continue
            if verdict == "corrupt":
                self.frames_corrupt += 1
            else:
                self.false_headers += 1
            self.bytes_skipped += 1
            del buf[:1]
        return frames

    def _try_frame(self, buf: bytearray) -> tuple[str, StreamFrame | None]:
        """Judge the candidate frame at buf[0] == 19: ok, wait, bad or corrupt."""
        if len(buf) < 2:
            return "wait", None
        n = buf[1]
        if n < 2 or n > STREAM_MAX_FRAME_BYTES - 3:
            return "bad", None
        if self._expected_n is not None and n != self._expected_n:
            return "bad", None
        # Walk the packet ids as far as bytes have arrived: an unknown id
        # rejects a false header without waiting for n bytes.
        pos, end = 2, 2 + n
        ids: list[int] = []
        while pos < end:
            if pos >= len(buf):
                return "wait", None
            pid = buf[pos]
            if not is_known_packet(pid):
                return "bad", None
            if self._expected is not None and (
                len(ids) >= len(self._expected) or pid != self._expected[len(ids)]
            ):
                return "bad", None
            ids.append(pid)
            pos += 1 + packet_size(pid)
        if pos != end:
            return "bad", None
        if len(buf) < end + 1:
            return "wait", None
        if sum(buf[: end + 1]) & 0xFF:
            return "corrupt", None
        values: dict[int, int] = {}
        pos = 2
        for pid in ids:
            size = packet_size(pid)
            values.update(decode_packet(pid, buf[pos + 1 : pos + 1 + size]))
            pos += 1 + size
        return "ok", StreamFrame(values=values, ids=tuple(ids))


# --------------------------------------------------------------------------- decoded sensors


@dataclass(frozen=True)
class Create2Sensors:
    """The driver's view of one stream frame (packets of :data:`DRIVER_STREAM_IDS`)."""

    bump_left: bool
    bump_right: bool
    wheel_drop_left: bool
    wheel_drop_right: bool
    cliff: bool
    """Any of the four cliff sensors sees a cliff."""
    charging_state: int
    """Packet 21, 0-5 (0 = not charging)."""
    voltage_mv: int
    current_ma: int
    """Negative while discharging, mA."""
    charge_mah: int
    capacity_mah: int
    mode: int
    """Packet 35: 0 off, 1 passive, 2 safe, 3 full."""
    encoder_left: int
    """Cumulative left encoder counts, wrapped to -32768..32767."""
    encoder_right: int

    @property
    def mode_name(self) -> str:
        return OI_MODES.get(self.mode, f"unknown({self.mode})")

    @property
    def wheel_drop(self) -> bool:
        return self.wheel_drop_left or self.wheel_drop_right


def sensors_from_values(values: Mapping[int, int]) -> Create2Sensors:
    """Typed sensors from a frame's values; KeyError if a needed packet is absent."""
    bumps = values[7]
    return Create2Sensors(
        bump_left=bool(bumps & BUMP_LEFT),
        bump_right=bool(bumps & BUMP_RIGHT),
        wheel_drop_left=bool(bumps & WHEEL_DROP_LEFT),
        wheel_drop_right=bool(bumps & WHEEL_DROP_RIGHT),
        cliff=any(values.get(pid, 0) for pid in (9, 10, 11, 12)),
        charging_state=values[21],
        voltage_mv=values[22],
        current_ma=values[23],
        charge_mah=values[25],
        capacity_mah=values[26],
        mode=values[35],
        encoder_left=values[43],
        encoder_right=values[44],
    )


def bumps_byte(
    *, bump_left: bool, bump_right: bool, drop_left: bool = False, drop_right: bool = False
) -> int:
    """Packet 7 value from the switches (bit0 bump right, bit1 bump left, ...)."""
    return (
        (BUMP_RIGHT if bump_right else 0)
        | (BUMP_LEFT if bump_left else 0)
        | (WHEEL_DROP_RIGHT if drop_right else 0)
        | (WHEEL_DROP_LEFT if drop_left else 0)
    )


def iter_commands(data: Iterable[int]) -> list[tuple[int, bytes]]:
    """Split a complete byte string into (opcode, data) commands (for tests/logs).

    Unknown opcodes come back with empty data; a truncated last command
    raises ValueError.
    """
    parser = CommandParser()
    out = parser.feed(bytes(data))
    if parser.pending:
        raise ValueError(f"truncated command: {parser.pending} bytes left over")
    return out


class CommandParser:
    """Incremental OI command splitter: the robot's side of the link.

    Waits for all data bytes of a command (as the OI does, p.8); an unknown
    opcode is returned alone so the caller can ignore it.
    """

    def __init__(self) -> None:
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()

    def feed(self, data: bytes | bytearray) -> list[tuple[int, bytes]]:
        self._buf += data
        out: list[tuple[int, bytes]] = []
        buf = self._buf
        while buf:
            op = buf[0]
            need = self._data_len(buf)
            if need is None:
                break
            if need < 0:  # unknown opcode
                out.append((op, b""))
                del buf[:1]
                continue
            if len(buf) < 1 + need:
                break
            out.append((op, bytes(buf[1 : 1 + need])))
            del buf[: 1 + need]
        return out

    @staticmethod
    def _data_len(buf: bytearray) -> int | None:
        """Data bytes of the command at buf[0]; None = not yet known; -1 = unknown opcode."""
        op = buf[0]
        if op in FIXED_DATA_BYTES:
            return FIXED_DATA_BYTES[op]
        if op in (STREAM, QUERY_LIST):
            return None if len(buf) < 2 else 1 + buf[1]
        if op == SONG:
            return None if len(buf) < 3 else 2 + 2 * buf[2]
        return -1
