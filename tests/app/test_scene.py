"""Meshes of the world and the robot (no viser, no browser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from app.scene import (
    MAP_FREE_RGB,
    MAP_SOLID_RGB,
    boxes_mesh,
    map_floor_image,
    map_wall_cells,
    map_wall_mesh,
    robot_parts,
    solid_mask,
    solid_rectangles,
    world_parts,
)
from robot.core.camera import Rig
from tests.app.support import map_world, small_world


def ray_hits(mesh, origin, direction) -> bool:
    """Whether the ray from ``origin`` along ``direction`` hits a triangle of ``mesh``
    within one metre (Moller-Trumbore)."""
    tri = np.asarray(mesh.triangles)
    o, d = np.asarray(origin, float), np.asarray(direction, float)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - tri[:, 0]
    u = np.einsum("ij,ij->i", s, p) * inv
    q = np.cross(s, e1)
    v = (q @ d) * inv
    t = np.einsum("ij,ij->i", e2, q) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0) & (t < 1.0)
    return bool(hit.any())


def parts_by_group(parts):
    out: dict[str, list] = {}
    for part in parts:
        out.setdefault(part.name.split("/")[0], []).append(part)
    return out


def test_world_parts_cover_every_kind_of_thing() -> None:
    parts = world_parts(small_world())
    groups = parts_by_group(parts)
    assert set(groups) == {"floor", "walls", "doors", "pillars", "furniture", "people", "home_base"}
    names = [p.name for p in parts]
    assert len(names) == len(set(names))
    for part in parts:
        assert len(part.mesh.faces) > 0
        assert np.isfinite(part.mesh.vertices).all()
    # Grouped by colour: a handful of nodes, not one per object.
    assert len(parts) <= 16


def test_floor_top_is_at_zero_and_covers_the_world() -> None:
    world = small_world()
    floor = parts_by_group(world_parts(world))["floor"][0].mesh
    lo, hi = floor.bounds
    assert hi[2] == pytest.approx(0.0)
    xmin, ymin, xmax, ymax = world.bounds()
    assert lo[0] < xmin and lo[1] < ymin and hi[0] > xmax and hi[1] > ymax
    assert floor.visual is not None


def test_door_gap_is_open_below_the_lintel_and_closed_above() -> None:
    world = small_world()
    walls = [p.mesh for p in parts_by_group(world_parts(world))["walls"]]
    door = world.doors[0]
    gap = door.gap_segment()
    mid = gap.mean(axis=0)
    # Inner wall runs along +y at x = 5: probe across it, through the doorway.
    start_low = (mid[0] - 0.5, mid[1], 1.0)
    start_high = (mid[0] - 0.5, mid[1], door.height + 0.2)
    start_wall = (mid[0] - 0.5, 4.5, 1.0)
    assert not any(ray_hits(m, start_low, (1.0, 0.0, 0.0)) for m in walls)
    assert any(ray_hits(m, start_high, (1.0, 0.0, 0.0)) for m in walls)
    assert any(ray_hits(m, start_wall, (1.0, 0.0, 0.0)) for m in walls)


def test_door_leaf_stands_at_its_opening_angle() -> None:
    world = small_world()
    door = world.doors[0]
    leaf = parts_by_group(world_parts(world))["doors"][0].mesh
    free_end = door.leaf_segment()[1]
    # The leaf's free end is a vertex region of the mesh (within the leaf thickness).
    d = np.linalg.norm(leaf.vertices[:, :2] - free_end, axis=1)
    assert d.min() < 0.05
    assert leaf.bounds[1][2] == pytest.approx(door.height)


def test_people_have_a_skin_coloured_head_on_top() -> None:
    world = small_world()
    people = parts_by_group(world_parts(world))["people"]
    skin = [p for p in people if p.color == world.people[0].skin]
    assert len(skin) == 1
    top = skin[0].mesh.bounds[1][2]
    assert top == pytest.approx(world.people[0].height, abs=1e-6)
    # Everything else of the people is below the shoulders.
    others = [p for p in people if p.color != world.people[0].skin]
    assert max(p.mesh.bounds[1][2] for p in others) <= world.people[0].shoulder_height + 1e-6


def test_glass_is_transparent_and_furniture_tops_have_their_colour() -> None:
    world = small_world()
    furniture = parts_by_group(world_parts(world))["furniture"]
    assert any(p.opacity is not None for p in furniture)  # the display case
    assert any(p.color == world.boxes[0].top.rgb for p in furniture)


def test_boxes_mesh_rotates_and_places_boxes() -> None:
    mesh = boxes_mesh(
        np.array([[1.0, 2.0, 0.5]]), np.array([[2.0, 1.0, 1.0]]), np.array([math.pi / 2.0])
    )
    lo, hi = mesh.bounds
    np.testing.assert_allclose(hi - lo, [1.0, 2.0, 1.0], atol=1e-9)
    np.testing.assert_allclose((lo + hi) / 2.0, [1.0, 2.0, 0.5], atol=1e-9)
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(2.0)


def test_boxes_mesh_bad_input() -> None:
    with pytest.raises(ValueError, match="boxes_mesh"):
        boxes_mesh(np.zeros((2, 3)), np.ones((1, 3)), np.zeros(2))


@pytest.mark.parametrize("seed", range(5))
def test_solid_rectangles_cover_the_mask_exactly(seed: int) -> None:
    rng = np.random.default_rng(seed)
    mask = rng.random((37, 53)) < 0.4
    mask[5:20, 10:40] = True
    rects = solid_rectangles(mask)
    cover = np.zeros(mask.shape, dtype=int)
    for r0, c0, r1, c1 in rects:
        assert r0 < r1 and c0 < c1
        cover[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(cover, mask.astype(int))


def test_solid_rectangles_merge_rows_and_reject_bad_masks() -> None:
    mask = np.zeros((10, 10), bool)
    mask[2:8, 3:6] = True
    np.testing.assert_array_equal(solid_rectangles(mask), [[2, 3, 8, 6]])
    assert solid_rectangles(np.zeros((4, 4), bool)).shape == (0, 4)
    with pytest.raises(ValueError, match="2D"):
        solid_rectangles(np.zeros(5, bool))


def test_map_walls_are_the_skin_of_the_solid_cells() -> None:
    world = map_world()
    grid = world.solid
    solid = solid_mask(grid)
    assert solid[45, 70]  # unknown cells count as solid
    skin = map_wall_cells(grid)
    assert not (skin & ~solid).any()
    assert skin[20, 30] and skin[0, 0]
    # Deep inside the unknown block there is no wall to draw.
    assert not skin[59, 79]
    mesh = map_wall_mesh(grid, world.ceiling_height)
    assert mesh is not None
    lo, hi = mesh.bounds
    assert lo[2] == pytest.approx(0.0) and hi[2] == pytest.approx(world.ceiling_height)
    ox, oy, _ = grid.origin
    assert lo[0] == pytest.approx(ox) and lo[1] == pytest.approx(oy)
    # The rim of the block at rows 20-30, cols 30-50 stands to the ceiling.
    rim = grid.cell_centers(np.array([21]), np.array([31]))[0]
    assert not ray_hits(mesh, (rim[0], rim[1], 5.0), (0.0, 0.0, -1.0))  # 5 m above: too far
    assert ray_hits(mesh, (rim[0], rim[1], world.ceiling_height + 0.5), (0.0, 0.0, -1.0))
    free = grid.cell_centers(np.array([10]), np.array([10]))[0]
    assert not ray_hits(mesh, (free[0], free[1], 1.0), (0.0, 0.0, -1.0))


def test_map_floor_image_rows_run_along_plus_y() -> None:
    world = map_world()
    grid = world.solid
    img = map_floor_image(grid)
    h, w = grid.shape
    k = img.image.shape[0] // h
    assert img.image.shape == (h * k, w * k, 3) and k >= 1
    assert tuple(img.image[25 * k, 40 * k]) == MAP_SOLID_RGB
    assert tuple(img.image[10 * k, 10 * k]) == MAP_FREE_RGB
    assert img.width == pytest.approx(w * grid.resolution)
    assert img.height == pytest.approx(h * grid.resolution)
    ox, oy, _ = grid.origin
    assert img.center[:2] == pytest.approx((ox + img.width / 2.0, oy + img.height / 2.0))


def test_big_map_becomes_few_rectangles() -> None:
    """A building-sized grid merges into far fewer boxes than cells."""
    world = map_world(shape=(400, 500))
    skin = map_wall_cells(world.solid)
    rects = solid_rectangles(skin)
    assert len(rects) < skin.sum() / 10


def test_robot_parts_match_the_rig(config) -> None:
    rig = Rig.from_config(config.rig)
    parts = robot_parts(config.body, rig)
    groups = parts_by_group(parts)
    assert {"base", "mast", "head", "tray", "heading"} <= set(groups)
    base = groups["base"][0].mesh
    lo, hi = base.bounds
    assert hi[0] - lo[0] == pytest.approx(2 * config.body.radius, rel=0.01)
    head_top = max(p.mesh.bounds[1][2] for p in groups["head"])
    cam_z = max(rig.stereo.reference.mount.z, rig.colour.mount.z)
    assert head_top > cam_z
    heading_x = max(p.mesh.bounds[1][0] for p in groups["heading"])
    assert heading_x > 0.8 * config.body.radius  # points forward (+x)
    assert min(p.mesh.bounds[0][0] for p in groups["heading"]) > 0.0
