"""Ground truth for evaluation (robot/sim/truth.py)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from robot.core.geometry import SE2, points_in_polygon
from robot.core.gridmap import GridMap
from robot.sim.body import Obstacles
from robot.sim.truth import (
    floor_area,
    raster_frame,
    reachable_centres,
    reachable_floor,
    true_doors,
    true_occupancy,
    true_walls,
)
from robot.sim.world import World
from robot.sim.worldfile import load_world, parse_world

SURF = {"texture": "posters", "grey": 180}


def room(w: float, h: float, dx: float = 0.0, dy: float = 0.0, **extra: Any) -> World:
    """A room whose inner wall faces are x = dx..dx+w, y = dy..dy+h (walls 0.1 m thick)."""
    t = 0.1
    pts = [
        [dx - t / 2, dy - t / 2],
        [dx + w + t / 2, dy - t / 2],
        [dx + w + t / 2, dy + h + t / 2],
        [dx - t / 2, dy + h + t / 2],
    ]
    data: dict[str, Any] = {
        "name": "room",
        "ceiling_height": 2.5,
        "floor": {"texture": "tiles", "grey": 120},
        "ceiling": {"texture": "panels", "grey": 200},
        "start": [dx + 0.5, dy + 0.5, 0.0],
        "walls": [
            {"name": "outer", "points": pts, "closed": True, "thickness": t, "surface": SURF}
        ],
    }
    data.update(extra)
    return parse_world(data, "room.yaml")


def cell_of(grid: GridMap, x: float, y: float) -> int:
    r, c = grid.world_to_cell(np.array([[x, y]]))
    return int(grid.cells[r[0], c[0]])


# --------------------------------------------------------------------------- occupancy


def test_occupancy_of_a_known_box_at_known_cells() -> None:
    box = {"name": "b", "kind": "table", "height": 0.75, "surface": SURF}
    world = room(
        4.0,
        3.0,
        boxes=[
            {**box, "name": "aligned", "center": [2.0, 1.0], "size": [0.4, 0.2]},
            {**box, "name": "offset", "center": [2.03, 2.0], "size": [0.5, 0.3]},
        ],
    )
    occ = true_occupancy(world, 0.1, 1.0)
    assert occ.origin[:2] == pytest.approx((-0.3, -0.3))
    xy = occ.cell_centers(*np.nonzero(occ.cells == 100))
    inner = (xy[:, 0] > 0.1) & (xy[:, 0] < 3.9) & (xy[:, 1] > 0.1) & (xy[:, 1] < 2.9)
    got = {(round(x, 2), round(y, 2)) for x, y in xy[inner]}
    # aligned: x 1.8..2.2, y 0.9..1.1 -> exactly 4 x 2 cells; offset: x 1.78..2.28,
    # y 1.85..2.15 -> 6 x 4 cells (every cell with a common area).
    want = {
        (round(1.85 + 0.1 * i, 2), round(0.95 + 0.1 * j, 2)) for i in range(4) for j in range(2)
    }
    want |= {
        (round(1.75 + 0.1 * i, 2), round(1.85 + 0.1 * j, 2)) for i in range(6) for j in range(4)
    }
    assert got == want


def test_occupancy_of_rotated_box_and_pillar_matches_sampling() -> None:
    world = room(
        4.0,
        3.0,
        boxes=[
            {
                "name": "r",
                "kind": "table",
                "center": [1.3, 1.5],
                "size": [0.9, 0.5],
                "yaw_deg": 37,
                "height": 0.75,
                "surface": SURF,
            }
        ],
        pillars=[{"name": "p", "center": [3.0, 1.5], "radius": 0.33, "surface": SURF}],
    )
    res = 0.05
    occ = true_occupancy(world, res, 1.0)
    rows, cols = np.mgrid[0 : occ.shape[0], 0 : occ.shape[1]]
    centres = occ.cell_centers(rows.ravel(), cols.ravel())
    # Dense samples inside each cell: any sample in a shape => the cell overlaps it.
    k = 10
    offs = ((np.arange(k) + 0.5) / k - 0.5) * res
    sub = (centres[:, None, None, :] + np.stack(np.meshgrid(offs, offs), -1)[None]).reshape(-1, 2)
    in_box = points_in_polygon(sub, world.boxes[0].corners())
    in_pillar = np.linalg.norm(sub - np.array([3.0, 1.5]), axis=1) < 0.33
    sampled = (in_box | in_pillar).reshape(len(centres), -1).any(axis=1)
    exact = occ.cells.ravel() == 100
    region = (
        (centres[:, 0] > 0.4)
        & (centres[:, 0] < 3.6)
        & (centres[:, 1] > 0.4)
        & (centres[:, 1] < 2.6)
    )
    assert np.all(exact[region & sampled])  # every sampled overlap is marked
    # ...and every marked cell really overlaps (within the corner slivers sampling misses).
    obstacles = Obstacles.from_world(world)
    extra = region & exact & ~sampled
    assert np.all(obstacles.clearance(centres[extra]) < res / math.sqrt(2))
    assert np.count_nonzero(extra) <= 8


def test_outside_is_unknown_inside_is_free() -> None:
    occ = true_occupancy(room(4.0, 3.0), 0.05, 1.0)
    assert cell_of(occ, 2.0, 1.5) == 0
    assert cell_of(occ, -0.12, 1.5) == -1  # in the margin outside the wall
    assert cell_of(occ, -0.02, 1.5) == 100  # the wall itself
    assert set(np.unique(occ.cells)) == {-1, 0, 100}


def test_lintels_count_only_when_the_band_reaches_them() -> None:
    walls = [
        {
            "name": "outer",
            "points": [[0, 0], [8, 0], [8, 4], [0, 4]],
            "closed": True,
            "thickness": 0.1,
            "surface": SURF,
        },
        {
            "name": "mid",
            "points": [[4, 0], [4, 4]],
            "thickness": 0.1,
            "surface": SURF,
            "height": 2.5,
        },
    ]
    doors = [
        {
            "name": "d",
            "wall": "mid",
            "offset": 1.0,
            "width": 1.0,
            "height": 2.0,
            "open_deg": -90,
            "hinge": "start",
            "surface": {"texture": "door", "grey": 70},
        }
    ]
    world = parse_world(
        {
            "name": "two",
            "ceiling_height": 2.5,
            "floor": {"texture": "tiles", "grey": 120},
            "ceiling": {"texture": "panels", "grey": 200},
            "start": [1, 1, 0],
            "walls": walls,
            "doors": doors,
        },
        "two.yaml",
    )
    low = true_occupancy(world, 0.05, 1.35)
    high = true_occupancy(world, 0.05, 2.2)
    assert cell_of(low, 4.0, 1.5) == 0 and cell_of(high, 4.0, 1.5) == 100  # in the doorway
    assert cell_of(low, 4.5, 1.0) == 100  # the open leaf stands at y = 1.0, x 4..5
    assert cell_of(low, 4.0, 2.5) == 100  # the wall beside the door
    # The robot fits under the lintel unless it is taller than the door.
    assert cell_of(reachable_centres(world, 0.3, 0.05, body_height=1.35), 6.0, 2.0) == 0
    assert cell_of(reachable_centres(world, 0.3, 0.05, body_height=2.1), 6.0, 2.0) == 100


def test_people_can_be_left_out() -> None:
    people = {
        "name": "g",
        "people": [
            {
                "name": "a",
                "position": [2.0, 1.5],
                "skin": [200, 150, 120],
                "shirt": [10, 10, 10],
                "trousers": [10, 10, 10],
            }
        ],
    }
    world = room(4.0, 3.0, groups=[people])
    assert cell_of(true_occupancy(world, 0.05, 1.0), 2.0, 1.5) == 100
    assert cell_of(true_occupancy(world, 0.05, 1.0, people=False), 2.0, 1.5) == 0


# --------------------------------------------------------------------------- reachability


@pytest.mark.parametrize(
    ("w", "h", "dx", "dy", "res"),
    [
        (4.0, 3.0, 0.0, 0.0, 0.05),
        (4.0, 3.0, 0.013, 0.031, 0.05),
        (5.3, 2.2, 0.21, 0.07, 0.05),
        (4.0, 3.0, 0.0, 0.0, 0.02),
        (3.1, 2.7, 0.007, 0.013, 0.02),
    ],
)
def test_reachable_area_of_a_rectangular_room_is_analytic(
    w: float, h: float, dx: float, dy: float, res: float
) -> None:
    r = 0.325
    floor = reachable_floor(room(w, h, dx, dy), r, res)
    exact = w * h - (4.0 - math.pi) * r * r  # the rectangle minus its four rounded corners
    # Within a cell along the boundary: less than half a cell's width on average.
    assert abs(floor_area(floor) - exact) <= 0.5 * 2 * (w + h) * res
    # Pointwise: cells well inside the analytic shape are floor, cells outside are not.
    xy = floor.cell_centers(*np.nonzero(np.ones(floor.shape, dtype=bool)))
    u, v = xy[:, 0] - dx, xy[:, 1] - dy
    cx = np.clip(u, r, w - r)
    cy = np.clip(v, r, h - r)
    d = np.hypot(u - cx, v - cy)  # distance to the reachable centres' rectangle
    is_floor = floor.cells.ravel() == 0
    assert np.all(is_floor[d <= r - res])
    assert not np.any(is_floor[d >= r + res])


def test_a_doorway_narrower_than_the_robot_closes_the_other_room() -> None:
    def two_rooms(width: float) -> World:
        walls = [
            {
                "name": "outer",
                "points": [[0, 0], [8, 0], [8, 4], [0, 4]],
                "closed": True,
                "thickness": 0.1,
                "surface": SURF,
            },
            {"name": "mid", "points": [[4, 0], [4, 4]], "thickness": 0.1, "surface": SURF},
        ]
        doors = [
            {
                "name": "d",
                "wall": "mid",
                "offset": 1.5,
                "width": width,
                "height": 2.0,
                "open_deg": -90,
                "hinge": "start",
                "surface": {"texture": "door", "grey": 70},
            }
        ]
        return parse_world(
            {
                "name": "two",
                "ceiling_height": 2.5,
                "floor": {"texture": "tiles", "grey": 120},
                "ceiling": {"texture": "panels", "grey": 200},
                "start": [1, 1, 0],
                "walls": walls,
                "doors": doors,
            },
            "two.yaml",
        )

    r = 0.325
    narrow = reachable_floor(two_rooms(0.6), r, 0.05)  # 0.6 - 0.02 leaf face < 2 r
    wide = reachable_floor(two_rooms(1.0), r, 0.05)
    assert cell_of(narrow, 6.0, 2.0) == 100 and cell_of(wide, 6.0, 2.0) == 0
    assert floor_area(wide) == pytest.approx(2 * floor_area(narrow), rel=0.05)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="resolution"):
        raster_frame(room(4.0, 3.0), 0.0)
    with pytest.raises(ValueError, match="radius"):
        reachable_floor(room(4.0, 3.0), -1.0, 0.05)


# --------------------------------------------------------------------------- walls and doors


def test_true_walls_and_doors_of_the_hallway() -> None:
    world = load_world("hallway")
    walls = true_walls(world)
    assert len(walls) == sum(len(w.points) - 1 for w in world.walls)
    south = [w for w in walls if w.wall == "hall_s"]
    assert len(south) == 1 and south[0].length == pytest.approx(44.0)
    assert south[0].direction == pytest.approx(0.0)
    doors = {d.name: d for d in true_doors(world)}
    s3 = doors["s3"]
    assert s3.center == pytest.approx((9.9, 0.0)) and s3.width == 1.0 and s3.is_open
    assert np.allclose(s3.jambs, ((9.4, 0.0), (10.4, 0.0)))
    n4 = doors["n4"]  # on hall_n (running west), hinged at its far jamb
    assert n4.center == pytest.approx((15.5, 2.4)) and n4.is_open
    assert n4.direction == pytest.approx(math.pi) or n4.direction == pytest.approx(-math.pi)
    assert not doors["s1"].is_open and doors["s1"].open_deg == 0.0
    assert sum(d.is_open for d in doors.values()) == 4


def test_map_world_occupancy_is_its_solid_grid() -> None:
    cells = np.zeros((30, 40), dtype=np.int8)
    cells[:, :2] = 100
    cells[10:14, 20:25] = 100
    cells[-1, :] = 100
    grid = GridMap(cells, 0.05, (1.0, -0.5, 0.0))
    world = World("m", "m.yaml", start=SE2(1.5, 0.0, 0.0), solid=grid)
    occ = true_occupancy(world, 0.05, 1.0)
    inner = occ.cells[2:-2, 2:-2]
    assert inner.shape == cells.shape
    assert np.array_equal(inner == 100, cells == 100)
    # Outside the map everything is solid (the map's edge is a wall).
    assert np.all(occ.cells[:2] == 100) and np.all(occ.cells[:, -2:] == 100)
    # The fast aligned clearance equals exact point queries.
    obstacles = Obstacles.from_world(world)
    origin, shape = raster_frame(world, 0.05)
    fast = obstacles.clearance_raster(origin, shape, 0.05, cap=0.4)
    rows, cols = np.nonzero(fast > 0)
    pts = np.stack([origin[0] + (cols + 0.5) * 0.05, origin[1] + (rows + 0.5) * 0.05], axis=-1)
    exact = obstacles.clearance(pts, cap=0.4)
    assert np.allclose(fast[rows, cols], exact, atol=1e-12)
    # A coarser truth grid covers every solid cell it overlaps.
    coarse = true_occupancy(world, 0.1, 1.0)
    assert cell_of(coarse, 1.0 + 22 * 0.05, -0.5 + 12 * 0.05) == 100
    assert cell_of(coarse, 1.0 + 10 * 0.05, -0.5 + 5 * 0.05) == 0


def test_rotated_map_world_occupancy_by_sampling() -> None:
    cells = np.zeros((20, 20), dtype=np.int8)
    cells[8:12, 8:12] = 100
    grid = GridMap(cells, 0.05, (0.0, 0.0, math.radians(30)))
    centre = grid.cell_centers(np.array([10.0]), np.array([10.0]))[0]
    free = grid.cell_centers(np.array([3.0]), np.array([3.0]))[0]
    world = World("rot", "rot.yaml", start=SE2(free[0], free[1], 0.0), solid=grid)
    occ = true_occupancy(world, 0.05, 1.0)
    assert cell_of(occ, centre[0] - 0.025, centre[1] - 0.025) == 100
    assert cell_of(occ, free[0], free[1]) == 0
