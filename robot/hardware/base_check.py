"""``python launch.py base-check``: bring-up check of a real or emulated Create 2.

Connects (Start, Safe, stream), prints the OI mode, battery and sensor
readings, drives a short low-speed pattern (forward, turn left, back, turn
right: it ends about where it started) after a clear warning unless
``--no-drive``, prints the wheel travel and odometry it measured, and
leaves the robot stopped and in Passive mode. ``--json`` prints one JSON
object on stdout (all human text goes to stderr then). The drive stops at
once on a bump, a wheel drop, a drop out of Safe mode or a lost link.

Exit codes: 0 all good, 1 the check ran but found a problem (aborted drive,
fault, corrupt frames), 2 no connection or bad configuration, 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any, TextIO

from robot.core.config import Config, load_config, parse_override
from robot.core.errors import RobotError
from robot.core.messages import BaseState, VelocityCommand
from robot.hardware import create2_protocol as oi
from robot.hardware.create2 import Create2Base

COMMAND_PERIOD = 0.05
"""Drive commands are renewed this often, s (well inside the watchdog)."""
PATTERN_SPEED = 0.1
"""Forward/backward speed of the pattern, m/s (capped by limits.max_speed)."""
PATTERN_TURN_RATE = math.radians(20.0)
"""Turn rate of the pattern, rad/s (capped by limits.max_turn_rate_deg)."""


def add_base_check_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``python launch.py base-check``."""
    parser.add_argument(
        "--port",
        default=None,
        metavar="URL",
        help="serial device or pyserial URL (default: base.create2.port)",
    )
    parser.add_argument(
        "--emulator",
        action="store_true",
        help="check against a built-in emulated Create 2 instead of a robot",
    )
    parser.add_argument(
        "--seconds",
        type=float,
        default=4.0,
        metavar="S",
        help="length of the drive pattern (or of the sensor watch with --no-drive), s (default 4)",
    )
    parser.add_argument("--no-drive", action="store_true", help="do not move the robot")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--countdown",
        type=float,
        default=3.0,
        metavar="S",
        help="pause after the drive warning, s (default 3; Ctrl-C aborts)",
    )


def _config(args: argparse.Namespace) -> Config:
    overrides = dict(parse_override(o) for o in (getattr(args, "set", None) or []))
    return load_config(getattr(args, "config", None), overrides or None)


def _pattern(cfg: Config, seconds: float) -> list[tuple[str, VelocityCommand, float]]:
    v = min(PATTERN_SPEED, cfg.limits.max_speed)
    w = min(PATTERN_TURN_RATE, math.radians(cfg.limits.max_turn_rate_deg))
    q = seconds / 4.0
    return [
        ("forward", VelocityCommand(v, 0.0), q),
        ("turn left", VelocityCommand(0.0, w), q),
        ("back", VelocityCommand(-v, 0.0), q),
        ("turn right", VelocityCommand(0.0, -w), q),
    ]


def _hazard(s: BaseState) -> str:
    if not s.connected:
        return "link lost"
    if s.wheel_drop:
        return "wheel drop"
    if s.bumpers.any:
        return "bump"
    if s.fault:
        return s.fault
    if s.mode not in ("safe", "full"):
        return f"mode {s.mode}"
    return ""


def _drive_pattern(base: Create2Base, cfg: Config, seconds: float, log: TextIO) -> str:
    """Run the pattern; '' when completed, else why it stopped."""
    try:
        for name, cmd, duration in _pattern(cfg, seconds):
            print(
                f"  {name} ({cmd.v:+.2f} m/s, {math.degrees(cmd.w):+.0f} deg/s) "
                f"for {duration:.1f} s",
                file=log,
            )
            end = time.monotonic() + duration
            while time.monotonic() < end:
                why = _hazard(base.read(time.monotonic()))
                if why:
                    return why
                base.command(cmd, time.monotonic())
                time.sleep(COMMAND_PERIOD)
        return ""
    finally:
        base.command(VelocityCommand.stop(), time.monotonic())


def _report(base: Create2Base, s: BaseState, port: str) -> dict[str, Any]:
    sens = base.sensors()
    st = base.stats()
    return {
        "port": port,
        "connected": s.connected,
        "mode": s.mode,
        "battery_mah": s.battery_mah,
        "capacity_mah": s.capacity_mah,
        "voltage_mv": s.voltage_mv,
        "current_ma": sens.current_ma if sens else None,
        "charging_state": oi.CHARGING_STATES.get(sens.charging_state, "?") if sens else None,
        "bumps": {
            "left": s.bumpers.left,
            "right": s.bumpers.right,
            "wheel_drop_left": bool(sens and sens.wheel_drop_left),
            "wheel_drop_right": bool(sens and sens.wheel_drop_right),
        },
        "cliff": bool(sens and sens.cliff),
        "left_mm": round(s.wheel_left_m * 1000.0, 2),
        "right_mm": round(s.wheel_right_m * 1000.0, 2),
        "pose": {"x": round(s.odom.x, 5), "y": round(s.odom.y, 5), "theta": round(s.odom.theta, 5)},
        "frames_ok": st.frames_ok,
        "frames_corrupt": st.frames_corrupt,
        "fault": s.fault,
    }


def _print_state(r: dict[str, Any], log: TextIO) -> None:
    b = r["bumps"]
    print(
        f"  mode {r['mode']}, battery {r['battery_mah']:.0f}/{r['capacity_mah']:.0f} mAh, "
        f"{r['voltage_mv'] / 1000:.2f} V, {r['current_ma']} mA, {r['charging_state']}",
        file=log,
    )
    print(
        f"  bumpers left {b['left']} right {b['right']}; wheel drops left "
        f"{b['wheel_drop_left']} right {b['wheel_drop_right']}; cliff {r['cliff']}",
        file=log,
    )


def run_base_check(args: argparse.Namespace) -> int:
    """Run the check; exit code (see the module docstring)."""
    as_json = bool(args.json)
    log = sys.stderr if as_json else sys.stdout
    try:
        cfg = _config(args)
        if args.emulator:
            from robot.hardware.create2_emulator import EmulatedCreate2Base

            base: Create2Base = EmulatedCreate2Base(cfg)
        else:
            base = Create2Base(cfg, port=args.port)
    except RobotError as exc:
        print(f"base-check: {exc}", file=sys.stderr)
        return 2
    label = "emulated Create 2" if args.emulator else (args.port or cfg.base.create2.port)
    print(f"connecting to {label} ...", file=log)
    try:
        base.open(time.monotonic())
    except RobotError as exc:
        print(f"base-check: {exc}", file=sys.stderr)
        return 2
    aborted, drove, code = "", False, 0
    try:
        first = _report(base, base.read(time.monotonic()), base.port)
        print(f"connected on {base.port}", file=log)
        _print_state(first, log)
        if args.no_drive:
            end = time.monotonic() + max(0.0, args.seconds)
            while time.monotonic() < end:
                time.sleep(COMMAND_PERIOD)
        else:
            why = _hazard(base.read(time.monotonic()))
            if why:
                aborted = f"not driving: {why}"
            else:
                print(
                    "WARNING: the robot is about to MOVE (about 10 cm forward and back, "
                    "turning in place). Keep the area clear; Ctrl-C stops it.",
                    file=log,
                )
                time.sleep(max(0.0, args.countdown))
                drove = True
                aborted = _drive_pattern(base, cfg, max(0.0, args.seconds), log)
            time.sleep(0.2)  # let the stop show in the stream
        final = _report(base, base.read(time.monotonic()), base.port)
    except KeyboardInterrupt:
        base.close()
        print("base-check: interrupted; robot stopped and in passive mode", file=sys.stderr)
        return 130
    base.close()
    final["mode"] = first["mode"]
    final["final_mode"] = base.closed_mode
    final["drove"] = drove
    final["aborted"] = aborted or None
    if aborted or final["fault"] or final["frames_corrupt"] or base.closed_mode != "passive":
        code = 1
    final["ok"] = code == 0
    if as_json:
        print(json.dumps(final))
    else:
        _print_state(final, log)
        if aborted:
            print(f"drive stopped: {aborted}", file=log)
        print(
            f"  wheel travel left {final['left_mm']:.1f} mm, right {final['right_mm']:.1f} mm; "
            f"odometry x {final['pose']['x']:.3f} m, y {final['pose']['y']:.3f} m, "
            f"theta {math.degrees(final['pose']['theta']):.1f} deg",
            file=log,
        )
        print(
            f"  stream frames ok {final['frames_ok']}, corrupt {final['frames_corrupt']}", file=log
        )
        print(f"left the robot stopped in {base.closed_mode or 'an unconfirmed'} mode", file=log)
    return code
