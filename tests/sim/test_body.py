"""Kinematics and collisions of the simulated round body (robot/sim/body.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robot.core.config import BodyConfig
from robot.core.errors import ConfigError, WorldError
from robot.core.geometry import SE2
from robot.core.gridmap import GridMap
from robot.sim.body import Obstacles, SimBody, arc_motion, grid_boundary, segment_segment
from robot.sim.world import World
from robot.sim.worldfile import parse_world

BODY = BodyConfig(
    radius=0.325, height=1.35, wheelbase=0.235, bumper_arc_deg=180.0, bumper_centre_deg=20.0
)
R = BODY.radius


def room_world(**extra: object) -> World:
    """A 6 x 4 m room (inner faces x 0.05..5.95, y 0.05..3.95) with a few things in it."""
    data: dict[str, object] = {
        "name": "room",
        "ceiling_height": 2.5,
        "floor": {"texture": "tiles", "grey": 120},
        "ceiling": {"texture": "panels", "grey": 200},
        "start": [1.0, 2.0, 0.0],
        "walls": [
            {
                "name": "outer",
                "points": [[0, 0], [6, 0], [6, 4], [0, 4]],
                "closed": True,
                "thickness": 0.1,
                "surface": {"texture": "posters", "grey": 180},
            },
        ],
        "pillars": [
            {
                "name": "pillar",
                "center": [4.5, 3.0],
                "radius": 0.25,
                "surface": {"texture": "plain", "grey": 230},
            }
        ],
        "boxes": [
            {
                "name": "crate",
                "kind": "cabinet",
                "center": [2.5, 0.6],
                "size": [0.8, 0.6],
                "height": 0.9,
                "surface": {"texture": "wood", "grey": 110},
            }
        ],
        "groups": [
            {
                "name": "solo",
                "people": [
                    {
                        "name": "pat",
                        "position": [1.0, 3.3],
                        "skin": [200, 150, 120],
                        "shirt": [30, 60, 120],
                        "trousers": [40, 40, 40],
                    }
                ],
            }
        ],
    }
    data.update(extra)
    return parse_world(data, "room.yaml")


def body_at(
    world: World, x: float, y: float, theta_deg: float, config: BodyConfig = BODY
) -> SimBody:
    return SimBody(world, config, SE2(x, y, math.radians(theta_deg)))


# --------------------------------------------------------------------------- kinematics


def test_straight_motion_known_answer() -> None:
    body = body_at(room_world(), 1.0, 2.0, 0.0)
    c = body.step(0.2, 0.2, 2.0)
    assert body.pose.x == pytest.approx(1.4, abs=1e-12)
    assert body.pose.y == pytest.approx(2.0, abs=1e-12)
    assert body.pose.theta == pytest.approx(0.0, abs=1e-12)
    assert not c.touching and not c.blocked and c.fraction == 1.0


def test_arc_motion_known_answer() -> None:
    body = body_at(room_world(), 2.0, 2.0, 30.0)
    vl, vr, dt = 0.10, 0.20, 3.0
    v, w = 0.5 * (vl + vr), (vr - vl) / BODY.wheelbase
    body.step(vl, vr, dt)
    rad, ang = v / w, w * dt
    local = np.array([rad * math.sin(ang), rad * (1.0 - math.cos(ang))])
    expect = SE2(2.0, 2.0, math.radians(30.0)).apply(local)
    assert body.pose.x == pytest.approx(expect[0], abs=1e-12)
    assert body.pose.y == pytest.approx(expect[1], abs=1e-12)
    assert body.pose.theta == pytest.approx(math.radians(30.0) + ang, abs=1e-12)


def test_arc_steps_compose_exactly() -> None:
    """Many short arcs give the same pose as one long arc (exact integration)."""
    world = room_world()
    one = body_at(world, 2.0, 2.0, 0.0)
    many = body_at(world, 2.0, 2.0, 0.0)
    one.step(0.12, 0.18, 4.0)
    for _ in range(400):
        many.step(0.12, 0.18, 0.01)
    assert many.pose.x == pytest.approx(one.pose.x, abs=1e-9)
    assert many.pose.y == pytest.approx(one.pose.y, abs=1e-9)
    assert many.pose.theta == pytest.approx(one.pose.theta, abs=1e-9)


def test_spin_in_place() -> None:
    body = body_at(room_world(), 2.0, 2.0, 0.0)
    body.step(-0.1, 0.1, 1.0)
    assert (body.pose.x, body.pose.y) == pytest.approx((2.0, 2.0), abs=1e-12)
    assert body.pose.theta == pytest.approx(0.2 / BODY.wheelbase, abs=1e-12)


def test_arc_motion_limits() -> None:
    assert arc_motion(1.0, 0.0).as_tuple() == pytest.approx((1.0, 0.0, 0.0))
    assert arc_motion(0.0, 1.0).as_tuple() == pytest.approx((0.0, 0.0, 1.0))
    quarter = arc_motion(math.pi / 2, math.pi / 2)  # unit-radius quarter circle
    assert quarter.as_tuple() == pytest.approx((1.0, 1.0, math.pi / 2))


def test_bad_step_input() -> None:
    body = body_at(room_world(), 2.0, 2.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        body.step(float("nan"), 0.1, 0.1)
    with pytest.raises(ValueError, match="dt"):
        body.step(0.1, 0.1, -1.0)


# --------------------------------------------------------------------------- contacts


def test_head_on_hit_stops_at_the_wall_and_presses_both_bumpers() -> None:
    body = body_at(room_world(), 5.0, 2.0, 0.0)
    c = body.step(0.3, 0.3, 10.0)
    assert c.blocked and c.touching
    assert c.bump_left and c.bump_right
    assert c.bearing == pytest.approx(0.0, abs=1e-6)
    assert body.pose.x == pytest.approx(5.95 - R, abs=1e-6)
    assert body.clearance((body.pose.x, body.pose.y)) >= R - 1e-6
    assert c.fraction == pytest.approx((5.95 - R - 5.0) / 3.0, abs=1e-6)
    assert c.obstacle == "wall outer"


@pytest.mark.parametrize(("heading", "left", "right"), [(45.0, False, True), (-45.0, True, False)])
def test_side_hits_press_one_bumper(heading: float, left: bool, right: bool) -> None:
    body = body_at(room_world(), 5.2, 2.0, heading)
    c = body.step(0.3, 0.3, 10.0)
    assert c.blocked and c.touching
    assert (c.bump_left, c.bump_right) == (left, right)
    # The wall (east, world bearing 0) seen from the robot's heading.
    assert c.bearing == pytest.approx(-math.radians(heading), abs=1e-6)
    assert body.pose.x == pytest.approx(5.95 - R, abs=1e-6)


def test_contact_behind_blocks_without_pressing_a_bumper() -> None:
    body = body_at(room_world(), 5.0, 2.0, 180.0)
    c = body.step(-0.2, -0.2, 10.0)  # reversing into the east wall
    assert c.blocked and c.touching
    assert not c.bump_left and not c.bump_right
    assert abs(c.bearing) == pytest.approx(math.pi, abs=1e-6)
    assert body.pose.x == pytest.approx(5.95 - R, abs=1e-6)


def test_after_a_hit_the_robot_can_turn_and_back_away() -> None:
    body = body_at(room_world(), 5.0, 2.0, 0.0)
    body.step(0.3, 0.3, 10.0)
    x_hit = body.pose.x
    c = body.step(-0.1, 0.1, 0.5)  # turning on the spot is always possible
    assert not c.blocked and body.pose.x == pytest.approx(x_hit, abs=1e-12)
    body.step(0.1, -0.1, 0.5)
    c = body.step(-0.1, -0.1, 1.0)
    assert not c.blocked and not c.touching
    assert body.pose.x == pytest.approx(x_hit - 0.1, abs=1e-9)


@pytest.mark.parametrize(
    ("start", "heading", "name"),
    [
        ((3.0, 3.0), 0.0, "pillar pillar"),
        ((1.0, 1.8), 90.0, "person pat"),
        ((2.5, 2.0), -90.0, "cabinet crate"),
    ],
)
def test_pillars_people_and_boxes_stop_the_robot(
    start: tuple[float, float], heading: float, name: str
) -> None:
    body = body_at(room_world(), start[0], start[1], heading)
    c = body.step(0.3, 0.3, 20.0)
    assert c.blocked and c.touching and c.bumped
    assert c.obstacle == name
    assert body.clearance((body.pose.x, body.pose.y)) == pytest.approx(R, abs=1e-6)


def test_closed_door_blocks_and_open_doorway_lets_through() -> None:
    walls = [
        {
            "name": "outer",
            "points": [[0, 0], [8, 0], [8, 4], [0, 4]],
            "closed": True,
            "thickness": 0.1,
            "surface": {"texture": "posters", "grey": 180},
        },
        {
            "name": "mid",
            "points": [[4, 0], [4, 4]],
            "thickness": 0.1,
            "surface": {"texture": "posters", "grey": 180},
        },
    ]
    door = {
        "name": "d",
        "wall": "mid",
        "offset": 1.0,
        "width": 0.9,
        "height": 2.0,
        "hinge": "start",
        "surface": {"texture": "door", "grey": 70},
    }
    closed = room_world(
        walls=walls,
        doors=[{**door, "open_deg": 0}],
        pillars=[],
        boxes=[],
        groups=[],
        start=[2.0, 1.45, 0.0],
    )
    body = body_at(closed, 2.0, 1.45, 0.0)
    c = body.step(0.3, 0.3, 20.0)
    assert c.blocked and c.obstacle == "door d"
    assert body.pose.x == pytest.approx(4.0 - 0.02 - R, abs=1e-6)

    opened = room_world(
        walls=walls,
        doors=[{**door, "open_deg": -90}],
        pillars=[],
        boxes=[],
        groups=[],
        start=[2.0, 1.45, 0.0],
    )
    body = body_at(opened, 2.0, 1.45, 0.0)
    c = body.step(0.3, 0.3, 10.0)  # 3 m: through the 0.9 m doorway into the other room
    assert not c.blocked
    assert body.pose.x == pytest.approx(5.0, abs=1e-9)


def test_no_tunnelling_through_a_thin_wall_in_one_long_step() -> None:
    walls = [
        {
            "name": "outer",
            "points": [[0, 0], [8, 0], [8, 4], [0, 4]],
            "closed": True,
            "thickness": 0.1,
            "surface": {"texture": "posters", "grey": 180},
        },
        {
            "name": "thin",
            "points": [[4, 0], [4, 4]],
            "thickness": 0.01,
            "surface": {"texture": "glass", "grey": 200},
        },
    ]
    world = room_world(walls=walls, pillars=[], boxes=[], groups=[])
    body = body_at(world, 1.0, 2.0, 0.0)
    c = body.step(0.3, 0.3, 1000.0)
    assert c.blocked and body.pose.x == pytest.approx(4.0 - 0.005 - R, abs=1e-6)


def test_start_overlapping_an_obstacle_is_an_error() -> None:
    with pytest.raises(WorldError, match=r"room\.yaml: start: the robot .* overlaps wall outer"):
        body_at(room_world(), 0.2, 2.0, 0.0)


def test_bumper_centre_wider_than_the_arc_is_a_config_error() -> None:
    bad = dataclasses.replace(BODY, bumper_arc_deg=90.0, bumper_centre_deg=120.0)
    with pytest.raises(ConfigError, match="bumper_centre_deg"):
        SimBody(room_world(), bad)


# --------------------------------------------------------------------------- clearance


def test_clearance_known_values() -> None:
    body = body_at(room_world(), 1.0, 2.0, 0.0)
    # Distances to each kind of shape, from points where that shape is nearest.
    assert body.clearance((2.5, 2.0)) == pytest.approx(2.0 - 0.9, abs=1e-9)  # crate top face y=0.9
    assert body.clearance((3.0, 2.0)) == pytest.approx(math.hypot(0.1, 1.1), abs=1e-9)  # corner
    assert body.clearance((5.0, 1.0)) == pytest.approx(0.95, abs=1e-9)  # east wall face x=5.95
    assert body.clearance((4.5, 2.2)) == pytest.approx(0.8 - 0.25, abs=1e-9)  # pillar
    assert body.clearance((1.0, 2.5)) == pytest.approx(0.8 - 0.22, abs=1e-9)  # person pat
    assert body.clearance((2.5, 0.6)) < 0.0  # inside the crate
    assert body.clearance((-1.0, 2.0)) > 0.0  # outside the building is not inside anything


def test_clearance_matches_dense_boundary_sampling() -> None:
    """Exact clearance vs. the distance to points sampled every 2 mm on every surface."""
    world = room_world()
    obstacles = Obstacles.from_world(world)
    samples: list[np.ndarray] = []
    t = np.linspace(0.0, 1.0, 3001)[:, None]
    for wall in world.walls:
        for a, b in wall.segments():
            d = (b - a) / np.linalg.norm(b - a)
            n = np.array([-d[1], d[0]])
            for side in (-1, 1):
                samples.append(a + t * (b - a) + side * wall.thickness / 2 * n)
    ang = np.linspace(0, 2 * np.pi, 2000)[:, None]
    for p in world.pillars:
        samples.append(np.array(p.center) + p.radius * np.hstack([np.cos(ang), np.sin(ang)]))
    for p in world.people:
        samples.append(np.array(p.position) + p.radius * np.hstack([np.cos(ang), np.sin(ang)]))
    for bx in world.boxes:
        c = bx.corners()
        for a, b in zip(c, np.roll(c, -1, axis=0), strict=True):
            samples.append(a + t * (b - a))
    pts = np.concatenate(samples)
    rng = np.random.default_rng(3)
    query = rng.uniform([0.4, 0.4], [5.6, 3.6], size=(200, 2))
    exact = obstacles.clearance(query)
    dense = np.min(np.linalg.norm(query[:, None] - pts[None], axis=-1), axis=1)
    outside = exact > 0
    assert np.all(np.abs(exact[outside] - dense[outside]) < 3e-3)
    capped = obstacles.clearance(query, cap=0.5)
    assert np.allclose(capped, np.minimum(exact, 0.5))


coord = st.floats(-3.0, 3.0)
seg = st.tuples(coord, coord, coord, coord)


@settings(max_examples=120, deadline=None)
@given(p=seg, q=seg, degenerate=st.integers(0, 3))
def test_segment_distance_matches_dense_sampling(
    p: tuple[float, ...], q: tuple[float, ...], degenerate: int
) -> None:
    p0, p1 = np.array(p[:2]), np.array(p[2:])
    q0, q1 = np.array(q[:2]), np.array(q[2:])
    if degenerate == 1:
        p1 = p0.copy()  # a point against a segment
    elif degenerate == 2:
        q1 = q0.copy()
    dist, s = segment_segment(p0[None], p1[None], q0[None], q1[None])
    t = np.linspace(0.0, 1.0, 301)[:, None]
    a = p0 + t * (p1 - p0)
    b = q0 + t * (q1 - q0)
    brute = np.linalg.norm(a[:, None] - b[None], axis=-1)
    step = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 300
    assert brute.min() - step - 1e-9 <= dist[0, 0] <= brute.min() + 1e-9
    # The parameter really is where the p segment comes closest.
    closest = p0 + s[0, 0] * (p1 - p0)
    d_at_s = np.min(np.linalg.norm(b - closest, axis=-1))
    assert d_at_s <= dist[0, 0] + np.linalg.norm(q1 - q0) / 300 + 1e-9


# --------------------------------------------------------------------------- never through


def _random_drive(world: World, start: SE2, moves: list[tuple[float, float, float]]) -> None:
    body = SimBody(world, BODY, start)
    for vl, vr, dt in moves:
        c = body.step(vl, vr, dt)
        clear = body.clearance((body.pose.x, body.pose.y))
        assert clear >= R - 1e-6, (vl, vr, dt, body.pose, c)
        if c.blocked:
            assert c.touching


moves_strategy = st.lists(
    st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(0.0, 0.6)),
    min_size=5,
    max_size=40,
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(moves=moves_strategy, corner=st.integers(0, 3), heading=st.floats(-math.pi, math.pi))
def test_never_penetrates_near_walls_and_things(
    moves: list[tuple[float, float, float]], corner: int, heading: float
) -> None:
    world = room_world()
    starts = [(0.40, 0.40), (5.60, 3.60), (3.9, 3.0), (2.5, 1.30)]
    x, y = starts[corner]
    _random_drive(world, SE2(x, y, heading), moves)


def grid_world() -> World:
    """A 3 x 2 m map world: solid border, a solid block and a single solid speck."""
    cells = np.zeros((40, 60), dtype=np.int8)
    cells[:2, :] = 100
    cells[-2:, :] = 100
    cells[:, :2] = 100
    cells[:, -2:] = 100
    cells[15:25, 30:40] = 100  # block x 1.5..2.0, y 0.75..1.25
    cells[30, 12] = 100  # speck at x 0.60..0.65, y 1.50..1.55
    grid = GridMap(cells, 0.05, (0.0, 0.0, 0.0))
    return World(name="grid", source="grid.yaml", start=SE2(0.6, 0.6, 0.0), solid=grid)


def test_grid_boundary_edges_are_merged_runs() -> None:
    occ = np.zeros((4, 5), dtype=bool)
    occ[1:3, 1:4] = True  # one 3 x 2 block
    a, b = grid_boundary(occ, 1.0, (0.0, 0.0, 0.0))
    # Block outline: 2 horizontal + 2 vertical edges; the grid border: 2 + 2.
    assert len(a) == 8
    lengths = sorted(np.round(np.linalg.norm(b - a, axis=1), 6))
    assert lengths == [2, 2, 3, 3, 4, 4, 5, 5]


def test_map_world_block_stops_the_robot_at_its_face() -> None:
    world = grid_world()
    body = SimBody(world, BODY, SE2(0.6, 1.0, 0.0))
    c = body.step(0.3, 0.3, 10.0)
    assert c.blocked and c.bump_left and c.bump_right and c.obstacle == "solid cells"
    assert body.pose.x == pytest.approx(1.5 - R, abs=1e-6)
    assert body.clearance((0.625, 1.525)) < 0.0  # inside the speck
    assert body.clearance((1.0, 1.0)) == pytest.approx(0.5, abs=1e-9)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(moves=moves_strategy, heading=st.floats(-math.pi, math.pi))
def test_never_penetrates_map_cells(
    moves: list[tuple[float, float, float]], heading: float
) -> None:
    _random_drive(grid_world(), SE2(1.0, 0.43, heading), moves)
