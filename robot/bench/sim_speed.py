"""Benchmark of the simulator's cameras: complete sensor sets rendered per second.

``python launch.py bench sim`` renders full sensor sets (reference, right
and top stereo images, the colour image and the tray image) for the rig in
config.yaml (320x240 by default) at poses along a path through a world (the
hallway by default) and prints the time per set (median, mean) with a
per-camera table, the sets per second and the render-only real-time factor
at ``rates.camera_hz``. ``--json FILE`` writes the same figures.

The path starts at the world's start pose and wanders: forward while the
reference camera sees free space ahead, turning towards the more open side
otherwise, with a gentle weave so that views change like a driving robot's.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot.core.camera import Rig
from robot.core.config import load_config
from robot.core.geometry import SE2
from robot.sim.render import Renderer
from robot.sim.tray import Tray
from robot.sim.world import World

BAR_MS = 10.0
"""Aim for a full sensor set, ms (the simulator must stay >= 10x real time at
10 Hz including the rest of the loop)."""

PARTS = ("cast", "ref", "right", "top", "colour", "tray")
"""Timed parts of a set: the column casts (shared by all world cameras), each camera."""


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench sim``."""
    parser.add_argument(
        "--world",
        default="hallway",
        help="world name, world YAML or ROS map.yaml (default hallway)",
    )
    parser.add_argument("--sets", type=int, default=200, help="sensor sets to time")
    parser.add_argument("--warmup", type=int, default=5, help="untimed sets first")
    parser.add_argument("--step", type=float, default=0.1, help="path step per set, m")
    parser.add_argument("--seed", type=int, default=0, help="seed of the image noise and tray")
    parser.add_argument("--config", default=None, help="config.yaml to use")
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the figures")
    parser.add_argument(
        "--headless-seconds",
        type=float,
        default=60.0,
        help="simulated seconds of the headless run timed after the render benchmark (0: skip)",
    )


def bench_path(renderer: Renderer, world: World, n: int, step: float) -> list[SE2]:
    """``n`` poses wandering from the world's start through free space."""
    cam = renderer.camera("ref")
    k = cam.intrinsics
    row = max(0, int(k.cy) - 5)
    c = int(round(k.cx))
    half = max(4, k.width // 8)
    pose = world.start
    poses = []
    for i in range(n):
        poses.append(pose)
        depth = renderer.depth("ref", pose)[row]
        ahead = float(np.min(depth[c - half : c + half]))
        weave = 0.04 * math.sin(i / 12.0)
        if ahead > 1.2 + step:
            c_, s_ = math.cos(pose.theta), math.sin(pose.theta)
            pose = SE2(pose.x + step * c_, pose.y + step * s_, pose.theta + weave)
        else:
            left = float(np.median(depth[: k.width // 3]))
            right = float(np.median(depth[-(k.width // 3) :]))
            pose = SE2(pose.x, pose.y, pose.theta + (0.35 if left >= right else -0.35))
    return poses


def time_sets(
    renderer: Renderer,
    tray: Tray,
    rig: Rig,
    poses: list[SE2],
    rng: np.random.Generator,
    camera_hz: float,
) -> dict[str, list[float]]:
    """Wall-clock time of every part of every set, and the process CPU time of
    every set (``set_cpu``: less sensitive to other programs on the machine), ms."""
    clock = time.perf_counter
    times: dict[str, list[float]] = {p: [] for p in (*PARTS, "set", "set_cpu")}
    has_top = "top" in renderer.camera_names
    for i, pose in enumerate(poses):
        t_sim = i / camera_hz
        c0 = time.process_time()
        t0 = clock()
        rc = renderer.cast(pose)
        t1 = clock()
        renderer.grey("ref", rc, t_sim, rng)
        t2 = clock()
        renderer.grey("right", rc, t_sim, rng)
        t3 = clock()
        if has_top:
            renderer.grey("top", rc, t_sim, rng)
        t4 = clock()
        renderer.colour(rc, t_sim, rng)
        t5 = clock()
        tray.render(rig.tray, rng, renderer.noise_sigma)
        t6 = clock()
        c6 = time.process_time()
        for name, a, b in zip(
            PARTS, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6), strict=True
        ):
            times[name].append(1e3 * (b - a))
        times["set"].append(1e3 * (t6 - t0))
        times["set_cpu"].append(1e3 * (c6 - c0))
    return times


def summary(times: dict[str, list[float]], camera_hz: float) -> dict[str, Any]:
    """Median and mean per part, sets per second and the render-only real-time factor."""
    per = {
        k: {"median_ms": round(float(np.median(v)), 3), "mean_ms": round(float(np.mean(v)), 3)}
        for k, v in times.items()
    }
    mean_set = float(np.mean(times["set"]))
    return {
        "parts": per,
        "sets_per_second": round(1e3 / mean_set, 1),
        "render_only_real_time_factor": round(1e3 / (mean_set * camera_hz), 1),
    }


def headless_real_time_factor(
    config_path: str | None, world: str, seconds: float
) -> dict[str, Any]:
    """Time a headless run of the simulator alone (every stage switched off)."""
    from robot.runtime.headless import run_headless

    quiet = load_config(
        config_path,
        {
            "sim.world": world,
            "perception.edges.enabled": False,
            "perception.dense_stereo.enabled": False,
        },
    )
    report = run_headless(quiet, task="drive", duration=seconds).report
    return {k: report[k] for k in ("sim_seconds", "wall_seconds", "real_time_factor")}


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print the table; 0 when the median set meets the aim."""
    from robot.sim.worldfile import load_world

    cfg = load_config(args.config)
    if args.sets < 1:
        print("error: --sets must be at least 1")
        return 2
    world = load_world(args.world)
    rig = Rig.from_config(cfg.rig)
    t0 = time.perf_counter()
    renderer = Renderer(world, rig, cfg.sim)
    init_s = time.perf_counter() - t0
    rng = np.random.default_rng(args.seed)
    tray = Tray.full(rng)
    poses = bench_path(renderer, world, args.warmup + args.sets, args.step)
    time_sets(renderer, tray, rig, poses[: args.warmup], rng, cfg.rates.camera_hz)
    times = time_sets(renderer, tray, rig, poses[args.warmup :], rng, cfg.rates.camera_hz)
    res = summary(times, cfg.rates.camera_hz)
    k = rig.stereo.intrinsics
    travelled = sum(a.distance_to(b) for a, b in zip(poses[:-1], poses[1:], strict=True))
    print(
        f"sim render benchmark: world {world.name}, {args.sets} sets along a {travelled:.1f} m "
        f"path, stereo {k.width}x{k.height}, colour {rig.colour.intrinsics.width}x"
        f"{rig.colour.intrinsics.height}, tray {rig.tray.width}x{rig.tray.height}"
    )
    print(
        f"renderer set-up (textures, atlas {renderer.scene.atlas.grey.shape[1]}x"
        f"{renderer.scene.atlas.grey.shape[0]}): {init_s:.2f} s"
    )
    print(f"{'part':<8}{'median ms':>11}{'mean ms':>10}")
    for name in (*PARTS, "set", "set_cpu"):
        p = res["parts"][name]
        print(f"{name:<8}{p['median_ms']:>11.2f}{p['mean_ms']:>10.2f}")
    print("(set_cpu: process CPU time per set, all threads; the rest is wall-clock time)")
    med = res["parts"]["set"]["median_ms"]
    print(
        f"complete sensor sets per second: {res['sets_per_second']:.1f} "
        f"(render-only real-time factor at {cfg.rates.camera_hz:g} Hz: "
        f"{res['render_only_real_time_factor']:.1f}x)"
    )
    ok = med <= BAR_MS
    print(
        f"aim: a full set in <= {BAR_MS:g} ms: {'met' if ok else 'NOT met'} (median {med:.2f} ms)"
    )
    headless = None
    if args.headless_seconds > 0:
        headless = headless_real_time_factor(args.config, args.world, args.headless_seconds)
        print(
            f"headless simulator run (scripted drive, stages off, sensors at "
            f"{cfg.rates.camera_hz:g} Hz, control at {cfg.rates.control_hz:g} Hz): "
            f"{headless['sim_seconds']:.0f} sim s in {headless['wall_seconds']:.2f} wall s = "
            f"{headless['real_time_factor']:.1f}x real time (bar: >= 10x)"
        )
    if args.json:
        out = {
            "world": world.name,
            "sets": args.sets,
            "path_m": round(travelled, 2),
            "stereo_size": [k.width, k.height],
            "init_s": round(init_s, 3),
            **res,
            "aim_ms": BAR_MS,
            "aim_met": ok,
            "headless": headless,
        }
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0 if ok else 1
