"""The door-entry bench's cases: where the robot starts in front of each doorway."""

from __future__ import annotations

import math

import numpy as np

from robot.bench.doors import door_cases
from robot.core.config import Config
from robot.sim.worldfile import load_world


def test_cases_face_every_open_doorway_from_where_the_robot_fits(config: Config) -> None:
    """Office: a start 1.2 m in front of each open doorway's middle, facing it,
    on each side with room for the robot; the corridor side is 'outside'
    (the world's start lies there); closed doors give no case."""
    world = load_world("office")
    cases = door_cases(world, config.body.radius, config.body.height, 1.2)
    open_doors = {d.name for d in world.doors if d.is_open}
    assert {c.door for c in cases} == open_doors
    for c in cases:
        x, y, heading = c.start
        to_door = c.middle - np.array([x, y])
        assert (
            np.linalg.norm(to_door) == np.float64(1.2) or abs(np.linalg.norm(to_door) - 1.2) < 1e-9
        )
        assert (
            abs(
                math.remainder(
                    math.atan2(to_door[1], to_door[0]) - math.radians(heading), 2 * math.pi
                )
            )
            < 1e-9
        )
        np.testing.assert_allclose(c.normal, -to_door / 1.2, atol=1e-9)
    # The corridor doors of the office (y 8.5 and 10.5) are entered from the corridor.
    outside = {(c.door, c.outside) for c in cases if c.door in ("d_sw1", "d_nw1")}
    assert outside == {("d_sw1", True), ("d_sw1", False), ("d_nw1", True), ("d_nw1", False)}
    for c in cases:
        if c.door in ("d_sw1", "d_nw1") and c.outside:
            assert 8.5 < c.start[1] < 10.5
