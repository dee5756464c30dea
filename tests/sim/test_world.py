"""The world data model (robot/sim/world.py) and the three built-in worlds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.core.config import Config
from robot.core.geometry import SE2
from robot.sim.body import Obstacles, SimBody
from robot.sim.truth import floor_area, reachable_centres, reachable_floor, true_occupancy
from robot.sim.world import TEXTURES, Door, Surface, Wall, World
from robot.sim.worldfile import load_world

WORLDS = ["hallway", "office", "reception"]


# --------------------------------------------------------------------------- data model


def _door(offset: float, width: float, open_deg: float, at_start: bool) -> Door:
    return Door(
        "d",
        "w",
        offset,
        width,
        2.0,
        open_deg,
        at_start,
        Surface(),
        hinge=(offset, 0.0) if at_start else (offset + width, 0.0),
        closed_angle=0.0 if at_start else math.pi,
    )


def test_door_leaf_swings_to_the_side_given_by_the_sign() -> None:
    # Wall along +x: positive angles swing to the left (+y), negative to the right.
    for at_start in (True, False):
        left = _door(1.0, 0.9, 90.0, at_start).leaf_segment()
        right = _door(1.0, 0.9, -90.0, at_start).leaf_segment()
        assert left[1][1] == pytest.approx(0.9) and right[1][1] == pytest.approx(-0.9)
    closed = _door(1.0, 0.9, 0.0, False)
    assert np.allclose(closed.leaf_segment(), closed.gap_segment())
    assert not closed.is_open and _door(1.0, 0.9, 30.0, True).is_open


def test_wall_pieces_cut_out_the_doorways() -> None:
    wall = Wall("w", np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 4.0]]), 2.5, Surface(), 0.1)
    doors = (
        Door("a", "w", 2.0, 1.0, 2.0, 0.0, True, Surface(), (2.0, 0.0), 0.0),
        Door("b", "w", 9.0, 1.0, 2.0, 0.0, True, Surface(), (9.0, 0.0), 0.0),
        Door("c", "w", 11.0, 0.8, 2.0, 0.0, True, Surface(), (10.0, 1.0), math.pi / 2),
    )
    world = World("t", "t.yaml", start=SE2(), walls=(wall,), doors=doors)
    pieces = world.wall_pieces()
    spans = [(p.segment, tuple(np.round(p.start, 6)), tuple(np.round(p.end, 6))) for p in pieces]
    assert spans == [
        (0, (0.0, 0.0), (2.0, 0.0)),
        (0, (3.0, 0.0), (9.0, 0.0)),
        (1, (10.0, 0.0), (10.0, 1.0)),
        (1, (10.0, 1.8), (10.0, 4.0)),
    ]
    assert [(p.starts_at_vertex, p.ends_at_vertex) for p in pieces] == [
        (True, False),
        (False, False),
        (True, False),
        (False, True),
    ]
    total = sum(float(np.linalg.norm(p.end - p.start)) for p in pieces)
    assert total == pytest.approx(wall.length() - 2.8)
    assert [d.name for d, _ in world.lintels()] == ["a", "b", "c"]


# --------------------------------------------------------------------------- built-in worlds


@pytest.fixture(scope="module")
def worlds() -> dict[str, World]:
    return {name: load_world(name) for name in WORLDS}


@pytest.mark.parametrize("name", WORLDS)
def test_builtin_world_is_closed_and_the_robot_fits_at_the_start(
    worlds: dict[str, World], name: str, config: Config
) -> None:
    world = worlds[name]
    body = SimBody(world, config.body)  # raises if the start overlaps anything
    assert body.clearance((world.start.x, world.start.y)) >= config.body.radius
    floor = reachable_floor(world, config.body.radius, 0.05, body_height=config.body.height)
    reach = floor.cells == 0
    # The reachable floor never touches the raster's border: no gap to infinity.
    assert not (reach[0].any() or reach[-1].any() or reach[:, 0].any() or reach[:, -1].any())
    # And it lies inside the building according to the occupancy truth.
    occ = true_occupancy(world, 0.05, config.body.height)
    assert occ.shape == floor.shape
    assert np.all(occ.cells[reach] != -1)
    assert np.count_nonzero(occ.cells == -1) > 0  # the margin outside the outer walls


@pytest.mark.parametrize(
    ("name", "low", "high"),
    [("hallway", 90.0, 400.0), ("office", 300.0, 600.0), ("reception", 80.0, 120.0)],
)
def test_reachable_floor_area_is_plausible(
    worlds: dict[str, World], name: str, low: float, high: float, config: Config
) -> None:
    area = floor_area(reachable_floor(worlds[name], config.body.radius, 0.05))
    assert low <= area <= high


@pytest.mark.parametrize("name", WORLDS)
def test_surfaces_are_rich_and_closed_doors_follow_the_door_rule(
    worlds: dict[str, World], name: str
) -> None:
    world = worlds[name]
    for wall in world.walls:
        assert wall.surface.texture in TEXTURES and wall.surface.texture != "plain"
    for door in world.doors:
        wall = world.wall(door.wall)
        # Mobi: a closed door is dark on a bright wall or bright on a dark one.
        assert abs(door.surface.grey - wall.surface.grey) >= 60, door.name
        assert 0.8 <= door.width <= 1.2
    textures = {w.surface.texture for w in world.walls} | {b.surface.texture for b in world.boxes}
    assert len(textures) >= 4


def test_hallway_is_mobis_hallway(worlds: dict[str, World], config: Config) -> None:
    world = worlds["hallway"]
    south, north = world.wall("hall_s"), world.wall("hall_n")
    assert south.length() >= 40.0
    width = abs(north.points[0][1] - south.points[0][1]) - south.thickness / 2 - north.thickness / 2
    assert 2.0 <= width <= 2.6
    on_s = [d for d in world.doors if d.wall == "hall_s"]
    on_n = [d for d in world.doors if d.wall == "hall_n"]
    assert len(on_s) >= 8 and len(on_n) >= 8
    hall_doors = on_s + on_n
    open_doors = [d for d in hall_doors if d.is_open]
    assert 2 <= len(open_doors) <= len(hall_doors) // 3  # mostly closed
    # Every open door leads into a small room the robot can enter.
    centres = reachable_centres(world, config.body.radius, 0.05)
    for d in open_doors:
        gap = d.gap_segment()
        mid = gap.mean(axis=0)
        side = -1.0 if d.wall == "hall_s" else 1.0
        inside = mid + np.array([0.0, side * 1.5])
        r, c = centres.world_to_cell(inside[None])
        assert centres.cells[r[0], c[0]] == 0, d.name
    case = [b for b in world.boxes if b.kind == "display_case"]
    assert len(case) == 1 and case[0].height <= 1.5 and case[0].surface.texture == "glass"
    assert (
        Obstacles.from_world(world, people=False).clearance(np.array([case[0].center]))[0] < 0
    )  # a real obstacle
    (pillar,) = world.pillars
    assert pillar.surface.grey >= 220  # white, round
    # The lobby beyond the pillar: >= 8 x 8 m of reachable floor north of the hallway.
    floor = reachable_floor(world, config.body.radius, 0.05)
    xy = floor.cell_centers(*np.nonzero(floor.cells == 0))
    lobby = (xy[:, 0] > 36.0) & (xy[:, 1] > 2.4)
    assert np.count_nonzero(lobby) * 0.05**2 >= 64.0
    assert 36.0 < pillar.center[0] < 44.0 and pillar.center[1] > 2.4
    kinds = {b.kind for b in world.boxes if b.center[0] > 36.0 and b.center[1] > 2.4}
    assert {"bench", "plant"} <= kinds
    # The robot starts in the hallway, facing down it.
    assert world.start.x < 5.0 and 0.0 < world.start.y < 2.4
    assert world.start.theta == pytest.approx(0.0)


OFFICE_ROOMS = {
    "sw1": (0, 0, 5, 8.5),
    "sw2": (5, 0, 10, 8.5),
    "sw3": (10, 0, 14, 8.5),
    "nw1": (0, 10.5, 7, 20),
    "nw2": (7, 10.5, 14, 20),
    "se1": (16, 0, 23, 8.5),
    "se2": (23, 0, 30, 8.5),
    "ne1": (16, 10.5, 22, 20),
    "ne2": (22, 10.5, 30, 15),
    "ne3": (22, 15, 30, 20),
}


def test_office_rooms_are_all_reachable(worlds: dict[str, World], config: Config) -> None:
    world = worlds["office"]
    centres = reachable_centres(world, config.body.radius, 0.05)
    xy = centres.cell_centers(*np.nonzero(centres.cells == 0))
    for name, (x0, y0, x1, y1) in OFFICE_ROOMS.items():
        inside = (xy[:, 0] > x0) & (xy[:, 0] < x1) & (xy[:, 1] > y0) & (xy[:, 1] < y1)
        assert np.count_nonzero(inside) * 0.05**2 > 2.0, name
    kinds = [b.kind for b in world.boxes]
    assert kinds.count("table") >= 10 and kinds.count("chair") >= 10
    assert kinds.count("cabinet") >= 5
    assert sum(d.is_open for d in world.doors) >= 8
    assert 8.5 < world.start.y < 10.5  # in the main corridor


def test_reception_has_groups_tables_and_a_home_base(worlds: dict[str, World]) -> None:
    world = worlds["reception"]
    x0, y0, x1, y1 = world.bounds()
    assert 11.0 <= x1 - x0 <= 14.0 and 9.0 <= y1 - y0 <= 12.0
    groups = world.groups()
    assert 3 <= len(groups) <= 4
    for members in groups.values():
        assert 2 <= len(members) <= 5
        pos = np.array([p.position for p in members])
        d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
        nearest = np.min(d + np.eye(len(pos)) * 99, axis=1)
        assert np.all((nearest >= 0.6) & (nearest <= 1.3))
    people = world.people
    assert len({p.shirt for p in people}) >= 8
    lum = [0.3 * p.skin[0] + 0.59 * p.skin[1] + 0.11 * p.skin[2] for p in people]
    assert max(lum) - min(lum) > 100  # light to dark skin tones
    assert min(p.height for p in people) < 1.65 < max(p.height for p in people)
    assert sum(b.kind == "table" for b in world.boxes) >= 3
    assert world.home is not None
    home = world.home.pose
    static = Obstacles.from_world(world, people=False)
    walls_only = min(abs(home.x - x0), abs(home.x - x1), abs(home.y - y0), abs(home.y - y1))
    assert walls_only < 1.5
    assert static.clearance(np.array([[home.x, home.y]]))[0] > 0.5
    assert world.start == home
