#!/usr/bin/env python3
"""Start the robot: the web app (default), a headless run, or a tool.

    python launch.py                                  # web app, simulated hallway
    python launch.py --world office --port 8081       # another world
    python launch.py --headless --world hallway --duration 120 --seed 1 --report run.json
    python launch.py bench sim|stereo|edges|grid|explore|doors|create2|calibration ...
    python launch.py calibrate --images DIR --board 9x6 --square 0.025 --out calib.yaml
    python launch.py base-check --port /dev/ttyUSB0 [--no-drive] [--json]

Configuration comes from config.yaml (or --config PATH); single values can be
overridden with the flags below or with --set key.sub=value.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from typing import Any

from robot.core.config import Config, load_config, parse_override
from robot.core.errors import ConfigError, RobotError


def _bench_modules() -> dict[str, Any]:
    from robot.bench import doors, edges, explore, grid, sim_speed, stereo
    from robot.hardware import bench_calibration, bench_create2

    return {
        "sim": sim_speed,
        "stereo": stereo,
        "edges": edges,
        "grid": grid,
        "explore": explore,
        "doors": doors,
        "create2": bench_create2,
        "calibration": bench_calibration,
    }


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="launch.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--config", help="config file (default: config.yaml beside launch.py)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one config value, e.g. --set limits.max_speed=0.2",
    )
    p.add_argument(
        "--world",
        help="world name (hallway, office, reception), world YAML or ROS map.yaml (sets sim.world)",
    )
    p.add_argument("--start", help="start pose X,Y,THETA_DEG in the world frame (sets sim.start)")
    p.add_argument("--seed", type=int, help="random seed of the run (sets sim.seed)")
    p.add_argument("--host", help="web server bind address (sets server.host)")
    p.add_argument("--port", type=int, help="web server port (sets server.port)")
    p.add_argument(
        "--base",
        choices=["sim", "create2", "create2-emulator"],
        help="which base drives the robot (sets base.kind)",
    )
    p.add_argument(
        "--headless",
        action="store_true",
        help="run without the web server in simulated time and write a report",
    )
    p.add_argument(
        "--task",
        choices=["drive", "explore", "idle"],
        help="task of a headless run (sets headless.task)",
    )
    p.add_argument("--duration", type=float, help="simulated seconds of a headless run")
    p.add_argument("--report", help="write the headless run's JSON report to this file")
    p.add_argument(
        "--save-map",
        metavar="DIR",
        help="save the occupancy grid (ROS map_server format) at the end of a run",
    )

    sub = p.add_subparsers(dest="command")
    bench = sub.add_parser("bench", help="benchmarks against ground truth and references")
    bench_sub = bench.add_subparsers(dest="bench", required=True)
    for name, module in _bench_modules().items():
        module.add_args(bench_sub.add_parser(name, help=(module.__doc__ or "").split("\n")[0]))

    from robot.hardware import base_check, calibration

    calibration.add_calibrate_args(
        sub.add_parser("calibrate", help="stereo calibration from chessboard image pairs")
    )
    base_check.add_base_check_args(
        sub.add_parser("base-check", help="check a Create 2 base: sensors and a short drive")
    )
    return p


def _overrides(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for text in args.set:
        key, value = parse_override(text)
        out[key] = value
    if args.world is not None:
        out["sim.world"] = args.world
    if args.start is not None:
        parts = args.start.split(",")
        try:
            x, y, theta = (float(v) for v in parts)
        except ValueError:
            raise ConfigError(
                "command line",
                "--start",
                f"expected X,Y,THETA_DEG (three numbers), got {args.start!r}",
            ) from None
        if not all(math.isfinite(v) for v in (x, y, theta)):
            raise ConfigError("command line", "--start", f"values must be finite: {args.start!r}")
        out["sim.start"] = [x, y, theta]
    if args.seed is not None:
        out["sim.seed"] = args.seed
    if args.host is not None:
        out["server.host"] = args.host
    if args.port is not None:
        out["server.port"] = args.port
    if args.base is not None:
        out["base.kind"] = args.base
    if args.task is not None:
        out["headless.task"] = args.task
    if args.duration is not None:
        out["headless.duration"] = args.duration
    return out


def _run_headless(config: Config, args: argparse.Namespace) -> int:
    from robot.runtime.headless import run_headless, write_report

    result = run_headless(config)
    report = result.report
    if args.save_map:
        from robot.runtime.maps import save_run_map

        path = save_run_map(result.assembly, args.save_map)
        report["saved_map"] = str(path)
    if args.report:
        write_report(report, args.report)
    summary = {k: v for k, v in report.items() if k not in ("config", "events")}
    print(json.dumps(summary, indent=2))
    return 0


def _run_app(config: Config) -> int:
    from app.server import run_app
    from robot.runtime.build import build

    return run_app(build(config), config)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "bench":
            return int(_bench_modules()[args.bench].run(args))
        if args.command == "calibrate":
            from robot.hardware import calibration

            return int(calibration.run_calibrate(args))
        if args.command == "base-check":
            from robot.hardware import base_check

            return int(base_check.run_base_check(args))
        config = load_config(args.config, _overrides(args))
        action: Callable[[], int] = (
            (lambda: _run_headless(config, args)) if args.headless else (lambda: _run_app(config))
        )
        return action()
    except RobotError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
