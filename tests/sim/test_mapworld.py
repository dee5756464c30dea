"""ROS map_server maps as simulator worlds (robot/sim/mapworld.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robot.core.config import Config
from robot.core.errors import InputError, MapError, WorldError
from robot.core.geometry import SE2
from robot.core.gridmap import GridMap, save_ros_map
from robot.sim.body import SimBody
from robot.sim.mapworld import load_map_world, most_clearance_pose
from robot.sim.truth import floor_area, reachable_floor
from robot.sim.worldfile import load_world


def synthetic_map(tmp_path: Path) -> Path:
    """A 4 x 3 m free room (walls one cell thick) with a 1 x 1 m pillar block off-centre,
    inside an unknown margin, saved like map_saver does."""
    cells = np.full((100, 120), -1, dtype=np.int8)  # 6 x 5 m at 0.05, unknown
    cells[20:80, 20:100] = 100  # walls: y 1..4, x 1..5
    cells[21:79, 21:99] = 0  # free floor inside
    cells[40:60, 30:50] = 100  # a block x 1.5..2.5, y 2..3
    grid = GridMap(cells, 0.05, (-1.0, -2.0, 0.0))
    return save_ros_map(grid, tmp_path, "room")


def test_map_loads_as_world_with_solid_cells(tmp_path: Path) -> None:
    path = synthetic_map(tmp_path)
    world = load_world(str(path))  # load_world hands map.yaml files to mapworld
    assert world.name == "room" and world.source == str(path) and not world.walls
    assert world.solid is not None and world.solid.shape == (100, 120)
    assert set(np.unique(world.solid.cells)) == {0, 100}
    # Free cells are floor; occupied and unknown cells are solid.
    assert world.solid.cells[50, 80] == 0  # inside the room
    assert world.solid.cells[50, 40] == 100  # the block
    assert world.solid.cells[5, 5] == 100  # unknown margin
    assert np.count_nonzero(world.solid.cells == 0) == 58 * 78 - 20 * 20


def test_start_is_the_free_cell_with_the_most_clearance(tmp_path: Path, config: Config) -> None:
    world = load_world(str(synthetic_map(tmp_path)))
    # Free floor x 0.05..3.95, y -0.95..1.95; the block x 0.5..1.5, y 0..1. The widest
    # spot is the strip right of the block: 2.45 m wide, centred at x = 2.725.
    s = world.start
    assert s.x == pytest.approx(2.725, abs=0.03)
    assert -0.95 + 1.2 <= s.y <= 1.95 - 1.2
    body = SimBody(world, config.body)
    clear = body.clearance((s.x, s.y))
    assert clear >= 1.2
    # No other free cell centre has more clearance (checked on a coarse sample).
    rows, cols = np.nonzero(world.solid.cells[::3, ::3] == 0)
    pts = world.solid.cell_centers(rows * 3, cols * 3)
    assert body.obstacles.clearance(pts).max() <= clear + 0.05


def test_given_start_is_checked(tmp_path: Path) -> None:
    path = synthetic_map(tmp_path)
    world = load_map_world(path, SE2(3.0, 0.5, math.pi / 2))
    assert world.start == SE2(3.0, 0.5, math.pi / 2)
    with pytest.raises(WorldError, match=r"room\.yaml: start: \(0\.9, 0\.5\) lies on a solid cell"):
        load_map_world(path, SE2(0.9, 0.5, 0.0))
    with pytest.raises(WorldError, match=r"room\.yaml: start: .* lies outside the map"):
        load_world(str(path), start=SE2(50.0, 0.0, 0.0))


def test_robot_collides_with_map_cells(tmp_path: Path, config: Config) -> None:
    world = load_world(str(synthetic_map(tmp_path)))
    block_right = -1.0 + 50 * 0.05
    body = SimBody(world, config.body, SE2(2.5, 0.5, math.pi))  # facing the block (-x)
    c = body.step(0.3, 0.3, 20.0)
    assert c.blocked and c.bump_left and c.bump_right and c.obstacle == "solid cells"
    assert body.pose.x == pytest.approx(block_right + config.body.radius, abs=1e-6)


def test_missing_and_broken_images(tmp_path: Path) -> None:
    meta = "image: {img}\nresolution: 0.05\norigin: [0, 0, 0]\nnegate: 0\n"
    missing = tmp_path / "missing.yaml"
    missing.write_text(meta.format(img="nothere.pgm"))
    with pytest.raises(InputError, match=r"missing\.yaml: image: image file not found"):
        load_world(str(missing))
    (tmp_path / "broken.pgm").write_bytes(b"P5 not really an image")
    broken = tmp_path / "broken.yaml"
    broken.write_text(meta.format(img="broken.pgm"))
    with pytest.raises(MapError, match=r"broken\.pgm: cannot decode the map image"):
        load_world(str(broken))


def test_a_map_without_free_cells(tmp_path: Path) -> None:
    path = save_ros_map(GridMap(np.full((10, 10), 100, dtype=np.int8), 0.05), tmp_path, "full")
    with pytest.raises(WorldError, match=r"full\.yaml: the map has no free cells"):
        load_world(str(path))


def test_most_clearance_pose_counts_the_map_edge_as_solid() -> None:
    cells = np.zeros((10, 30), dtype=np.int8)  # all free: the edge is the only wall
    pose = most_clearance_pose(GridMap(cells, 0.1, (0.0, 0.0, 0.0)))
    assert pose.y == pytest.approx(0.45, abs=0.051) and 0.4 < pose.x < 2.6


# --------------------------------------------------------------------------- real maps


@pytest.mark.data
@pytest.mark.parametrize(
    ("rel", "shape", "min_area"),
    [
        ("maps/willow/willow-full-0.05.yaml", (945, 1165), 500.0),
        ("maps/nagoya_sspl/nagoyaSSPL.yaml", (704, 960), 50.0),
    ],
)
def test_real_maps_load_and_drive(
    shared_data: Path, config: Config, rel: str, shape: tuple[int, int], min_area: float
) -> None:
    world = load_world(str(shared_data / rel))
    assert world.solid is not None and world.solid.shape == shape
    body = SimBody(world, config.body)
    assert body.clearance((world.start.x, world.start.y)) > 1.0
    for _ in range(200):  # 2 s forward: drives or stops at a wall, never inside one
        body.step(0.3, 0.3, 0.01)
        assert body.clearance((body.pose.x, body.pose.y)) >= config.body.radius - 1e-6
    floor = reachable_floor(world, config.body.radius, world.solid.resolution)
    free = np.count_nonzero(world.solid.cells == 0) * world.solid.resolution**2
    assert min_area < floor_area(floor) < free
