"""Dense stereo -> radial map -> occupancy grid on rendered scenes, against the true map."""

from __future__ import annotations

import dataclasses
from typing import Any

import cv2
import numpy as np
import pytest

from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.core.messages import SensorFrames
from robot.mapping.occupancy import OccupancyGrid, OccupancyMapper
from robot.perception.dense_stereo import DenseStereo
from robot.perception.radial_map import RadialMapper, RayTable, compute_radial_map
from robot.runtime.grid_eval import SeenRaster, grid_in_truth_frame
from robot.sim.render import Renderer
from robot.sim.truth import true_occupancy
from robot.sim.world import World
from robot.sim.worldfile import parse_world

SURF = {"texture": "posters", "grey": 180}
START = (1.0, 4.0, 0.0)


def scene() -> World:
    """A 10 x 8 m room; ahead of the robot a low table and a person."""
    t = 0.1
    pts = [[-t / 2, -t / 2], [10 + t / 2, -t / 2], [10 + t / 2, 8 + t / 2], [-t / 2, 8 + t / 2]]
    data: dict[str, Any] = {
        "name": "scene",
        "ceiling_height": 2.6,
        "floor": {"texture": "carpet", "grey": 90},
        "ceiling": {"texture": "panels", "grey": 210},
        "start": list(START),
        "walls": [{"name": "room", "points": pts, "closed": True, "thickness": t, "surface": SURF}],
        "boxes": [
            {
                "name": "table",
                "kind": "table",
                "center": [3.2, 4.7],
                "size": [0.8, 0.8],
                "height": 0.75,
                "surface": {"texture": "wood", "grey": 120},
            }
        ],
        "groups": [
            {
                "name": "alone",
                "people": [
                    {
                        "name": "ana",
                        "position": [3.6, 3.2],
                        "skin": [224, 172, 140],
                        "shirt": [160, 30, 40],
                        "trousers": [35, 35, 45],
                    }
                ],
            }
        ],
    }
    return parse_world(data, "scene.yaml")


@pytest.fixture(scope="module")
def mapped(config: Config) -> dict[str, Any]:
    return map_scene(config)


def map_scene(config: Config) -> dict[str, Any]:
    """The grid of a few sensor sets around the start pose, with the truth to judge it."""
    world = scene()
    rig = Rig.from_config(config.rig)
    head = rig.stereo
    renderer = Renderer(world, rig, config.sim)
    stereo = DenseStereo(config.perception.dense_stereo, head)
    radial = RadialMapper(config.perception.radial_map, head, config.body.height)
    mapper = OccupancyMapper(config.mapping.occupancy, head)
    res = config.mapping.occupancy.resolution
    truth = true_occupancy(world, res, config.body.height)
    seen = SeenRaster(truth)
    rays = RayTable.from_head(head)
    exact = dataclasses.replace(config.perception.radial_map, disparity_noise=0.0)
    rng = np.random.default_rng(7)
    grid: OccupancyGrid | None = None
    for k in range(8):
        pose = SE2(START[0] + 0.05 * k, START[1], 0.02 * (k % 3 - 1))
        v = renderer.render(pose, 0.1 * k, rng)
        frames = SensorFrames(0.1 * k, v.ref, v.right, v.top, v.colour, None)
        rm = radial.update(stereo.update(frames, 0.1 * k), 0.1 * k)
        grid = mapper.update(rm, pose, 0.1 * k)
        depth = renderer.depth("ref", v.cast)
        with np.errstate(divide="ignore", invalid="ignore"):
            true_d = np.where(np.isfinite(depth), rays.fb / depth, np.nan).astype(np.float32)
        seen.add(compute_radial_map(true_d, head, exact, config.body.height, rays=rays), pose)
    assert grid is not None

    walls = true_occupancy(dataclasses.replace(world, boxes=(), people=()), res, config.body.height)

    def object_cells(**only: Any) -> np.ndarray:
        one = dataclasses.replace(world, **{"boxes": (), "people": (), **only})
        return (true_occupancy(one, res, config.body.height).cells == 100) & (walls.cells != 100)

    return {
        "grid": grid,
        "truth": truth,
        "seen": seen.seen,
        "table": object_cells(boxes=world.boxes),
        "person": object_cells(people=world.people),
        "world": world,
        "config": config,
    }


@pytest.mark.parametrize("name", ["table", "person"])
def test_obstacles_in_front_of_the_robot_are_in_the_grid(mapped: dict[str, Any], name: str) -> None:
    grid, truth = mapped["grid"], mapped["truth"]
    occ, free = grid_in_truth_frame(grid, truth)
    target = mapped[name] & mapped["seen"]
    assert target.sum() >= 8, f"the {name} must be in view"
    near_occ = cv2.dilate(occ.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    recall = (near_occ & target).sum() / target.sum()
    assert recall >= 0.9, f"{name}: {recall:.2f} of its seen cells occupied"
    assert not (free & target).any(), f"{name}: seen cells marked free"


def test_the_table_is_below_the_edge_band(mapped: dict[str, Any]) -> None:
    # Mobi's edges come from the rows around the horizon (camera height): the
    # table top lies below it, so only dense stereo can put it in the grid.
    cam_z = mapped["config"].rig.stereo.camera.position[2]
    assert mapped["world"].boxes[0].height < cam_z - 0.2


def test_grid_agrees_with_the_true_map_near_the_robot(mapped: dict[str, Any]) -> None:
    grid, truth = mapped["grid"], mapped["truth"]
    occ, free = grid_in_truth_frame(grid, truth)
    near_true = cv2.dilate((truth.cells == 100).astype(np.uint8), np.ones((3, 3), np.uint8))
    # Obstacles within 4 m of the start: the range where stereo places cells well.
    h, w = truth.shape
    rows, cols = np.mgrid[0:h, 0:w]
    xy = truth.cell_centers(rows.ravel(), cols.ravel()).reshape(h, w, 2)
    close = np.hypot(xy[..., 0] - START[0], xy[..., 1] - START[1]) < 4.0
    sel = occ & close
    assert sel.sum() > 20
    precision = (sel & near_true.astype(bool)).sum() / sel.sum()
    assert precision >= 0.8, precision  # measured 0.84: silhouette slivers 2 cells out
    # Free cells are truly free (seen floor is not an obstacle).
    assert ((truth.cells == 100) & free & close).sum() == 0
    assert (free & (truth.cells == 0)).sum() > 500


def test_same_images_same_grid(config: Config) -> None:
    world = scene()
    rig = Rig.from_config(config.rig)
    renderer = Renderer(world, rig, config.sim)
    grids = []
    for _ in range(2):
        rng = np.random.default_rng(1)
        stereo = DenseStereo(config.perception.dense_stereo, rig.stereo)
        radial = RadialMapper(config.perception.radial_map, rig.stereo, config.body.height)
        mapper = OccupancyMapper(config.mapping.occupancy, rig.stereo)
        v = renderer.render(SE2(*START), 0.0, rng)
        frames = SensorFrames(0.0, v.ref, v.right, v.top, v.colour, None)
        grids.append(
            mapper.update(radial.update(stereo.update(frames, 0.0), 0.0), SE2(*START), 0.0)
        )
    np.testing.assert_array_equal(grids[0].log_odds, grids[1].log_odds)
