"""The dense stereo -> radial map -> occupancy grid adapters of the pipeline."""

from __future__ import annotations

import dataclasses

import numpy as np

from robot.core.camera import Rig
from robot.core.config import Config, load_config
from robot.core.geometry import SE2
from robot.core.messages import BaseState, SensorFrames
from robot.mapping.occupancy import OccupancyGrid
from robot.perception.dense_stereo import DisparityImage
from robot.perception.radial_map import RadialMap
from robot.runtime.pipeline import Pipeline
from robot.runtime.stages import dense_stages, make_stages
from robot.sim.render import Renderer
from robot.sim.worldfile import load_world
from tests.runtime.support import base_state


def base_at(pose: SE2, t: float) -> BaseState:
    return base_state(t, pose)


def test_dense_stages_run_in_order_and_use_the_odometry_pose(config: Config) -> None:
    rig = Rig.from_config(config.rig)
    stages = dense_stages(config, rig)
    assert [s.name for s in stages] == ["disparity", "radial", "grid"]
    assert [s.name for s in make_stages(config, rig)][-3:] == ["disparity", "radial", "grid"]
    world = load_world("reception")
    views = Renderer(world, rig, config.sim).render(world.start, 0.0, np.random.default_rng(0))
    frames = SensorFrames(0.0, views.ref, views.right, views.top, views.colour, None)
    pipeline = Pipeline(stages)
    odom = SE2(1.0, -2.0, 0.5)
    layers = pipeline.update(frames, base_at(odom, 0.0), 0.0)
    assert isinstance(layers["disparity"], DisparityImage)
    assert isinstance(layers["radial"], RadialMap)
    grid = layers["grid"]
    assert isinstance(grid, OccupancyGrid) and grid.updates == 1
    # The reading lies in front of the odometry pose (its +x axis at 0.5 rad).
    rows, cols = np.nonzero(grid.free)
    xy = np.stack(
        [
            grid.origin[0] + (cols + 0.5) * grid.resolution,
            grid.origin[1] + (rows + 0.5) * grid.resolution,
        ],
        axis=-1,
    )
    local = odom.apply_inverse(xy)
    assert np.all(local[:, 0] > 0.5)
    pipeline.reset()
    again = pipeline.update(frames, base_at(odom, 0.0), 0.0)["grid"]
    assert again.updates == 1
    np.testing.assert_array_equal(again.log_odds, grid.log_odds)


def test_no_dense_stages_when_disabled() -> None:
    cfg = load_config(overrides={"perception.dense_stereo.enabled": False})
    rig = Rig.from_config(cfg.rig)
    assert dense_stages(cfg, rig) == []
    names = [s.name for s in make_stages(cfg, rig)]
    assert not {"disparity", "radial", "grid"} & set(names)
    assert dataclasses.is_dataclass(cfg)
