"""Open Interface bytes: command encoders, packet table, the stream parser, odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.core.geometry import SE2
from robot.hardware import create2_protocol as oi
from robot.hardware.create2_odometry import EncoderOdometry, VelocityEstimator

SPEC_FRAME = bytes([19, 5, 29, 2, 25, 13, 0, 163])
"""The specification's example stream frame (p.22): packet 29 = 537, packet 13 = 0."""


def _driver_frame(**over: int) -> bytes:
    values = {7: 0, 21: 0, 22: 15000, 23: -500, 25: 2000, 26: 2696, 35: 2, 43: 100, 44: -100}
    values.update({int(k[1:]): v for k, v in over.items()})
    return oi.encode_stream_frame(oi.DRIVER_STREAM_IDS, values)


# --------------------------------------------------------------------------- commands


def test_drive_direct_sends_right_wheel_first_big_endian() -> None:
    data = oi.cmd_drive_direct(left_mm_s=-200, right_mm_s=300)
    assert data == bytes([145, 0x01, 0x2C, 0xFF, 0x38])  # 300 then -200


def test_drive_spec_example_and_straight_code() -> None:
    assert oi.cmd_drive(-200, 500) == bytes([137, 255, 56, 1, 244])  # spec p.13
    assert oi.cmd_drive_straight(100) == bytes([137, 0, 100, 0x80, 0x00])
    assert oi.cmd_drive(50, oi.RADIUS_SPIN_CW) == bytes([137, 0, 50, 0xFF, 0xFF])
    assert oi.cmd_drive(50, oi.RADIUS_SPIN_CCW) == bytes([137, 0, 50, 0x00, 0x01])


def test_command_ranges_are_checked() -> None:
    with pytest.raises(ValueError, match="right_mm_s"):
        oi.cmd_drive_direct(left_mm_s=0, right_mm_s=501)
    with pytest.raises(ValueError, match="radius"):
        oi.cmd_drive(100, 2001)
    with pytest.raises(TypeError):
        oi.cmd_drive_direct(left_mm_s=1.5, right_mm_s=0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="172"):
        oi.cmd_stream([100, 100, 6])  # 218 bytes do not fit 15 ms
    with pytest.raises(ValueError, match="unknown sensor packet"):
        oi.cmd_stream([7, 99])


def test_stream_and_query_commands() -> None:
    assert oi.cmd_stream([7, 35]) == bytes([148, 2, 7, 35])
    assert oi.cmd_query_list([43, 44]) == bytes([149, 2, 43, 44])
    assert oi.cmd_pause_stream() == bytes([150, 0])
    assert oi.cmd_pause_stream(resume=True) == bytes([150, 1])
    assert oi.cmd_sensors(35) == bytes([142, 35])
    assert oi.cmd_baud(115200) == bytes([129, 11])


def test_driver_stream_fits_one_period() -> None:
    size = oi.stream_frame_size(oi.DRIVER_STREAM_IDS)
    assert size < oi.STREAM_MAX_FRAME_BYTES
    for pid in (7, 21, 22, 23, 25, 26, 35, 43, 44):
        assert pid in oi.DRIVER_STREAM_IDS


def test_packet_table_sizes_and_groups() -> None:
    assert oi.packet_size(100) == 80
    assert oi.packet_size(0) == 26
    assert oi.packet_size(6) == 52
    assert oi.packet_size(101) == 28
    assert oi.PACKETS[43].signed and oi.PACKETS[44].signed  # encoders are signed
    assert not oi.PACKETS[22].signed and oi.PACKETS[23].signed


def test_bump_bits_are_not_swapped() -> None:
    s = oi.sensors_from_values({7: 0b0001, 21: 0, 22: 0, 23: 0, 25: 0, 26: 0, 35: 1, 43: 0, 44: 0})
    assert s.bump_right and not s.bump_left
    s = oi.sensors_from_values({7: 0b1010, 21: 0, 22: 0, 23: 0, 25: 0, 26: 0, 35: 1, 43: 0, 44: 0})
    assert s.bump_left and not s.bump_right and s.wheel_drop_left and not s.wheel_drop_right


def test_encoders_decode_signed() -> None:
    assert oi.decode_packet(43, bytes([0xFF, 0xFE])) == {43: -2}
    assert oi.decode_packet(22, bytes([0xFF, 0xFE])) == {22: 65534}


def test_command_parser_waits_for_data_bytes() -> None:
    p = oi.CommandParser()
    assert p.feed(bytes([128, 145, 0])) == [(128, b"")]
    assert p.feed(bytes([10, 0])) == []
    assert p.feed(bytes([20, 148, 2, 7])) == [(145, bytes([0, 10, 0, 20]))]
    assert p.feed(bytes([35])) == [(148, bytes([2, 7, 35]))]
    assert oi.iter_commands([140, 0, 2, 60, 10, 62, 10, 141, 0]) == [
        (140, bytes([0, 2, 60, 10, 62, 10])),
        (141, bytes([0])),
    ]


# --------------------------------------------------------------------------- stream parser


def test_spec_example_frame() -> None:
    assert sum(SPEC_FRAME) % 256 == 0
    p = oi.StreamParser()
    frames = p.feed(SPEC_FRAME)
    assert len(frames) == 1
    assert frames[0].values == {29: 537, 13: 0}
    assert frames[0].ids == (29, 13)
    assert oi.encode_stream_frame([29, 13], {29: 537, 13: 0}) == SPEC_FRAME


def test_frames_split_at_every_byte() -> None:
    stream = SPEC_FRAME * 3
    p = oi.StreamParser()
    got = []
    for b in stream:
        got += p.feed(bytes([b]))
    assert len(got) == 3 and p.frames_ok == 3 and p.frames_corrupt == 0 and p.buffered == 0


def test_garbage_between_frames_loses_no_frame() -> None:
    rng = np.random.default_rng(1)
    p = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    stream = bytearray()
    for i in range(200):
        stream += _driver_frame(k43=i, k44=-i)
        stream += rng.integers(0, 256, int(rng.integers(0, 12)), dtype=np.uint8).tobytes()
        if i % 7 == 0:
            stream += bytes([19])  # a lone false header
    frames = []
    for i in range(0, len(stream), 37):
        frames += p.feed(bytes(stream[i : i + 37]))
    assert [f.values[43] for f in frames] == list(range(200))
    assert p.frames_ok == 200


def test_bad_checksum_is_counted_and_never_applied() -> None:
    good = _driver_frame(k43=5)
    bad = bytearray(_driver_frame(k43=999))
    bad[-1] ^= 0x01
    p = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    frames = p.feed(good + bytes(bad) + good)
    assert [f.values[43] for f in frames] == [5, 5]
    assert p.frames_corrupt == 1 and p.frames_ok == 2


def test_false_header_inside_data_of_a_frame() -> None:
    # Encoder value 19*256+19 puts header bytes inside the data; a resync that
    # starts in the middle of that frame must not lose the following frame.
    f1 = _driver_frame(k43=19 * 256 + 19, k44=19)
    f2 = _driver_frame(k43=7)
    assert f1[2:-1].count(19) >= 3
    p = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    frames = p.feed(f1[5:] + f2)  # start mid-frame: false headers then a good frame
    assert [f.values[43] for f in frames] == [7]
    # The generic parser (no expected ids) resynchronises too; a plausible
    # false header may make it wait for more bytes, but costs no frame.
    q = oi.StreamParser()
    frames = q.feed(bytes([19, 19, 5]) + SPEC_FRAME[:4] + bytes([19]) + SPEC_FRAME * 4)
    assert [f.values for f in frames] == [{29: 537, 13: 0}] * 4


def test_unknown_id_and_bad_length_drop_one_byte() -> None:
    p = oi.StreamParser()
    frames = p.feed(bytes([19, 3, 99, 0, 0]) + SPEC_FRAME + bytes([19, 0]) + SPEC_FRAME)
    assert len(frames) == 2 and p.false_headers >= 2


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.integers(-32768, 32767), st.binary(max_size=20)), min_size=1, max_size=30
    ),
    st.integers(1, 50),
)
def test_property_garbage_never_costs_a_good_frame(
    items: list[tuple[int, bytes]], chunk: int
) -> None:
    # Garbage without the header byte cannot start a false frame: every good
    # frame must come out, in order, whatever the chunking.
    stream = bytearray()
    for enc, junk in items:
        stream += _driver_frame(k43=enc) + junk.replace(bytes([19]), b"")
    p = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    frames = []
    for i in range(0, len(stream), chunk):
        frames += p.feed(bytes(stream[i : i + chunk]))
    assert [f.values[43] for f in frames] == [enc for enc, _ in items]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.integers(-32768, 32767), st.binary(max_size=20)), min_size=1, max_size=30)
)
def test_property_header_garbage_costs_at_most_latency(items: list[tuple[int, bytes]]) -> None:
    # Garbage WITH header bytes may only delay frames; with the id list known
    # no good frame is lost and no garbage frame is accepted.
    stream = bytearray()
    for enc, junk in items:
        stream += _driver_frame(k43=enc) + junk
    stream += _driver_frame(k43=0) * 6  # flush any waiting false header
    p = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    frames = p.feed(bytes(stream))
    assert [f.values[43] for f in frames][: len(items)] == [enc for enc, _ in items]


# --------------------------------------------------------------------------- encoders and odometry


def test_encoder_delta_wraps_both_ways() -> None:
    assert oi.encoder_delta(32760, -32766) == 10
    assert oi.encoder_delta(-32766, 32760) == -10
    assert oi.encoder_delta(100, 90) == -10
    assert oi.wrap_s16(32768) == -32768 and oi.wrap_s16(-32769) == 32767


@settings(max_examples=100, deadline=None)
@given(st.integers(-(2**31), 2**31), st.integers(-32767, 32767))
def test_property_encoder_delta(start: int, step: int) -> None:
    assert oi.encoder_delta(oi.wrap_s16(start), oi.wrap_s16(start + step)) == step


def test_odometry_straight_across_wrap_forward_and_back() -> None:
    odo = EncoderOdometry(SE2(1.0, 2.0, math.pi / 2))
    counts = 32700
    odo.update(oi.wrap_s16(counts), oi.wrap_s16(counts))
    for _ in range(100):  # forward 100 * 10 counts, across +32767 -> -32768
        counts += 10
        odo.update(oi.wrap_s16(counts), oi.wrap_s16(counts))
    fwd = 1000 * oi.MM_PER_COUNT / 1000.0
    assert odo.pose.x == pytest.approx(1.0, abs=1e-9)
    assert odo.pose.y == pytest.approx(2.0 + fwd, abs=1e-9)
    for _ in range(150):  # back 1500 counts, across the wrap again
        counts -= 10
        odo.update(oi.wrap_s16(counts), oi.wrap_s16(counts))
    assert odo.pose.y == pytest.approx(2.0 - 0.5 * fwd, abs=1e-9)
    assert odo.travel.left_mm == pytest.approx(-500 * oi.MM_PER_COUNT)


def test_odometry_turn_in_place() -> None:
    odo = EncoderOdometry()
    odo.update(0, 0)
    # A full turn: each wheel travels pi * wheelbase.
    n = round(math.pi * oi.WHEELBASE_MM / oi.MM_PER_COUNT)
    for i in range(1, n + 1):
        odo.update(oi.wrap_s16(-i), oi.wrap_s16(i))
    expected = 2 * n * oi.MM_PER_COUNT / oi.WHEELBASE_MM
    assert abs(odo.pose.theta - (expected - 2 * math.pi)) < 1e-9
    assert math.hypot(odo.pose.x, odo.pose.y) < 1e-9


def test_velocity_estimator() -> None:
    est = VelocityEstimator(window=0.1)
    for i in range(50):
        v, w = est.update(i * 0.015, i * 3.0, i * 3.0 + i * 0.5)
    assert v == pytest.approx((3.0 + 0.25) / 0.015 / 1000.0, rel=1e-6)
    assert w == pytest.approx(0.5 / 0.015 / 1000.0 / 0.235, rel=1e-6)
