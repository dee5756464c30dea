"""Adapters that put the perception and mapping stages into the pipeline.

Each adapter pulls its inputs from the sensor set, the base state and the
outputs of earlier stages, and calls the stage's ``update``. Which stages
run is decided by config.yaml (``perception.*.enabled``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robot.core.camera import Rig
from robot.core.config import Config
from robot.core.messages import BaseState, SensorFrames
from robot.mapping.free_space import (
    FreeSpace,
    FreeSpaceMapper,
    floor_band_matches,
    floor_band_row,
    low_obstacles,
)
from robot.mapping.occupancy import OccupancyGrid, OccupancyMapper
from robot.mapping.walls import CLOSED_DOOR, DOOR, OPEN_DOOR, WALL, WallMapper, WallModel
from robot.perception.dense_stereo import DenseStereo, DisparityImage
from robot.perception.edge_stereo import EdgeMatches, EdgeStereo
from robot.perception.radial_map import RadialMap, RadialMapper
from robot.perception.visual_compass import CompassTurn, FeatureCompass
from robot.planning.explore import (
    ExplorePlanner,
    ExploreStep,
    FramedGrid,
    OccupiedCells,
    wall_gaps,
)
from robot.runtime.pipeline import PipelineStage
from robot.runtime.tasks import TaskInputs, TaskOutput


def make_stages(config: Config, rig: Rig) -> list[PipelineStage]:
    """The enabled stages in data-flow order."""
    stages: list[PipelineStage] = []
    stages += edge_stages(config, rig)
    stages += dense_stages(config, rig)
    return stages


# ------------------------------------------------------------------ edges -> walls, free space


class EdgeStereoStage:
    """Sensor set -> 'matches' (EdgeMatches of the horizon line, robot frame)."""

    name = "matches"
    cameras = ("ref", "right")

    def __init__(self, stereo: EdgeStereo) -> None:
        self.stereo = stereo

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> EdgeMatches:
        return self.stereo.update(frames, frames.t)

    def reset(self) -> None:
        self.stereo.reset()


class CompassStage:
    """Sensor set and odometry -> 'compass' (CompassTurn: the feature compass's
    correction of the odometry's turn since the last set)."""

    name = "compass"
    cameras = ("ref", "right")

    def __init__(self, compass: FeatureCompass) -> None:
        self.compass = compass

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> CompassTurn:
        return self.compass.update(frames.ref, frames.right, base.odom, frames.t)

    def reset(self) -> None:
        self.compass.reset()


class WallStage:
    """'matches' at the base's odometry pose -> 'walls' (WallModel, model frame).

    The wall model also corrects the odometry from the walls: its ``pose``
    and ``correction`` (model from odometry) are what later stages and the
    exploration task use as the robot's pose.
    """

    name = "walls"
    cameras: tuple[str, ...] = ()

    def __init__(self, mapper: WallMapper) -> None:
        self.mapper = mapper

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> WallModel:
        return self.mapper.update(
            layers["matches"], base.odom, frames.t, frames.ref, compass=layers.get("compass")
        )

    def reset(self) -> None:
        self.mapper.reset()


class FreeSpaceStage:
    """'matches' at the wall model's pose -> 'free_space' (FreeSpace, model frame).

    For each of ``mapping.free_space.low_band_ranges`` it also runs the edge
    stereo on that floor band of the same images, for the low obstacles.
    """

    name = "free_space"
    cameras: tuple[str, ...] = ()

    def __init__(self, mapper: FreeSpaceMapper, config: Config, rig: Rig) -> None:
        self.mapper = mapper
        self.head = rig.stereo
        self.perception = config.perception
        ranges = config.mapping.free_space.low_band_ranges
        self.low_rows = [floor_band_row(rig.stereo, r) for r in ranges]

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> FreeSpace:
        walls: WallModel = layers["walls"]
        low = None
        if self.low_rows:
            pc = self.perception
            pts, joined = [], []
            for row in self.low_rows:
                band = floor_band_matches(
                    frames.ref, frames.right, row, pc.edges, pc.edge_stereo, self.head
                )
                p, j = low_obstacles(band, row, self.head, self.mapper.cfg)
                if p.shape[0]:
                    if pts:
                        joined.append(np.zeros(1, dtype=bool))  # bands are not joined
                    pts.append(p)
                    joined.append(j)
            if pts:
                low = (np.concatenate(pts), np.concatenate(joined))
        return self.mapper.update(layers["matches"], walls.pose, frames.t, low, odom=base.odom)

    def reset(self) -> None:
        self.mapper.reset()


def edge_stages(config: Config, rig: Rig) -> list[PipelineStage]:
    """Edge stereo -> wall model -> free space, when perception.edges.enabled."""
    if not config.perception.edges.enabled:
        return []
    head = rig.stereo
    compass: list[PipelineStage] = []
    if config.perception.visual_compass.enabled:
        compass.append(CompassStage(FeatureCompass(head, config.perception.visual_compass)))
    return [
        EdgeStereoStage(EdgeStereo(config.perception, head)),
        *compass,
        WallStage(WallMapper(config.mapping.walls, head)),
        FreeSpaceStage(
            FreeSpaceMapper(config.mapping.free_space, head, config.body.radius), config, rig
        ),
    ]


# --------------------------------------------------------------------------- dense stereo -> grid


class DenseStereoStage:
    """Sensor set -> 'disparity' (DisparityImage of the reference camera)."""

    name = "disparity"
    cameras = ("ref", "right", "top")

    def __init__(self, stereo: DenseStereo) -> None:
        self.stereo = stereo

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> DisparityImage:
        return self.stereo.update(frames, frames.t)

    def reset(self) -> None:
        self.stereo.reset()


class RadialMapStage:
    """'disparity' -> 'radial' (RadialMap, robot frame)."""

    name = "radial"
    cameras: tuple[str, ...] = ()

    def __init__(self, mapper: RadialMapper) -> None:
        self.mapper = mapper

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> RadialMap:
        return self.mapper.update(layers["disparity"], frames.t)

    def reset(self) -> None:
        self.mapper.reset()


class OccupancyStage:
    """'radial' at the robot's pose -> 'grid' (OccupancyGrid, grid frame).

    The base state handed to the pipeline was read on the tick the images
    were captured (the simulator renders them at that instant), so its
    odometry pose is the pose of the radial map. With
    ``mapping.occupancy.wall_model_pose`` and the 'walls' layer present, the
    wall model's pose (the odometry with its heading corrected by the walls)
    predicts the grid pose instead of the raw odometry; the scan matcher, when
    enabled, refines either. ``OccupancyGrid.correction`` maps odometry poses
    into the grid frame.
    """

    name = "grid"
    cameras: tuple[str, ...] = ()

    def __init__(self, mapper: OccupancyMapper, wall_model_pose: bool = False) -> None:
        self.mapper = mapper
        self.wall_model_pose = wall_model_pose

    def run(
        self, frames: SensorFrames, base: BaseState, t: float, layers: Mapping[str, Any]
    ) -> OccupancyGrid:
        walls = layers.get("walls") if self.wall_model_pose else None
        # The wall model's current correction applied to this reading's odometry
        # (its pose, when the model was updated from the same sensor set).
        reference = walls.correction @ base.odom if isinstance(walls, WallModel) else None
        return self.mapper.update(layers["radial"], base.odom, frames.t, reference)

    def reset(self) -> None:
        self.mapper.reset()


def dense_stages(config: Config, rig: Rig) -> list[PipelineStage]:
    """Dense stereo -> radial map -> occupancy grid, when perception.dense_stereo.enabled."""
    if not config.perception.dense_stereo.enabled:
        return []
    head = rig.stereo
    return [
        DenseStereoStage(DenseStereo(config.perception.dense_stereo, head)),
        RadialMapStage(RadialMapper(config.perception.radial_map, head, config.body.height)),
        OccupancyStage(
            OccupancyMapper(config.mapping.occupancy, head),
            config.mapping.occupancy.wall_model_pose,
        ),
    ]


# --------------------------------------------------------------------------- tasks on the layers


class ExploreTask:
    """The exploration planner as a runtime task ('explore').

    Reads the 'walls' layer (the robot's pose in the model frame: its
    correction applied to the current odometry; its walls and closed doors
    close the frontiers, its other doors and the doorway-wide gaps between
    the segments of a spine (``door_widths``: least and greatest width, m;
    None: no gaps) give doorway passages, which run on along an open leaf among its
    segments), the 'free_space' layer and, when present, the
    'grid' layer (its occupied cells are obstacles the planner respects,
    brought from the odometry frame into the model frame by the current
    correction). Without the edge layers it holds the robot still.
    """

    name = "explore"

    def __init__(
        self, planner: ExplorePlanner, door_widths: tuple[float, float] | None = (0.6, 1.4)
    ) -> None:
        self.planner = planner
        self.door_widths = door_widths
        self.last: ExploreStep | None = None
        """The planner's newest step (goal, path, frontiers) for display."""
        self._segments: tuple[WallModel, tuple[NDArray[np.float64], ...]] | None = None

    def update(self, inputs: TaskInputs) -> TaskOutput:
        walls = inputs.layers.get("walls")
        free = inputs.layers.get("free_space")
        grid = inputs.layers.get("grid")
        pose = walls.correction @ inputs.base.odom if isinstance(walls, WallModel) else None
        obstacles: list[OccupiedCells] = []
        if isinstance(grid, OccupancyGrid):
            # Both frames start at the odometry frame: grid -> odometry -> model
            # with the current corrections (right for what was mapped recently,
            # which is what matters near the robot).
            to_model = (
                walls.correction @ grid.correction.inverse()
                if isinstance(walls, WallModel)
                else grid.correction.inverse()
            )
            obstacles.append(FramedGrid(grid.occupied, grid.origin, grid.resolution, to_model))
        closed = doorways = leaves = None
        if isinstance(walls, WallModel):
            if self._segments is None or self._segments[0] is not walls:
                self._segments = (walls, self._wall_segments(walls))
            closed, doorways, leaves = self._segments[1]
        step = self.planner.update(
            inputs.t,
            pose,
            free if isinstance(free, FreeSpace) else None,
            obstacles,
            bumped=inputs.base.bumpers.any,
            ready=isinstance(walls, WallModel) and walls.main_direction is not None,
            closed=closed,
            doorways=doorways,
            leaves=leaves,
        )
        self.last = step
        return TaskOutput(step.command, step.status, step.done, display=step)

    def _wall_segments(self, walls: WallModel) -> tuple[NDArray[np.float64], ...]:
        """The planner's (closed, doorways, leaves) segments (K, 2, 2) of ``walls``."""
        # Any segment may be an open leaf at a jamb (the planner checks).
        leaves = np.stack([walls.segment_start, walls.segment_end], axis=1)
        solid = np.isin(walls.segment_kind, (WALL, CLOSED_DOOR))
        closed = np.stack([walls.segment_start[solid], walls.segment_end[solid]], axis=1)
        maybe_open = np.isin(walls.segment_kind, (OPEN_DOOR, DOOR))
        doorways = np.stack(
            [walls.segment_start[maybe_open], walls.segment_end[maybe_open]], axis=1
        )
        if self.door_widths is not None:
            # Doorway-wide gaps between the segments of a spine are doorways
            # by their geometry, found or not by the door rules.
            on = walls.segment_spine >= 0
            gaps = wall_gaps(
                walls.segment_start[on],
                walls.segment_end[on],
                walls.segment_spine[on],
                *self.door_widths,
            )
            doorways = np.concatenate([doorways, gaps])
        return closed, doorways, leaves


def explore_task(config: Config, rng: np.random.Generator) -> ExploreTask:
    """A fresh exploration task (the planner's random choices drawn from ``rng``)."""
    planner = ExplorePlanner(
        config.planning.explore,
        config.limits,
        config.body.radius,
        rng,
        mark_radius=config.mapping.free_space.carve_radius,
    )
    walls = config.mapping.walls
    widths = (walls.door_min_width, walls.door_max_width)
    return ExploreTask(planner, widths if config.planning.explore.wall_gap_doorways else None)
