"""The 'explore' task headless: a short seeded exploration of the hallway, and determinism."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from robot.core.config import load_config
from robot.core.geometry import SE2
from robot.core.messages import VelocityCommand
from robot.mapping.walls import CLOSED_DOOR, OPEN_DOOR, WALL, WallModel
from robot.planning.explore import ExploreStep
from robot.runtime.build import build
from robot.runtime.headless import comparable, run_headless
from robot.runtime.stages import ExploreTask
from robot.runtime.tasks import TaskInputs
from tests.runtime.support import base_state

REPORT_KEYS = (
    "explored_area_m2",
    "coverage",
    "time_to_coverage_80_s",
    "free_space_false_m2",
    "distance_m",
    "collisions",
    "edge_match_precision",
    "matches_per_frame",
    "spine_error_cm_median",
    "door_precision",
    "door_recall",
)


def _config(**extra: object):
    overrides = {
        "sim.world": "hallway",
        "sim.seed": 1,
        "perception.dense_stereo.enabled": False,
        "perception.visual_compass.enabled": False,  # the edge pipeline only, as bench explore
        # A quarter turn to look around, so the short run gets going.
        "planning.explore.initial_scan_deg": 90.0,
        **extra,
    }
    return load_config(overrides=overrides)


def test_explore_is_registered_with_the_edge_pipeline() -> None:
    assembly = build(_config())
    try:
        assert "explore" in assembly.robot.task_names
        assert {"matches", "walls", "free_space"} <= set(assembly.robot.pipeline.stage_names)
        assert isinstance(assembly.robot._task_factories["explore"](), ExploreTask)
    finally:
        assembly.close()
    without = build(_config(**{"perception.edges.enabled": False}))
    try:
        assert "explore" not in without.robot.task_names
    finally:
        without.close()


def test_short_exploration_moves_without_collision_and_coverage_grows() -> None:
    result = run_headless(_config(), task="explore", duration=60.0)
    r = result.report
    for key in REPORT_KEYS:
        assert key in r, key
    json.dumps(r)
    assert r["collisions"] == 0
    assert r["distance_m"] > 1.0
    curve = np.array(r["coverage_curve"])
    assert curve.shape[0] > 10
    assert curve[-1, 1] > curve[0, 1] + 0.03, curve[[0, -1]]
    assert 0.0 < r["coverage"] <= 1.0
    # Free space is claimed only as far as the floor bands verify (max_range).
    assert r["explored_area_m2"] > 12.0
    assert r["edge_match_precision"] >= 0.9
    assert r["matches_per_frame"] > 5
    assert r["free_space_false_m2"] < 1.0
    assert r["model_pose_error_m"] < 0.2
    # Over the run: the median no larger than the largest, the end among them.
    assert 0.0 <= r["model_pose_error_m_median"] <= r["model_pose_error_m_max"] < 0.2
    assert r["model_pose_error_m"] <= r["model_pose_error_m_max"] + 0.05
    assert 0.0 <= r["model_heading_error_deg_max"] < 5.0


def test_a_create2_sized_body_explores_too() -> None:
    # The Create 2's own 34 cm footprint (config.yaml has Mobi's 65 cm): its
    # cameras sit near the rim, and after its first look around it still
    # finds floor beside it to move into.
    cfg = _config(**{"body.radius": 0.17, "planning.explore.initial_scan_deg": 360.0})
    r = run_headless(cfg, task="explore", duration=50.0).report
    assert r["collisions"] == 0
    assert r["distance_m"] > 1.0


def test_same_seed_same_report() -> None:
    a = run_headless(_config(), task="explore", duration=15.0).report
    b = run_headless(_config(), task="explore", duration=15.0).report
    assert comparable(a) == comparable(b)
    c = run_headless(_config(**{"sim.seed": 2}), task="explore", duration=15.0).report
    assert comparable(c) != comparable(a)


@pytest.mark.parametrize("task", ["drive"])
def test_other_tasks_still_get_the_edge_report(task: str) -> None:
    r = run_headless(_config(), task=task, duration=5.0).report
    assert "coverage" in r and "edge_match_precision" in r


class _Recorder:
    """Stands in for the planner: records the doorways it is given."""

    def __init__(self) -> None:
        self.doorways: np.ndarray | None = None

    def update(self, t, pose, free, obstacles, **kw):  # type: ignore[no-untyped-def]
        self.doorways = kw["doorways"]
        none = np.zeros((0, 2))
        return ExploreStep(VelocityCommand(0.0, 0.0), "plan", "", False, None, None, none, none)


def test_the_task_hands_wall_gaps_and_open_doors_to_the_planner() -> None:
    """Two wall segments of a spine 0.9 m apart (a doorway the door rules
    missed) and an open door on another spine both reach the planner as
    doorways; a closed door filling a gap is no doorway."""
    walls = WallModel(
        t=0.0,
        pose=SE2(),
        correction=SE2(),
        position_sigma=0.0,
        heading_sigma=0.0,
        localised_points=0,
        main_direction=0.0,
        spine_direction=np.zeros(2),
        spine_offset=np.array([3.0, 0.0]),
        spine_sigma=np.full(2, 0.01),
        spine_extent=np.array([[0.0, 5.0], [0.0, 5.0]]),
        spine_support=np.full(2, 5.0),
        spine_side=np.ones(2, np.int8),
        segment_start=np.array([[0.0, 3.0], [2.9, 3.0], [0.0, 0.0], [2.0, 0.0], [3.0, 0.0]]),
        segment_end=np.array([[2.0, 3.0], [5.0, 3.0], [2.0, 0.0], [3.0, 0.0], [5.0, 0.0]]),
        segment_kind=np.array([WALL, WALL, WALL, CLOSED_DOOR, WALL], np.int8),
        segment_spine=np.array([0, 0, 1, 1, 1]),
        segment_observations=np.full(5, 3, np.int32),
        view_walls=np.zeros((0, 2, 2)),
    )
    recorder = _Recorder()
    task = ExploreTask(recorder, (0.6, 1.4))  # type: ignore[arg-type]
    task.update(TaskInputs(0.0, base_state(), {"walls": walls}))
    assert recorder.doorways is not None
    np.testing.assert_allclose(recorder.doorways, [[[2.0, 3.0], [2.9, 3.0]]])
    opened = dataclasses.replace(
        walls, segment_kind=np.array([WALL, WALL, WALL, OPEN_DOOR, WALL], np.int8)
    )
    task.update(TaskInputs(0.0, base_state(), {"walls": opened}))
    np.testing.assert_allclose(
        recorder.doorways, [[[2.0, 0.0], [3.0, 0.0]], [[2.0, 3.0], [2.9, 3.0]]]
    )
