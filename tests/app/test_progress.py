"""Exploration progress: explored area and coverage of the reachable floor."""

from __future__ import annotations

import numpy as np
import pytest

from app.progress import ExploreProgress, Progress
from robot.core.geometry import SE2
from robot.mapping.free_space import FreeSpace
from robot.sim import truth
from tests.app import messages as msg
from tests.app.support import small_world

RES = 0.05


def free_box(x0: float, y0: float, x1: float, y1: float) -> FreeSpace:
    """Merged free space over [x0, x1) x [y0, y1) of the model frame, m."""
    origin = (-20.0, -20.0)
    c0, c1 = round((x0 - origin[0]) / RES), round((x1 - origin[0]) / RES)
    r0, r1 = round((y0 - origin[1]) / RES), round((y1 - origin[1]) / RES)
    return msg.free_space((r0, c0, r1, c1), shape=(800, 800), origin=origin, resolution=RES)


@pytest.fixture(scope="module")
def progress(config) -> ExploreProgress:
    return ExploreProgress(small_world(), config.body.radius, RES, config.body.height)


def test_coverage_is_the_reachable_floor_inside_the_free_space(progress, config) -> None:
    world = small_world()
    reach = truth.reachable_floor(world, config.body.radius, RES, config.body.height)
    assert progress.reachable_m2 == pytest.approx(truth.floor_area(reach), rel=1e-6)
    everything = free_box(-19.0, -19.0, 19.0, 19.0)
    assert progress.measure(everything, SE2()).coverage == pytest.approx(1.0)
    # The left room (x < 5 m in the world): its share of the reachable floor.
    i, j = np.nonzero(np.asarray(reach.cells) == 0)
    x = reach.origin[0] + (j + 0.5) * RES
    expected = float(np.mean(x < 5.0))
    left = free_box(-19.0, -19.0, 5.0, 19.0)
    p = progress.measure(left, SE2())
    assert p.coverage == pytest.approx(expected, abs=1e-9)
    assert 0.3 < expected < 0.8
    assert p.area_m2 == pytest.approx(left.area_m2)


def test_coverage_reads_the_free_space_in_the_model_frame(progress) -> None:
    # The robot's odometry started at (2, 3): the world's x = 5 is the model's x = 3.
    start = SE2(2.0, 3.0, 0.0)
    in_model = free_box(-19.0, -19.0, 3.0, 19.0)
    in_world = free_box(-19.0, -19.0, 5.0, 19.0)
    a = progress.measure(in_model, start).coverage
    b = progress.measure(in_world, SE2()).coverage
    assert a == pytest.approx(b, abs=1e-9)


def test_a_measurement_is_made_once_per_free_space(progress) -> None:
    fs = free_box(0.0, 0.0, 2.0, 2.0)
    first = progress.measure(fs, SE2())
    assert progress.measure(fs, SE2()) is first
    assert progress.measure(fs, SE2(0.5, 0.0, 0.0)) is not first


def test_hardware_shows_the_area_only(config) -> None:
    hw = ExploreProgress(None, config.body.radius, RES, config.body.height)
    p = hw.measure(free_box(0.0, 0.0, 2.0, 1.0), SE2())
    assert p.coverage is None and p.reachable_m2 is None
    assert p.text() == "2.0 m² explored"
    text = Progress(12.34, 0.4567, 250.0).text()
    assert "12.3 m² explored" in text and "coverage 45.7 %" in text and "250 m²" in text
