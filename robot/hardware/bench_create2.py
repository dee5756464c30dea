"""``python launch.py bench create2``: the driver's quality bars, measured on the emulator.

Runs the real driver against the emulated Create 2 over a real pty and
measures, with the figures the issue sets as bars:

- stream: mean frame period seen by the driver (OI: 15 ms);
- garbage: good frames lost while garbage bytes are injected after every
  frame (bar 0);
- corrupt: frames sent with a bad checksum vs counted by the driver, and the
  odometry error they would cause if applied (bar: all counted, < 1 mm);
- odometry: wheel travel error against the emulator's true travel over
  10 m, forward and reverse across the 16-bit wrap (bar < 1 mm);
- watchdog: time from the last drive command to the stop the emulator
  received (bar 0.3 s + one 15 ms stream period);
- reconnect: time to notice a pulled cable, time to be back once it
  returns, and that the wheels are stopped afterwards;
- parser: CPU throughput of the framing parser on a recorded stream.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import time

import numpy as np

from robot.core.config import Config, load_config
from robot.core.messages import VelocityCommand
from robot.hardware import create2_protocol as oi
from robot.hardware.bench_report import Figure, Section, run_sections
from robot.hardware.create2 import Create2Base
from robot.hardware.create2_emulator import Create2Emulator, EmulatedCreate2Base


def add_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--seconds",
        type=float,
        default=3.0,
        help="length of the stream and garbage runs, s (default 3)",
    )
    parser.add_argument(
        "--watchdog-trials", type=int, default=10, help="watchdog measurements (default 10)"
    )
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")


def _wait(pred, timeout: float) -> bool:  # noqa: ANN001
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.005)
    return pred()


def _sent(emu: Create2Emulator) -> int:
    return emu.frames_sent + emu.frames_corrupted


def _drain(base: Create2Base, emu: Create2Emulator) -> None:
    """Let two more frames (with the current encoders) go out, hold the stream,
    and wait until the driver has read every frame sent."""
    n = _sent(emu)
    _wait(lambda: _sent(emu) >= n + 2, 2.0)
    emu.hold_stream(True)
    time.sleep(0.05)
    _wait(lambda: base.stats().frames_ok + base.stats().frames_corrupt >= _sent(emu), 3.0)


def bench_stream_and_garbage(cfg: Config, seconds: float, rng: np.random.Generator) -> list[Figure]:
    with Create2Emulator() as emu:
        base = Create2Base(cfg, port=emu.port)
        base.open(time.monotonic())
        try:
            n0, t0 = base.stats().frames_ok, time.monotonic()
            time.sleep(seconds / 2)
            period = (time.monotonic() - t0) / max(1, base.stats().frames_ok - n0)
            end = time.monotonic() + seconds / 2
            sent0 = emu.frames_sent
            while time.monotonic() < end:
                junk = rng.integers(0, 256, int(rng.integers(1, 30)), dtype=np.uint8).tobytes()
                emu.inject_garbage(junk + bytes([19]))
                time.sleep(oi.STREAM_PERIOD)
            _drain(base, emu)
            st = base.stats()
            lost = emu.frames_sent - st.frames_ok
            return [
                Figure("stream period", period * 1000, "ms", "15 ms (OI)", None),
                Figure("frames under garbage", emu.frames_sent - sent0, "frames", "", None),
                Figure("garbage bytes injected", emu.garbage_sent, "bytes", "", None),
                Figure("good frames lost with garbage", lost, "frames", "0", lost == 0),
                Figure(
                    "false frames accepted",
                    st.frames_corrupt,
                    "frames",
                    "0",
                    st.frames_corrupt == 0,
                ),
            ]
        finally:
            base.close()


def bench_corrupt(cfg: Config) -> list[Figure]:
    with Create2Emulator() as emu:
        base = Create2Base(cfg, port=emu.port)
        base.open(time.monotonic())
        try:
            for _ in range(25):
                base.command(VelocityCommand(0.25, 0.0), time.monotonic())
                emu.corrupt_frames(2)
                time.sleep(0.04)
            base.command(VelocityCommand.stop(), time.monotonic())
            _wait(lambda: emu.wheel_speeds() == (0, 0), 2.0)
            _wait(lambda: emu.frames_corrupted == 50, 2.0)
            _drain(base, emu)
            s = base.read(time.monotonic())
            tl, tr = emu.true_travel_mm()
            err = max(abs(s.wheel_left_m * 1000 - tl), abs(s.wheel_right_m * 1000 - tr))
            counted = base.stats().frames_corrupt
            return [
                Figure("corrupt frames sent", emu.frames_corrupted, "frames", "", None),
                Figure(
                    "corrupt frames counted",
                    counted,
                    "frames",
                    "= sent",
                    counted == emu.frames_corrupted,
                ),
                Figure("odometry error with corrupt frames", err, "mm", "< 1 mm", err < 1.0),
            ]
        finally:
            base.close()


def bench_odometry(cfg: Config) -> list[Figure]:
    base = EmulatedCreate2Base(cfg, time_scale=20.0, encoders=(32000, -32000))
    base.open(time.monotonic())
    emu = base.emulator
    try:
        travelled = 0.0
        wraps = 0
        last_enc = emu.encoders()
        legs = [
            (VelocityCommand(0.3, 0.0), 3.0),
            (VelocityCommand(0.0, math.radians(10)), 0.2),
            (VelocityCommand(-0.3, 0.0), 5.0),
            (VelocityCommand(0.3, 0.05), 2.0),
        ]
        worst = 0.0
        for cmd, metres in legs:
            done, prev = 0.0, emu.true_travel_mm()
            while done < metres * 1000:
                base.command(cmd, time.monotonic())
                time.sleep(0.02)
                cur, enc = emu.true_travel_mm(), emu.encoders()
                done += (abs(cur[0] - prev[0]) + abs(cur[1] - prev[1])) / 2
                wraps += sum(abs(a - b) > 32768 for a, b in zip(enc, last_enc, strict=True))
                prev, last_enc = cur, enc
            travelled += done
        base.command(VelocityCommand.stop(), time.monotonic())
        _wait(lambda: emu.wheel_speeds() == (0, 0), 2.0)
        _drain(base, emu)
        s = base.read(time.monotonic())
        tl, tr = emu.true_travel_mm()
        worst = max(abs(s.wheel_left_m * 1000 - tl), abs(s.wheel_right_m * 1000 - tr))
        return [
            Figure("odometry path length", travelled / 1000, "m", ">= 10 m", travelled >= 10_000),
            Figure("encoder wraps crossed", wraps, "wheel crossings", ">= 2", wraps >= 2),
            Figure("odometry error vs true wheel travel", worst, "mm", "< 1 mm", worst < 1.0),
        ]
    finally:
        base.close()


def bench_watchdog(cfg: Config, trials: int) -> list[Figure]:
    bar = cfg.base.watchdog + oi.STREAM_PERIOD
    latencies = []
    with Create2Emulator() as emu:
        base = Create2Base(cfg, port=emu.port)
        base.open(time.monotonic())
        try:
            for _ in range(trials):
                base.command(VelocityCommand(0.1, 0.0), time.monotonic())
                _wait(lambda: emu.wheel_speeds() != (0, 0), 2.0)
                _wait(lambda: emu.wheel_speeds() == (0, 0), 3.0)
                cmds = [c for c in emu.received() if c.opcode == oi.DRIVE_DIRECT]
                moving = [c.t for c in cmds if c.data != bytes(4)]
                stops = [c.t for c in cmds if c.data == bytes(4) and c.t > moving[-1]]
                latencies.append(stops[0] - moving[-1])
                time.sleep(0.05)
        finally:
            base.close()
    worst = max(latencies)
    return [
        Figure("watchdog stop latency median", statistics.median(latencies), "s", "", None),
        Figure("watchdog stop latency max", worst, "s", f"<= {bar:.3f} s", worst <= bar),
        # Informative: the timer starts when command() is called, just before
        # the bytes reach the robot, so the robot-side interval can read a
        # hair under the watchdog period.
        Figure("watchdog stop latency min", min(latencies), "s", "", None),
    ]


def bench_reconnect(cfg: Config) -> list[Figure]:
    c2 = dataclasses.replace(cfg.base.create2, reconnect_min=0.1, reconnect_max=0.4)
    cfg = dataclasses.replace(cfg, base=dataclasses.replace(cfg.base, create2=c2))
    with Create2Emulator() as emu:
        base = Create2Base(cfg, port=emu.port)
        base.open(time.monotonic())
        try:
            base.command(VelocityCommand(0.1, 0.0), time.monotonic())
            t0 = time.monotonic()
            emu.disconnect()
            _wait(lambda: not base.read(time.monotonic()).connected, 5.0)
            detect = time.monotonic() - t0
            time.sleep(0.5)
            t1 = time.monotonic()
            emu.reconnect()
            back = _wait(lambda: base.read(time.monotonic()).connected, 10.0)
            again = time.monotonic() - t1
            stopped = emu.wheel_speeds() == (0, 0)
            return [
                Figure("disconnect noticed after", detect, "s", "", None),
                Figure("reconnected after port returned", again, "s", "reconnects", back),
                Figure("wheels stopped after reconnect", float(stopped), "bool", "1", stopped),
            ]
        finally:
            base.close()


def bench_parser(rng: np.random.Generator, frames: int = 20_000) -> list[Figure]:
    stream = bytearray()
    for i in range(frames):
        stream += oi.encode_stream_frame(
            oi.DRIVER_STREAM_IDS,
            {
                7: 0,
                21: 0,
                22: 15000,
                23: -400,
                25: 2000,
                26: 2696,
                35: 2,
                43: oi.wrap_s16(i * 7),
                44: oi.wrap_s16(-i * 7),
            },
        )
        if i % 3 == 0:
            stream += rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
    parser = oi.StreamParser(oi.DRIVER_STREAM_IDS)
    t0 = time.perf_counter()
    got = 0
    for k in range(0, len(stream), 64):
        got += len(parser.feed(bytes(stream[k : k + 64])))
    dt = time.perf_counter() - t0
    return [
        Figure("parser throughput", got / dt, "frames/s", "> 67 frames/s (OI rate)", got / dt > 67),
        Figure("parser frames recovered", got, "frames", f"= {frames}", got == frames),
    ]


def run(args: argparse.Namespace) -> int:
    cfg = load_config(getattr(args, "config", None))
    rng = np.random.default_rng(0)
    sections: list[Section] = [
        ("stream and garbage", lambda: bench_stream_and_garbage(cfg, args.seconds, rng)),
        ("corrupt frames", lambda: bench_corrupt(cfg)),
        ("odometry", lambda: bench_odometry(cfg)),
        ("watchdog", lambda: bench_watchdog(cfg, args.watchdog_trials)),
        ("reconnect", lambda: bench_reconnect(cfg)),
        ("parser", lambda: bench_parser(rng)),
    ]
    return run_sections(sections, as_json=args.json, unit_width=16, bar_width=24)
