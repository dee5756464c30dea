"""The exploration evaluator's measures on constructed inputs."""

from __future__ import annotations

import numpy as np
import pytest

from robot.bench.edges import correct_matches as bench_correct
from robot.core.camera import TrinocularHead
from robot.core.config import Config
from robot.core.geometry import SE2
from robot.mapping.free_space import FREE, SEEN, FreeSpace
from robot.mapping.walls import CLOSED_DOOR, WallModel
from robot.runtime.explore_eval import _lookup, correct_matches, match_points, spine_errors
from robot.sim.truth import TrueWall
from tests.mapping.support import make_matches


def test_match_points_one_to_one_within_tolerance() -> None:
    found = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 5.0]])
    true = np.array([[0.05, 0.0], [10.0, 0.0]])
    pairs = match_points(found, true, 0.3)
    assert len(pairs) == 1 and pairs[0][1] == 0
    assert match_points(np.zeros((0, 2)), true, 0.3) == []


def test_correct_matches_agrees_with_the_benchmark(config: Config) -> None:
    head = TrinocularHead.from_config(config.rig)
    m = make_matches(head, np.array([[3.0, 0.5], [4.0, -0.5], [2.0, 0.2]]))
    depth = np.full((10, head.intrinsics.width), 3.0 - head.reference.mount.x)
    a = correct_matches(m, depth, head)
    b = bench_correct(m, depth, head)
    np.testing.assert_array_equal(a, b)
    assert a.tolist().count(True) >= 1


def _walls(direction: float, offset: float, extent: tuple[float, float]) -> WallModel:
    return WallModel(
        t=0.0,
        pose=SE2(),
        correction=SE2(),
        position_sigma=0.0,
        heading_sigma=0.0,
        localised_points=0,
        main_direction=direction,
        spine_direction=np.array([direction]),
        spine_offset=np.array([offset]),
        spine_sigma=np.array([0.01]),
        spine_extent=np.array([extent]),
        spine_support=np.array([5.0]),
        spine_side=np.array([1], np.int8),
        segment_start=np.array([[1.0, 2.4]]),
        segment_end=np.array([[2.0, 2.4]]),
        segment_kind=np.array([CLOSED_DOOR], np.int8),
        segment_spine=np.array([0]),
        segment_observations=np.array([3], np.int32),
        view_walls=np.zeros((0, 2, 2)),
    )


def test_spine_errors_against_true_walls() -> None:
    true = [TrueWall("n", 0, (0.0, 2.4), (10.0, 2.4), 2.7)]
    # A spine along x at y = 2.43 over x 1..5: 3 cm off.
    assert spine_errors(_walls(0.0, 2.43, (1.0, 5.0)), true)[0] == pytest.approx(0.03, abs=1e-6)
    # Beyond the wall's extent there is nothing to compare with: capped.
    assert spine_errors(_walls(0.0, 2.43, (20.0, 25.0)), true)[0] == pytest.approx(1.0)
    # Perpendicular spines are not compared with it.
    assert spine_errors(_walls(np.pi / 2, -3.0, (0.0, 2.0)), true)[0] == pytest.approx(1.0)
    centres, kinds = _walls(0.0, 2.4, (1.0, 5.0)).doors()
    np.testing.assert_allclose(centres, [[1.5, 2.4]])
    assert kinds.tolist() == [CLOSED_DOOR]


def test_lookup_reads_the_model_frame_as_the_world() -> None:
    cells = np.zeros((10, 10), np.uint8)
    cells[2, 3] = FREE | SEEN
    fs = FreeSpace(0.0, np.zeros((0, 2)), cells, (1.0, 2.0), 0.5, SE2(), 0.0)
    pts = np.array([[1.0 + 3.25 * 0.5 + 0.0, 2.0 + 2.5 * 0.5], [0.0, 0.0], [100.0, 100.0]])
    assert _lookup(fs, pts).tolist() == [True, False, False]
