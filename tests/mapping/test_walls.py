"""Wall model: spine clustering, door rules, accumulation and the heading correction."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.core.camera import TrinocularHead
from robot.core.config import Config, WallModelConfig
from robot.core.geometry import SE2
from robot.mapping.walls import (
    CLOSED_DOOR,
    DOOR,
    KINDS,
    OPEN_DOOR,
    WALL,
    WallMapper,
    WallModel,
    _Door,
    _Spine,
    compass_consensus,
    consensus_direction,
    consensus_views,
    door_candidates,
    main_direction,
    robust_line,
)
from robot.perception.edge_stereo import EdgeMatches
from tests.mapping.support import image_order, make_matches, wall_points


@pytest.fixture(scope="module")
def cfg(config: Config) -> WallModelConfig:
    return config.mapping.walls


def hallway_points(pose: SE2, x_end: float = 9.0, step: float = 0.35) -> np.ndarray:
    """World points of a hallway (walls y = 0 and y = 2.4) seen from ``pose``, robot frame:
    edges at fixed places (every ``step`` from x = 0), those 1.6 m ahead and farther."""
    x0 = math.ceil((pose.x + 1.6) / step - 1e-9) * step
    world = np.concatenate([wall_points(2.4, x0, x_end, step), wall_points(0.0, x0, x_end, step)])
    return pose.apply_inverse(world)


def crossing_dissimilar(head: TrinocularHead, pts: np.ndarray) -> np.ndarray:
    """Ribbon similarities (image order): alike along a wall, different across
    the hallway (where neighbouring matches lie on different walls)."""
    order = image_order(head, pts)
    side = pts[order, 1] > 0.0
    return np.where(side[1:] == side[:-1], 0.9, 0.1)


def shaded(matches: EdgeMatches) -> EdgeMatches:
    """The matches with each ribbon's mean grey level that of the surface
    between its edges (right of one, left of the next), as in an image."""
    g = matches.grey_ref
    grey = 0.5 * (g[:-1, 1] + g[1:, 0])
    return dataclasses.replace(matches, ribbon_grey_ref=grey, ribbon_grey_right=grey.copy())


def view(head: TrinocularHead, pts: np.ndarray, **kw: object) -> EdgeMatches:
    return shaded(make_matches(head, pts, **kw))  # type: ignore[arg-type]


def feed(
    mapper: WallMapper,
    head: TrinocularHead,
    pts: np.ndarray,
    odom: SE2,
    views: int,
    t0: float = 0.0,
    **kw: object,
) -> WallModel:
    kw.setdefault("ribbon_similarity", crossing_dissimilar(head, pts))
    out = None
    for k in range(views):
        out = mapper.update(view(head, pts, t=t0 + 0.1 * k, **kw), odom, t0 + 0.1 * k)
    assert out is not None
    return out


def test_main_direction_weighted_by_length_folds_orthogonal_walls() -> None:
    deg = np.radians
    angles = deg(np.array([10.2, 9.8, 100.0, 190.1, 45.0, 47.0]))
    weights = np.array([2.0, 2.0, 3.0, 1.0, 0.5, 0.5])
    phi, support = main_direction(angles, weights, math.pi / 2, deg(5.0))
    assert math.degrees(phi) == pytest.approx(10.0, abs=0.2)
    assert support == pytest.approx(8.0)
    # Without folding, 100 degrees is another direction: the main one is 10.
    phi, support = main_direction(angles, weights, math.pi, deg(5.0))
    assert math.degrees(phi) == pytest.approx(10.0, abs=0.3)
    assert support == pytest.approx(5.0)
    assert math.isnan(main_direction(np.zeros(0), np.zeros(0), math.pi, 0.1)[0])


def test_consensus_direction_ignores_a_view_that_took_the_wrong_ribbon() -> None:
    rng = np.random.default_rng(3)
    sd = math.radians(0.6)
    phi = math.radians(1.0) + rng.normal(0.0, 0.3 * sd, 20)
    phi[7] = math.radians(17.3)  # a room wall seen through a doorway
    var = np.full(20, sd * sd)
    got = consensus_direction(phi, var, 0.5 * math.pi)
    assert math.degrees(got) == pytest.approx(1.0, abs=0.1)
    # The weighted circular mean it replaces is dragged by the outlier.
    scale = 4.0
    mean = np.angle(np.sum(np.exp(1j * scale * phi))) / scale
    assert math.degrees(mean) > 1.5


def test_consensus_by_count_follows_the_many_views_not_the_precise_few() -> None:
    """After the start: two precise views of the wrong line (taken at the
    start pose) against twenty of a wall taken with a less certain heading."""
    phi = np.radians(np.concatenate([[49.4, 48.1], 2.0 + np.linspace(-1.0, 1.0, 20)]))
    var = np.radians(np.concatenate([[0.9, 1.0], np.full(20, 6.3)])) ** 2
    by_weight, _ = consensus_views(phi, var, 0.5 * math.pi)
    assert math.degrees(by_weight) == pytest.approx(48.8, abs=0.5)
    by_count, n = consensus_views(phi, var, 0.5 * math.pi, by_count=True)
    assert math.degrees(by_count) == pytest.approx(2.0, abs=0.1)
    assert n == 20


@settings(max_examples=60, deadline=None)
@given(st.floats(0.0, 0.5 * math.pi, exclude_max=True), st.integers(0, 2**16))
def test_consensus_direction_turns_with_its_views(shift: float, seed: int) -> None:
    """Across the fold (89.9 and 0.1 degrees are one direction) and for any
    rotation of all views, the consensus turns with them."""
    period = 0.5 * math.pi
    rng = np.random.default_rng(seed)
    phi = rng.normal(0.0, math.radians(0.3), 12) % period
    var = np.full(12, math.radians(0.6) ** 2)
    base = consensus_direction(phi, var, period)
    moved = consensus_direction((phi + shift) % period, var, period)
    diff = math.remainder(moved - base - shift, period)
    assert abs(diff) < 1e-9
    assert abs(math.remainder(base, period)) < math.radians(0.5)


def open_floor_furniture(head: TrinocularHead) -> tuple[np.ndarray, np.ndarray]:
    """Faces of three isolated objects at 30 degrees, each one ribbon between
    two edges, with another object's corner on its line: points (robot frame)
    and ribbon similarities (alike on a face only)."""
    face = 0.75 * np.array([math.cos(math.radians(30.0)), math.sin(math.radians(30.0))])
    pts, ids = [], []
    for k, p0 in enumerate(np.array([[2.5, -2.0], [3.5, -0.4], [3.0, 1.0]])):
        pts += [p0, p0 + face, p0 + 2.4 * face]
        ids += [k, k, 10 + k]
    pts_a, ids_a = np.array(pts), np.array(ids)
    order = image_order(head, pts_a)
    return pts_a, np.where(ids_a[order][1:] == ids_a[order][:-1], 0.9, 0.1)


def test_lone_ribbons_between_objects_fix_no_main_direction(head, cfg) -> None:
    """An open floor's furniture: faces of isolated objects, all at 30
    degrees, each one ribbon between two edges, with another object's corner
    on its line. They line up, but they are no wall: the start views leave
    the main direction open."""
    pts_a, sim = open_floor_furniture(head)
    out = feed(
        WallMapper(cfg, head), head, pts_a, SE2(), cfg.start_views + 2, ribbon_similarity=sim
    )
    assert out.main_direction is None
    # A textured wall (edges every 0.35 m) fixes it.
    wall = np.concatenate([wall_points(-1.8, 2.6, 6.0, 0.35), wall_points(1.8, 2.6, 6.0, 0.35)])
    out = feed(WallMapper(cfg, head), head, wall, SE2(), cfg.start_views + 2)
    assert out.main_direction is not None
    assert abs(math.remainder(out.main_direction, 0.5 * math.pi)) < math.radians(0.5)


def test_one_view_after_the_start_does_not_fix_the_main_direction(head, cfg) -> None:
    """The reception room: the start views see no wall line (far walls,
    people in between), and the first line seen once the robot has moved ran
    along people at a table, 11 degrees off the walls. One view is no ground
    to fix the axes for good: the direction waits until views agree, and the
    walls seen next fix it."""
    pts_a, sim = open_floor_furniture(head)
    mapper = WallMapper(cfg, head)
    out = feed(mapper, head, pts_a, SE2(), cfg.start_views + 2, ribbon_similarity=sim)
    assert out.main_direction is None
    moved = SE2(1.0, 1.2, 0.0)  # 1.6 m on: 4.4 degrees of odometry heading error
    tilt = np.array([math.cos(math.radians(20.0)), math.sin(math.radians(20.0))])
    people = np.array([[3.0, 1.2]]) + 0.4 * np.arange(4)[:, None] * tilt
    t0 = 0.1 * (cfg.start_views + 2)
    out = feed(mapper, head, people, moved, 1, t0=t0, ribbon_similarity=np.full(3, 0.9))
    assert out.main_direction is None
    n = cfg.direction_min_views
    out = feed(mapper, head, hallway_points(moved), moved, n, t0=t0 + 0.1)
    # Views from one spot share its bias: they agree, but do not fix it yet.
    assert out.main_direction is None
    farther = SE2(1.0 + cfg.direction_min_spread, 1.2, 0.0)
    out = feed(mapper, head, hallway_points(farther), farther, 1, t0=t0 + 0.1 * (n + 1))
    assert out.main_direction is not None
    assert abs(math.degrees(math.remainder(out.main_direction, 0.5 * math.pi))) < 1.0


def test_views_kept_while_learning_the_direction_on_the_move_are_bounded(head, cfg) -> None:
    """A floor whose views never agree keeps learning, on the newest views."""
    never = dataclasses.replace(cfg, direction_min_views=1000)
    mapper = WallMapper(never, head)
    pts, sim = open_floor_furniture(head)
    feed(mapper, head, pts, SE2(), 2, ribbon_similarity=sim)
    moved = SE2(1.0, 1.2, 0.0)
    out = feed(mapper, head, hallway_points(moved), moved, 450, t0=0.2)
    assert out.main_direction is None
    assert 0 < len(mapper._dir_views) <= 400


def test_main_direction_of_equal_angles_is_their_angle() -> None:
    """Equal angles make the smoothed histogram flat over the kernel: the
    peak is the plateau's middle, not its first bin a tolerance off."""
    a = np.full(3, math.radians(30.0))
    phi, support = main_direction(a, np.array([0.2, 0.3, 0.1]), 0.5 * math.pi, math.radians(8.0))
    assert math.degrees(phi) == pytest.approx(30.0, abs=1e-6)
    assert support == pytest.approx(0.6)


def test_robust_line_ignores_a_recessed_minority() -> None:
    t = np.linspace(0.0, 4.0, 12)
    o = 0.02 * t  # slope 0.02
    o[8:10] += 0.08  # a recessed door: two points 8 cm behind
    slope, var = robust_line(t, o, np.full(12, 0.01))  # type: ignore[misc]
    assert slope == pytest.approx(0.02, abs=2e-3)
    assert var > 0
    assert robust_line(t[:2], o[:2], np.full(2, 0.01)) is None


def test_hallway_gives_two_spines_along_the_main_direction(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    start = SE2(1.5, 1.2, 0.0)
    out = feed(
        mapper, head, hallway_points(start), start, cfg.start_views + cfg.min_spine_views + 1
    )
    assert out.main_direction is not None
    assert abs(math.remainder(out.main_direction, math.pi / 2)) < math.radians(0.2)
    assert out.n_spines == 2
    offsets = sorted(
        float(o) if abs(math.remainder(d, math.pi)) < 0.1 else -float(o)
        for d, o in zip(out.spine_direction, out.spine_offset, strict=True)
    )
    assert offsets == pytest.approx([0.0, 2.4], abs=0.01)
    assert set(out.spine_side.tolist()) == {-1, 1}
    walls = out.segments_of_kind(WALL)
    assert walls.shape[0] >= 2
    assert np.all(np.isin(out.segment_kind, [WALL, CLOSED_DOOR, OPEN_DOOR, DOOR, 4]))
    assert KINDS[WALL] == "wall"
    # The message is frozen data in the model frame; the pose did not move.
    assert out.pose.distance_to(start) < 1e-9
    assert out.correction.distance_to(SE2()) < 1e-9


def test_orthogonal_end_wall_has_its_own_spine(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    start = SE2(1.5, 1.2, 0.0)
    end = np.column_stack([np.full(8, 5.0), np.linspace(0.2, 2.2, 8)])
    pts = np.concatenate([hallway_points(start, x_end=4.9), start.apply_inverse(end)])
    out = feed(mapper, head, pts, start, cfg.start_views + cfg.min_spine_views + 1)
    dirs = np.degrees(out.spine_direction)
    across = np.flatnonzero(np.abs(dirs - 90.0) < 1.0)
    assert across.shape[0] == 1
    # Offset along the normal (-1, 0) of the 90 degree direction: x = 5.
    assert -out.spine_offset[across[0]] == pytest.approx(5.0, abs=0.02)


def door_scene(
    inside: float, outside: float, width: float, inner_similarity: float, off_spine: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left-wall points (world), grey levels and ribbon similarities (image order)
    with a door from x = 4.2 to 4.2 + width on the wall y = 2.4."""
    before = wall_points(2.4, 2.9, 4.0, 0.275)
    after = wall_points(2.4, 4.35 + width, 6.6, 0.3)
    jambs = np.array([[4.2, 2.4 + off_spine], [4.2 + width, 2.4 + off_spine]])
    pts = np.concatenate([before, jambs, after])
    n = pts.shape[0]
    grey = np.empty((n, 2))
    grey[:] = (outside - 10.0, outside)  # weak texture steps on the wall
    i, j = before.shape[0], before.shape[0] + 1
    grey[i] = (outside, inside)  # bright -> dark into the door
    grey[j] = (inside, outside)  # dark -> bright out of it
    rib = np.full(n - 1, 0.9)
    rib[i] = inner_similarity
    return pts, grey, rib


@pytest.mark.parametrize(
    ("inside", "outside", "width", "inner", "off", "kind"),
    [
        (60.0, 190.0, 0.9, 0.9, 0.0, CLOSED_DOOR),  # dark door, alike: closed
        (220.0, 90.0, 1.0, 0.9, 0.0, CLOSED_DOOR),  # bright door on a dark wall
        (60.0, 190.0, 0.9, 0.05, 0.0, OPEN_DOOR),  # the ribbon differs: open
        (60.0, 190.0, 0.9, 0.55, 0.0, DOOR),  # in between: just a door
        (60.0, 190.0, 0.4, 0.9, 0.0, None),  # too narrow
        (60.0, 190.0, 1.6, 0.9, 0.0, None),  # too wide
        (170.0, 190.0, 0.9, 0.9, 0.0, None),  # no brightness difference
        (60.0, 190.0, 0.9, 0.9, 0.4, None),  # not on the spine
    ],
)
def test_door_rules(head, cfg, inside, outside, width, inner, off, kind) -> None:
    mapper = WallMapper(cfg, head)
    start = SE2(1.5, 1.2, 0.0)
    pts, grey, rib = door_scene(inside, outside, width, inner, off)
    # The right wall gives the start views a second line.
    right = wall_points(0.0, 3.0, 8.0, 0.4)
    all_pts = start.apply_inverse(np.concatenate([pts, right]))
    all_grey = np.concatenate([grey, np.tile([[150.0, 160.0]], (right.shape[0], 1))])
    # Ribbon similarities are per neighbour pair in image order (the jambs are
    # neighbours there: the left wall runs left to right with x).
    order = image_order(head, all_pts)
    world_sorted = start.apply(all_pts[order])
    sim = crossing_dissimilar(head, all_pts)
    a = int(np.flatnonzero(np.isclose(world_sorted[:, 0], 4.2) & (world_sorted[:, 1] > 1.5))[0])
    sim[a] = inner
    out = feed(
        mapper,
        head,
        all_pts,
        start,
        cfg.start_views + cfg.min_spine_views + 1,
        grey=all_grey,
        ribbon_similarity=sim,
    )
    centres, kinds = out.doors()
    near = np.linalg.norm(centres - np.array([4.2 + width / 2, 2.4]), axis=1) < 0.2
    if kind is None:
        assert not np.any(near), f"unexpected door {centres[near]} {kinds[near]}"
    else:
        assert np.count_nonzero(near) == 1, f"doors {centres} {kinds}"
        assert int(kinds[near][0]) == kind


def test_model_accumulates_and_merges_over_moves(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    pose = SE2(1.5, 1.2, 0.0)
    first = feed(
        mapper, head, hallway_points(pose), pose, cfg.start_views + cfg.min_spine_views + 1
    )
    supports = []
    for k in range(1, 6):
        pose = SE2(1.5 + 0.5 * k, 1.2, 0.0)
        out = feed(mapper, head, hallway_points(pose, x_end=12.0), pose, 1, t0=float(k))
        supports.append(float(out.spine_support.sum()))
    assert out.n_spines == 2 == first.n_spines
    assert np.all(np.diff(supports) > 0)
    ext = out.spine_extent
    assert float(np.max(ext[:, 1] - ext[:, 0])) > float(
        np.max(first.spine_extent[:, 1] - first.spine_extent[:, 0])
    )
    assert out.pose.distance_to(pose) < 0.01


def test_heading_correction_removes_odometry_heading_error(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    true = SE2(1.5, 1.2, 0.0)
    feed(mapper, head, hallway_points(true, x_end=10.0), true, cfg.start_views + 1)
    out = None
    odom = true
    for k in range(1, 25):
        true = SE2(1.5 + 0.1 * k, 1.2, 0.0)
        # The odometry believes the robot turned 0.25 deg on every 10 cm.
        odom = odom @ SE2(0.1, 0.0, math.radians(0.25))
        pts = hallway_points(true, x_end=10.0)
        sim = crossing_dissimilar(head, pts)
        out = mapper.update(make_matches(head, pts, ribbon_similarity=sim), odom, float(k))
    assert out is not None
    assert math.degrees(odom.theta) == pytest.approx(6.0)
    assert odom.distance_to(true) > 0.1
    assert abs(math.degrees(math.remainder(out.pose.theta - true.theta, 2 * math.pi))) < 0.5
    assert out.pose.distance_to(true) < 0.03
    assert out.localised_points >= cfg.min_localise_points
    # correction @ odom is the model pose.
    assert (out.correction @ odom).distance_to(out.pose) < 1e-9


def test_without_heading_correction_the_model_frame_is_the_odometry(head, cfg) -> None:
    plain = dataclasses.replace(cfg, heading_correction=False)
    mapper = WallMapper(plain, head)
    true = SE2(1.5, 1.2, 0.0)
    feed(mapper, head, hallway_points(true), true, cfg.start_views + 1)
    odom = SE2(1.7, 1.2, 0.05)
    pts = hallway_points(SE2(1.7, 1.2, 0.0))
    sim = crossing_dissimilar(head, pts)
    out = mapper.update(make_matches(head, pts, ribbon_similarity=sim), odom, 5.0)
    assert out.pose == odom


def test_bad_input_and_config(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    with pytest.raises(ValueError, match="EdgeMatches"):
        mapper.update("matches", SE2(), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="SE2"):
        mapper.update(make_matches(head, [[2.0, 0.0], [2.0, 0.5]]), (0, 0, 0), 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        mapper.update(make_matches(head, [[2.0, 0.0], [2.0, 0.5]]), SE2(), math.nan)
    with pytest.raises(ValueError, match="door_min_width"):
        WallMapper(dataclasses.replace(cfg, door_min_width=2.0), head)


def test_empty_views_and_determinism(head, cfg) -> None:
    def run() -> WallModel:
        mapper = WallMapper(cfg, head)
        out = mapper.update(make_matches(head, np.zeros((0, 2))), SE2(), 0.0)
        assert out.n_spines == 0 and out.main_direction is None
        pose = SE2(1.5, 1.2, 0.0)
        return feed(
            mapper, head, hallway_points(pose), pose, cfg.start_views + cfg.min_spine_views + 1
        )

    a, b = run(), run()
    for f in dataclasses.fields(WallModel):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
        else:
            assert va == vb


def left_wall_view(
    head: TrinocularHead, pose: SE2, spans: list[tuple[float, float, float]], inner: float = 0.9
) -> tuple[EdgeMatches, np.ndarray]:
    """A view of the wall y = 2.4 from ``pose`` made of surfaces (x0, x1, grey),
    left to right along x, each with a jamb edge at both ends and texture
    edges inside; the ribbons between edges of one surface look alike (0.9),
    those that straddle two surfaces ``inner``. Returns (matches, world points
    in image order)."""
    pts, grey = [], []
    for x0, x1, g in spans:
        xs = np.linspace(x0, x1, max(2, int(round((x1 - x0) / 0.3)) + 1))
        for k, x in enumerate(xs):
            pts.append((x, 2.4))
            grey.append((g - 8.0, g) if k % 2 == 0 else (g, g - 8.0))
    world = np.array(pts)
    grey_a = np.array(grey)
    # Jambs: the grey level changes from one surface to the next.
    for m in range(1, world.shape[0]):
        if abs(grey_a[m, 1] - grey_a[m - 1, 1]) > 20.0:
            grey_a[m - 1, 1] = grey_a[m - 1, 0] + 8.0 if grey_a[m - 1, 0] < 250 else 255.0
            grey_a[m, 0] = grey_a[m - 1, 1]
    robot = pose.apply_inverse(world)
    order = image_order(head, robot)
    m = view(head, robot, grey=grey_a, ribbon_similarity=0.9)
    return m, world[order]


def test_the_wall_between_two_dark_objects_is_no_door(head, cfg) -> None:
    # Bright wall, a dark cabinet 1.6 m wide (no door: too wide), 0.9 m of the
    # bright wall, another dark cabinet, bright wall: by the four rules alone
    # the 0.9 m of wall (bright inside, dark outside) is a door.
    spans = [(2.9, 3.9, 190.0), (4.0, 5.6, 60.0), (5.7, 6.6, 190.0), (6.7, 8.3, 60.0)]
    spans.append((8.4, 11.0, 190.0))
    pose = SE2(1.5, 1.2, 0.0)
    m, world = left_wall_view(head, pose, spans)
    n = len(m)
    on_spine = np.zeros(n, dtype=np.intp)
    behind = np.zeros(n)
    gap = np.array([6.15, 2.4])

    def found(wall_grey: np.ndarray | None) -> bool:
        doors = door_candidates(m, world, on_spine, behind, cfg, wall_grey)
        centres = [0.5 * (world[c.i] + world[c.j]) for c in doors]
        return any(np.linalg.norm(c - gap) < 0.2 for c in centres)

    assert found(None)
    assert not found(np.full(n, 190.0))  # the spine's wall is bright: its outside is not
    assert found(np.full(n, np.nan))  # unknown wall grey: the four rules only


def test_open_door_needs_an_opening(head, cfg) -> None:
    # A bright doorway 1.2 m wide in a dark wall, its inner ribbons very
    # different in the two images (open), with matches inside.
    spans = [(2.9, 4.1, 80.0), (4.2, 5.4, 200.0), (5.5, 7.0, 80.0)]
    m, world = left_wall_view(head, SE2(1.5, 1.2, 0.0), spans)
    n = len(m)
    inside = (world[:, 0] > 4.25) & (world[:, 0] < 5.35)
    assert np.count_nonzero(inside) > cfg.door_max_inner_edges
    rib = np.full(n - 1, 0.9)
    rib[np.flatnonzero(inside[1:] | inside[:-1])] = 0.05
    m = dataclasses.replace(m, ribbon_similarity=rib)
    behind = np.zeros(n)
    centre = np.array([4.8, 2.4])

    def kinds(on_spine: np.ndarray, behind: np.ndarray) -> list[int]:
        doors = door_candidates(m, world, on_spine, behind, cfg, None)
        return [
            c.kind for c in doors if np.linalg.norm(0.5 * (world[c.i] + world[c.j]) - centre) < 0.2
        ]

    # The matches inside lie on the wall's spine: no opening, just a door.
    assert kinds(np.zeros(n, dtype=np.intp), behind) == [DOOR]
    # They lie far behind it (a room seen through the doorway): an open door.
    off = np.where(inside, -1, 0).astype(np.intp)
    far = np.where(inside, 1.5, 0.0)
    assert kinds(off, far) == [OPEN_DOOR]


def test_spine_wall_grey_is_the_mode_by_length(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    pose = SE2(1.5, 1.2, 0.0)
    spans = [(2.9, 4.1, 190.0), (4.2, 5.1, 60.0), (5.2, 9.0, 190.0)]
    out = None
    for k in range(cfg.start_views + cfg.min_spine_views + 1):
        m, _ = left_wall_view(head, pose, spans)
        right = view(head, pose.apply_inverse(wall_points(0.0, 3.0, 8.0, 0.4)))
        both = _join(m, right, head)
        out = mapper.update(both, pose, 0.1 * k)
    assert out is not None
    left = [sp for sp in mapper._spines if abs(sp.offset) > 1.0 or sp.side < 0]
    greys = sorted(sp.wall_grey(cfg.min_spine_support) for sp in mapper._spines)
    assert any(abs(g - 190.0) <= 8.0 for g in greys), greys
    assert left
    # The dark door is found (its outside is the bright wall) and is one door.
    centres, _ = out.doors()
    assert np.count_nonzero(np.linalg.norm(centres - np.array([4.65, 2.4]), axis=1) < 0.2) == 1


def _join(a: EdgeMatches, b: EdgeMatches, head: TrinocularHead) -> EdgeMatches:
    """Two views' matches as one (rebuilt in image order; ribbons between the
    two sets differ)."""
    pts = np.concatenate([a.points[:, :2], b.points[:, :2]])
    grey = np.concatenate([a.grey_ref, b.grey_ref])
    order = image_order(head, pts)
    rib = np.full(pts.shape[0] - 1, 0.9)
    ra, rb = a.ribbon_similarity, b.ribbon_similarity
    src = np.concatenate([np.zeros(len(a), int), np.ones(len(b), int)])[order]
    # Keep each set's own similarities where neighbours come from the same set.
    sims = {0: list(ra), 1: list(rb)}
    for k in range(pts.shape[0] - 1):
        rib[k] = sims[src[k]].pop(0) if src[k] == src[k + 1] and sims[src[k]] else 0.1
    return view(head, pts, grey=grey, ribbon_similarity=rib)


def test_overlapping_doors_keep_the_most_observed(head, cfg) -> None:
    mapper = WallMapper(cfg, head)
    sp = _Spine(0, 1, 2.4, 1.0, 0.0, 5.0, 0, np.zeros(0, np.int32), [0.0, 10.0])
    a = _Door(sp, 4.2, 5.1, 3.0, n=12)
    b = _Door(sp, 4.9, 5.8, 3.0, n=3)  # overlaps a
    c = _Door(sp, 6.0, 6.9, 3.0, n=2)  # next to a, apart
    mapper._spines = [sp]
    mapper._doors = [b, a, c]
    mapper._separate_doors()
    assert mapper._doors == [a, c]


@pytest.mark.parametrize("degrees", [0.7, -0.7, 90.4])
def test_rotating_the_model_keeps_it_consistent(head, cfg, degrees) -> None:
    # Either way round an axis passes 0 or 180 degrees: the message still
    # reports directions in [0, 180) with offsets and extents to match.
    mapper = WallMapper(cfg, head)
    start = SE2(1.5, 1.2, 0.0)
    feed(mapper, head, hallway_points(start), start, cfg.start_views + cfg.min_spine_views + 1)
    before = mapper._message()
    centre = np.array([1.65, 1.26])
    angle = math.radians(degrees)
    mapper._rotate_model(angle, centre)
    after = mapper._message()
    rot = SE2(0.0, 0.0, angle)

    def turned(p: np.ndarray) -> np.ndarray:
        return rot.apply(p - centre) + centre

    assert np.all((after.spine_direction >= 0.0) & (after.spine_direction < math.pi))

    def ends(e: np.ndarray) -> np.ndarray:  # each spine's two ends, in a fixed order
        return np.sort(np.round(e, 9).view([("x", float), ("y", float)]), axis=1).view(float)

    np.testing.assert_allclose(
        ends(after.spine_endpoints()), ends(turned(before.spine_endpoints())), atol=1e-8
    )
    assert after.pose.distance_to(SE2(*turned(before.pose.translation), 0.0)) < 1e-9
    assert math.remainder(
        after.pose.theta - before.pose.theta - angle, 2 * math.pi
    ) == pytest.approx(0.0)
    # The robot's view still lies on the model: correction @ odom is the pose.
    assert (after.correction @ start).distance_to(after.pose) < 1e-9


def test_heading_anchor_turns_a_rotated_model_back(head, cfg) -> None:
    """The start views' bearings are exact: a model turned 0.5 degrees about
    the start (as a wall direction fixed slightly off turns it) is turned back
    by the bearings of the same edges seen later from nearer."""
    mapper = WallMapper(cfg, head)
    world = np.concatenate([wall_points(2.4, 2.0, 9.0, 0.45), wall_points(0.0, 2.15, 9.0, 0.45)])
    # Grey levels belong to the surfaces (the same in every view).
    grey = np.where((np.arange(world.shape[0]) % 3)[:, None] == 0, [70.0, 170.0], [170.0, 90.0])

    def look(pose: SE2) -> EdgeMatches:
        ahead = pose.apply_inverse(world)
        rel = world - pose.translation
        keep = (ahead[:, 0] > 0.4) & (np.abs(np.arctan2(ahead[:, 1], ahead[:, 0])) < 0.7)
        keep &= np.linalg.norm(rel, axis=1) < 7.0
        pts = ahead[keep]
        return view(head, pts, grey=grey[keep], ribbon_similarity=crossing_dissimilar(head, pts))

    pose = SE2(1.5, 1.2, 0.0)
    for k in range(cfg.start_views + cfg.min_spine_views + 1):
        mapper.update(look(pose), pose, 0.1 * k)
    assert mapper.ready
    phi0 = mapper._direction
    mapper._rotate_model(math.radians(0.5), mapper._anchor_cam)
    t = 10.0
    for k in range(1, 26):
        pose = SE2(1.5 + 0.2 * k, 1.2, 0.0)
        out = mapper.update(look(pose), pose, t + 0.1 * k)
    left = math.degrees(mapper._direction - phi0)
    assert abs(left) < 0.15, left
    assert out.pose.distance_to(pose) < 0.03


@pytest.mark.parametrize("back_wall", [True, False])
def test_start_direction_is_not_tilted_by_the_wall_at_a_door_leafs_hinge(
    head, cfg, back_wall: bool
) -> None:
    """The start view looks through an open doorway (at the room's back wall,
    x = 4, or at nothing); the door's leaf (along x, two edges: its free end
    and its hinge) is the only other wall-like ribbon. The wall across the
    view (x = 1.24) carries texture edges beside the hinge, within a spine
    gate of the leaf's line: they must not join its fit and tilt it. Two
    edges alone fit no line: without the back wall the direction waits."""
    back = np.column_stack([np.full(4, 4.0), [1.0, 0.3, -0.2, -0.9]])
    near = np.array(
        [
            [1.24, 0.98],
            [1.37, 0.50],  # the far jamb
            [2.37, -0.51],  # the leaf's free end
            [1.24, -0.50],  # the hinge
            [1.24, -0.58],  # texture on the wall beside the hinge
            [1.24, -0.64],
            [1.24, -0.98],
        ]
    )
    pts = np.concatenate([back, near]) if back_wall else near
    ranked = pts[image_order(head, pts)]
    leaf = {(2.37, -0.51), (1.24, -0.50)}
    sim = np.array(
        [
            0.95 if (a[0] == 4.0 and b[0] == 4.0) or {tuple(a), tuple(b)} == leaf else 0.3
            for a, b in zip(ranked[:-1], ranked[1:], strict=True)
        ]
    )
    mapper = WallMapper(cfg, head)
    out = feed(mapper, head, pts, SE2(), cfg.start_views + 1, ribbon_similarity=sim)
    if back_wall:
        assert out.main_direction is not None
        assert abs(math.remainder(out.main_direction, math.pi / 2)) < math.radians(0.05)
    else:
        assert out.main_direction is None


def test_compass_consensus_finds_the_turn_most_edges_agree_on() -> None:
    """Edges whose partner in the last view is ambiguous (two candidates in the
    window) still vote for the true turn; wrong candidates scatter. Traced in
    an office run: the true turn lay 2.07 degrees off the odometry's, just
    outside a 3-sigma window, and the unambiguous pairs left inside gave a
    wrong one."""
    rng = np.random.default_rng(5)
    true = math.radians(-2.07)
    n = 12
    prev = np.sort(rng.uniform(-0.7, 0.7, n))
    pred = prev - true + rng.normal(0.0, math.radians(0.02), n)
    diff = prev[None, :] - pred[:, None]
    ok = np.abs(diff) <= math.radians(4.0)
    found = compass_consensus(diff, ok, math.radians(0.15))
    assert found is not None
    assert found.shape[0] >= 8  # most edges, one difference each
    assert abs(math.degrees(float(np.median(found)) - true)) < 0.05
    # A repeated pattern: every edge has partners at two turns alike.
    bars = np.arange(10) * math.radians(3.0)
    diff2 = np.concatenate([bars, bars + math.radians(1.5)])[None, :] - bars[:, None]
    ok2 = np.abs(diff2) <= math.radians(2.0)
    assert compass_consensus(diff2, ok2, math.radians(0.15)) is None
    assert compass_consensus(diff, np.zeros_like(ok), math.radians(0.15)) is None


def test_consensus_by_count_is_not_pulled_by_precise_views_of_people_in_line() -> None:
    """The reception (traced): a few precise views of lines of people 4-6
    degrees off, others of single objects far off, and many less certain
    views of the real walls near 0.5 degrees: the direction is the walls'."""
    deg = np.array([-13.5, 4.34, -33.3, -33.3, -4.14, -4.84, 37.1, -44.0, -6.29, 1.60])
    sds = np.array([0.67, 1.23, 0.79, 0.82, 1.15, 1.22, 1.12, 1.19, 0.98, 1.01])
    walls = np.array([0.18, 0.85, 0.44, 0.76, 0.57, 0.46, -1.27])
    phi = np.radians(np.concatenate([deg, walls])) % (0.5 * math.pi)
    var = np.radians(np.concatenate([sds, np.full(walls.size, 3.1)])) ** 2
    got, n = consensus_views(phi, var, 0.5 * math.pi, by_count=True)
    err = (math.degrees(got) + 45.0) % 90.0 - 45.0
    assert err == pytest.approx(0.5, abs=0.5)
    assert n >= walls.size  # agreeing with the result, not with the first mode
