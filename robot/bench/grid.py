"""Benchmark of the occupancy grid: update time and quality on rendered views.

``python launch.py bench grid`` renders sensor sets at random free poses of a
world (reception by default), runs dense stereo and the radial map on each,
and then

- times a full grid update (:meth:`OccupancyMapper.update`, the published
  grid copy included) from one radial map: every map integrated ``--repeat``
  times into a grid already holding all of them, median and 90th percentile
  against the bar of 2 ms; the rasterisation alone is timed beside it;
- scores the grid built from those views at their true poses against the
  simulator's true map, as the headless report does
  (:mod:`robot.runtime.grid_eval`): precision, recall and missed obstacles,
  also against walls as thin as the renderer draws them.

``--json FILE`` writes the same figures. Returns 0 when the speed bar is met.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from robot.core.camera import Rig
from robot.core.config import Config, load_config, parse_override
from robot.core.geometry import SE2
from robot.core.messages import SensorFrames
from robot.mapping.occupancy import OccupancyMapper, rasterise
from robot.perception.dense_stereo import DenseStereo
from robot.perception.radial_map import RadialMap, RadialMapper, RayTable, compute_radial_map
from robot.runtime.grid_eval import SeenRaster, score_grid, thin_walls
from robot.sim.body import Obstacles
from robot.sim.render import Renderer
from robot.sim.truth import true_occupancy
from robot.sim.world import World
from robot.sim.worldfile import load_world

BAR_MS = 2.0
"""Speed bar: a full grid update from one radial map, ms (median)."""


@dataclasses.dataclass(frozen=True)
class View:
    """One rendered sensor set, reduced to what the grid needs."""

    pose: SE2
    """True robot pose, world frame."""
    radial: RadialMap
    """Radial map of the stereo disparities."""
    truth: RadialMap
    """Radial map of the renderer's true depth (what was really in view)."""


def random_poses(world: World, n: int, rng: np.random.Generator, clearance: float) -> list[SE2]:
    """``n`` poses with at least ``clearance`` m to every obstacle, random headings."""
    obstacles = Obstacles.from_world(world)
    xmin, ymin, xmax, ymax = world.bounds()
    poses: list[SE2] = []
    tries = 0
    while len(poses) < n and tries < 200 * n:
        tries += 1
        x, y = rng.uniform(xmin, xmax), rng.uniform(ymin, ymax)
        if float(obstacles.clearance(np.array([[x, y]]), cap=clearance)[0]) >= clearance:
            poses.append(SE2(x, y, rng.uniform(-math.pi, math.pi)))
    return poses


def rendered_views(cfg: Config, world: World, n: int, seed: int) -> list[View]:
    """Sensor sets at ``n`` random free poses, through dense stereo and the radial map."""
    rng = np.random.default_rng(seed)
    rig = Rig.from_config(cfg.rig)
    head = rig.stereo
    renderer = Renderer(world, rig, cfg.sim)
    stereo = DenseStereo(cfg.perception.dense_stereo, head)
    radial = RadialMapper(cfg.perception.radial_map, head, cfg.body.height)
    rays = RayTable.from_head(head)
    exact = dataclasses.replace(cfg.perception.radial_map, disparity_noise=0.0)
    views = []
    for pose in random_poses(world, n, rng, cfg.body.radius + 0.1):
        v = renderer.render(pose, 0.0, rng)
        frames = SensorFrames(0.0, v.ref, v.right, v.top, v.colour, None)
        depth = renderer.depth("ref", v.cast)
        with np.errstate(divide="ignore", invalid="ignore"):
            true_d = np.where(np.isfinite(depth), rays.fb / depth, np.nan).astype(np.float32)
        views.append(
            View(
                pose,
                radial.update(stereo.update(frames, 0.0), 0.0),
                compute_radial_map(true_d, head, exact, cfg.body.height, rays=rays),
            )
        )
    return views


def time_updates(
    cfg: Config, views: list[View], repeat: int
) -> tuple[dict[str, float], OccupancyMapper]:
    """Median and p90 of a full update and of the rasterisation alone, ms."""
    head = Rig.from_config(cfg.rig).stereo
    mapper = OccupancyMapper(cfg.mapping.occupancy, head, localise=False)  # true poses
    for v in views:  # the grid first grows to hold every view
        mapper.update(v.radial, v.pose, 0.0)
    full: list[float] = []
    raster: list[float] = []
    grid = mapper.grid
    assert grid is not None
    for _ in range(repeat):
        for v in views:
            t0 = time.perf_counter()
            rasterise(
                v.radial, v.pose, grid.origin, grid.resolution, mapper.fb, mapper.cfg, mapper.near
            )
            t1 = time.perf_counter()
            mapper.update(v.radial, v.pose, 0.0)
            t2 = time.perf_counter()
            raster.append(t1 - t0)
            full.append(t2 - t1)
    out = {
        "update_ms_median": 1e3 * float(np.median(full)),
        "update_ms_p90": 1e3 * float(np.percentile(full, 90)),
        "rasterise_ms_median": 1e3 * float(np.median(raster)),
        "grid_cells": int(np.prod(grid.shape)),
    }
    return out, mapper


def quality(
    cfg: Config, world: World, views: list[View], mapper: OccupancyMapper
) -> dict[str, Any]:
    """Scores of the grid of ``views`` (true poses) against the true map."""
    res = cfg.mapping.occupancy.resolution
    truth = true_occupancy(world, res, cfg.body.height)
    thin = true_occupancy(thin_walls(world), res, cfg.body.height)
    seen = SeenRaster(truth)
    for v in views:
        seen.add(v.truth, v.pose)
    grid = mapper.grid
    assert grid is not None
    out: dict[str, Any] = {}
    for name, t in (("true_map", truth), ("thin_walls", thin)):
        s = score_grid(grid, t, seen.seen)
        out[name] = {
            "precision": s.precision,
            "recall": s.recall,
            "missed_obstacles": s.missed_obstacles,
            "occupied_cells": s.occupied_cells,
            "occupied_outside": s.occupied_outside,
            "seen_obstacle_cells": s.seen_obstacle_cells,
        }
    return out


def add_args(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench grid``."""
    parser.add_argument("--world", default="reception", help="world to render (default reception)")
    parser.add_argument("--views", type=int, default=20, help="rendered views (random free poses)")
    parser.add_argument("--repeat", type=int, default=20, help="timed updates per view")
    parser.add_argument("--seed", type=int, default=0, help="seed of the poses and image noise")
    parser.add_argument("--config", default=None, help="config.yaml to use")
    parser.add_argument("--json", default=None, metavar="FILE", help="also write the figures")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print the figures; 0 when the speed bar is met, 1 otherwise."""
    overrides = dict(parse_override(s) for s in (getattr(args, "set", None) or []))
    cfg = load_config(args.config, overrides or None)
    world = load_world(args.world)
    views = rendered_views(cfg, world, max(1, args.views), args.seed)
    if not views:
        print(f"bench grid: no free pose found in world {args.world}")
        return 2
    speed, mapper = time_updates(cfg, views, max(1, args.repeat))
    scores = quality(cfg, world, views, mapper)
    h, w = mapper.grid.shape if mapper.grid is not None else (0, 0)
    print(
        f"occupancy grid benchmark: {len(views)} rendered views of {args.world}, "
        f"{args.repeat} updates each, grid {h}x{w} cells of {cfg.mapping.occupancy.resolution} m"
    )
    print(
        f"full update (grid copy included): median {speed['update_ms_median']:.3f} ms, "
        f"p90 {speed['update_ms_p90']:.3f} ms; "
        f"rasterise alone {speed['rasterise_ms_median']:.3f} ms"
    )
    for name, s in scores.items():
        print(
            f"quality vs {name}: precision {_fmt(s['precision'])}, recall {_fmt(s['recall'])}, "
            f"missed obstacles {_fmt(s['missed_obstacles'])} "
            f"({s['occupied_cells']} occupied cells, {s['occupied_outside']} outside the building, "
            f"{s['seen_obstacle_cells']} seen obstacle cells)"
        )
    ok = speed["update_ms_median"] < BAR_MS
    print(
        f"speed bar: median {speed['update_ms_median']:.3f} ms < {BAR_MS:.1f} ms: "
        + ("PASS" if ok else "FAIL")
    )
    if args.json:
        report = {"world": args.world, "views": len(views), "speed": speed, "quality": scores}
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0 if ok else 1


def _fmt(v: float | None) -> str:
    return "n/a" if v is None else f"{v:.3f}"
