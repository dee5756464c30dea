"""Wall model: spine clustering, door rules, accumulation and the heading correction."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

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
    main_direction,
    robust_line,
)
from tests.mapping.support import image_order, make_matches, wall_points


@pytest.fixture(scope="module")
def head(config: Config) -> TrinocularHead:
    return TrinocularHead.from_config(config.rig)


@pytest.fixture(scope="module")
def cfg(config: Config) -> WallModelConfig:
    return config.mapping.walls


def hallway_points(pose: SE2, x_end: float = 9.0, step: float = 0.35) -> np.ndarray:
    """World points of a hallway (walls y = 0 and y = 2.4) seen from ``pose``, robot frame."""
    world = np.concatenate(
        [wall_points(2.4, pose.x + 1.6, x_end, step), wall_points(0.0, pose.x + 1.6, x_end, step)]
    )
    return pose.apply_inverse(world)


def crossing_dissimilar(head: TrinocularHead, pts: np.ndarray) -> np.ndarray:
    """Ribbon similarities (image order): alike along a wall, different across
    the hallway (where neighbouring matches lie on different walls)."""
    order = image_order(head, pts)
    side = pts[order, 1] > 0.0
    return np.where(side[1:] == side[:-1], 0.9, 0.1)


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
        out = mapper.update(make_matches(head, pts, t=t0 + 0.1 * k, **kw), odom, t0 + 0.1 * k)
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
