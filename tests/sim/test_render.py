"""The 2.5D renderer against geometry: walls, boxes, people, floor, grids, stereo."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robot.core.camera import Rig
from robot.core.config import Config, SimConfig
from robot.core.errors import InputError
from robot.core.geometry import SE2
from robot.core.gridmap import GridMap
from robot.sim.render import Renderer, RenderError, _k_shade, _visible_runs
from robot.sim.world import Box, Door, Person, Pillar, Surface, Wall, World

POSTERS = Surface("posters", 170.0, (185, 175, 155), 3)
PANELS = Surface("panels", 150.0, (160, 160, 150), 4)
ORIGIN = SE2(0.0, 0.0, 0.0)


# --------------------------------------------------------------------------- helpers


def quiet(config: Config) -> SimConfig:
    """Simulator settings without noise or brightness change."""
    return dataclasses.replace(config.sim, image_noise=0.0, brightness_change=0.0)


def cross_wall(
    x: float,
    y_left: float = 10.0,
    y_right: float = -10.0,
    height: float = 2.6,
    name: str = "w",
    surface: Surface = POSTERS,
    thickness: float = 0.0,
) -> Wall:
    """A wall across the robot's view at world x, from y_left to y_right (a plane when
    ``thickness`` is 0; otherwise its faces lie thickness/2 either side of x)."""
    return Wall(name, np.array([[x, y_left], [x, y_right]]), height, surface, thickness)


def world_of(*walls: Wall, **kw: Any) -> World:
    """A test world with these walls (and any other World fields), 2.6 m ceiling."""
    return World("test", "test", ORIGIN, walls=walls, ceiling_height=2.6, **kw)


def with_door(wall: Wall, offset: float, width: float, height: float, open_deg: float) -> Door:
    """A door in ``wall`` with hinge and closed angle derived as the loader does."""
    a, b = wall.points[0], wall.points[1]
    u = (b - a) / np.linalg.norm(b - a)
    hinge = a + offset * u
    return Door(
        "d",
        wall.name,
        offset,
        width,
        height,
        open_deg,
        True,
        Surface("door", 80.0, (110, 80, 50), 1),
        (float(hinge[0]), float(hinge[1])),
        math.atan2(float(u[1]), float(u[0])),
    )


def sad_disparity(
    ref: np.ndarray, other: np.ndarray, u: int, v: int, axis: int, max_d: int = 24, half: int = 5
) -> float:
    """Sub-pixel shift of the (2 half + 1)^2 patch at (u, v) of ``ref`` in ``other``:
    along -columns (axis 1, right camera) or +rows (axis 0, top camera).
    Integer argmin of the SAD refined by the equiangular (V) fit."""
    a = ref.astype(np.float64)
    b = other.astype(np.float64)
    patch = a[v - half : v + half + 1, u - half : u + half + 1]
    costs = []
    for d in range(max_d + 1):
        if axis == 1:
            cand = b[v - half : v + half + 1, u - half - d : u + half + 1 - d]
        else:
            cand = b[v - half + d : v + half + 1 + d, u - half : u + half + 1]
        costs.append(np.abs(patch - cand).sum())
    c = np.array(costs)
    i = int(np.argmin(c))
    if 0 < i < max_d:
        c0, c1, c2 = c[i - 1], c[i], c[i + 1]
        return i + (c0 - c2) / (2.0 * max(c0 - c1, c2 - c1, 1e-9))
    return float(i)


@pytest.fixture(scope="module")
def rig(config: Config) -> Rig:
    return Rig.from_config(config.rig)


# --------------------------------------------------------------------------- walls


def test_thick_wall_is_seen_at_its_face_and_end(config: Config, rig: Rig) -> None:
    """Walls are rendered where the robot collides with them: at their faces,
    thickness/2 from the centre line, with a face across each open end."""
    cam = rig.stereo.reference
    k, m = cam.intrinsics, cam.mount
    centre = int(round(k.cx)), int(round(k.cy))
    across = cross_wall(m.x + 3.0, thickness=0.2)
    r = Renderer(world_of(across), rig, quiet(config))
    assert r.depth("ref", ORIGIN)[centre[1], centre[0]] == pytest.approx(2.9, abs=1e-4)
    # A wall running straight away from the camera: the ray along it hits its end face.
    pose = SE2(0.0, -m.y, 0.0)
    along = Wall("a", np.array([[m.x + 2.0, 0.0], [m.x + 6.0, 0.0]]), 2.6, POSTERS, 0.2)
    r = Renderer(world_of(along), rig, quiet(config))
    assert r.depth("ref", pose)[centre[1], centre[0]] == pytest.approx(2.0, abs=1e-4)


def test_wall_at_known_distance_has_expected_columns_rows_and_depth(
    config: Config, rig: Rig
) -> None:
    z, top = 2.4, 1.5
    cam = rig.stereo.reference
    k, m = cam.intrinsics, cam.mount
    wall = cross_wall(m.x + z, 0.5, -0.3, height=top)
    r = Renderer(world_of(wall), rig, quiet(config))
    depth = r.depth("ref", ORIGIN)
    assert depth.shape == (k.height, k.width) and depth.dtype == np.float32
    # Expected span from the pinhole model: column rays that cross the wall,
    # rows whose height lies on it.
    u = np.arange(k.width)
    lateral = m.y + z * (k.cx - u) / k.fx
    cols = (lateral <= 0.5) & (lateral >= -0.3)
    v = np.arange(k.height)
    height = m.z - (v - k.cy) * z / k.fy
    rows = (height >= 0.0) & (height < top)
    expected = rows[:, None] & cols[None, :]
    seen = np.abs(depth - z) < 1e-4
    assert np.array_equal(seen, expected)
    assert cols.sum() == 53 and rows.sum() == 100  # columns 131..183, rows 37..136
    # The grey image shows the wall's texture there, the floor below it.
    img = r.grey("ref", ORIGIN, 0.0, np.random.default_rng(0))
    assert img.dtype == np.uint8 and img.shape == (k.height, k.width)
    assert img[expected].std() > 5.0


def test_oblique_wall_depth_equals_ray_plane_intersection(config: Config, rig: Rig) -> None:
    wall = Wall("w", np.array([[4.0, -3.0], [1.5, 3.0]]), 2.6, PANELS, 0.0)
    r = Renderer(world_of(wall), rig, quiet(config))
    cam = rig.stereo.reference
    k, m = cam.intrinsics, cam.mount
    depth = r.depth("ref", ORIGIN).astype(np.float64)
    # Camera frame seen from above: forward X, left Y; the ray of column u is (t, t a_u).
    a = (k.cx - np.arange(k.width)) / k.fx
    p0 = np.array([4.0 - m.x, -3.0 - m.y])
    e = np.array([1.5 - 4.0, 3.0 + 3.0])
    s = (p0[1] - a * p0[0]) / (a * e[0] - e[1])
    t = p0[0] + s * e[0]
    hit = (s >= 0) & (s <= 1) & (t > 0)
    row = int(k.cy) - 20  # above the horizon: only the wall or the ceiling
    assert hit.sum() > 200
    np.testing.assert_allclose(depth[row, hit], t[hit], rtol=1e-5)


@pytest.mark.parametrize("z", [2.4, 1.6, 3.2])
def test_right_image_disparity_is_fx_b_over_z(config: Config, rig: Rig, z: float) -> None:
    head = rig.stereo
    r = Renderer(world_of(cross_wall(head.reference.mount.x + z)), rig, quiet(config))
    views = r.render(ORIGIN, 0.0, np.random.default_rng(0))
    expected = float(head.disparity_from_depth(z))
    assert expected == pytest.approx(round(expected))  # integer disparities: argmin is exact
    depth = r.depth("ref", views.cast)
    for u, v in [(80, 30), (160, 50), (230, 70), (120, 90), (200, 20)]:
        assert depth[v, u] == pytest.approx(z, abs=1e-5)
        d = sad_disparity(views.ref, views.right, u, v, axis=1)
        assert abs(d - expected) <= 0.25, (u, v, d, expected)


def test_fractional_disparity_within_a_quarter_pixel(config: Config, rig: Rig) -> None:
    head = rig.stereo
    z = 2.0
    r = Renderer(world_of(cross_wall(head.reference.mount.x + z)), rig, quiet(config))
    views = r.render(ORIGIN, 0.0, np.random.default_rng(0))
    expected = float(head.disparity_from_depth(z))  # 9.6 px
    ds = [
        sad_disparity(views.ref, views.right, u, v, axis=1)
        for u, v in [(80, 30), (130, 45), (230, 70), (120, 90), (200, 20), (260, 35)]
    ]
    assert abs(float(np.median(ds)) - expected) <= 0.25, ds


def test_top_camera_sees_the_wall_shifted_down_by_fy_b_over_z(config: Config, rig: Rig) -> None:
    head = rig.stereo
    assert head.top is not None
    z = 2.4
    r = Renderer(world_of(cross_wall(head.reference.mount.x + z)), rig, quiet(config))
    views = r.render(ORIGIN, 0.0, np.random.default_rng(0))
    assert views.top is not None
    expected = head.intrinsics.fy * head.baseline_top / z  # 8 rows
    for u, v in [(100, 30), (160, 45), (220, 60), (60, 20)]:
        d = sad_disparity(views.ref, views.top, u, v, axis=0)
        assert abs(d - expected) <= 0.25, (u, v, d)
    # Depth of the top camera: the same wall, the same Z.
    assert r.depth("top", views.cast)[30, 160] == pytest.approx(z, abs=1e-5)


def test_open_door_shows_lintel_above_and_the_room_beyond(config: Config, rig: Rig) -> None:
    m = rig.stereo.reference.mount
    z = 4.0
    wall = cross_wall(m.x + z, 5.0, -5.0)
    door = with_door(wall, 5.0 - m.y - 0.5, 1.0, 2.05, 90.0)  # centred on the camera's column
    far = cross_wall(m.x + 8.0, 5.0, -5.0, name="far")
    r = Renderer(world_of(wall, far, doors=(door,)), rig, quiet(config))
    depth = r.depth("ref", ORIGIN)
    k = rig.stereo.intrinsics
    col = int(round(k.cx))
    lintel_row = k.cy - k.fy * (door.height - m.z) / z  # 24
    rows = np.arange(k.height)
    wall_top_row = k.cy - k.fy * (2.6 - m.z) / z  # above it the ceiling is nearer
    lintel = (rows > wall_top_row) & (rows < lintel_row - 0.5)
    assert lintel.sum() >= 20
    assert np.all(np.abs(depth[lintel, col] - z) < 1e-4)
    # Through the doorway: the far wall where it is below the ceiling and above the floor.
    far_top_row = k.cy - k.fy * (2.6 - m.z) / 8.0
    beyond = (rows > max(lintel_row, far_top_row) + 0.5) & (rows < k.cy + k.fy * m.z / 8.0 - 1)
    assert beyond.sum() >= 40
    assert np.all(np.abs(depth[beyond, col] - 8.0) < 1e-4)
    # The wall beside the door (1 m left of it) is solid from floor to ceiling.
    u_side = int(round(k.cx - k.fx * (1.0 - m.y) / z))
    side = (rows > wall_top_row) & (rows < k.cy + k.fy * m.z / z)
    assert np.all(np.abs(depth[side, u_side] - z) < 1e-4)


# --------------------------------------------------------------------------- objects


def test_box_top_is_seen_from_above_between_entry_and_exit(config: Config, rig: Rig) -> None:
    m = rig.stereo.reference.mount
    k = rig.stereo.intrinsics
    h = 0.75
    box = Box(
        "table",
        "table",
        (2.4, m.y),
        (0.8, 2.0),
        0.0,
        h,
        Surface("wood", 120.0),
        Surface("plain", 200.0),
    )
    r = Renderer(world_of(cross_wall(m.x + 6.0), boxes=(box,)), rig, quiet(config))
    depth = r.depth("ref", ORIGIN).astype(np.float64)
    col = int(round(k.cx))
    t_in, t_out = 2.0 - m.x, 2.8 - m.x
    v_top_far = k.cy + k.fy * (m.z - h) / t_out
    v_top_near = k.cy + k.fy * (m.z - h) / t_in
    v_bottom = k.cy + k.fy * m.z / t_in
    rows = np.arange(k.height)
    top = (rows > v_top_far) & (rows <= v_top_near)
    front = (rows > v_top_near) & (rows <= v_bottom)
    assert top.sum() >= 8 and front.sum() >= 50
    plane = k.fy * (m.z - h) / (rows[top] - k.cy)
    np.testing.assert_allclose(depth[top, col], plane, rtol=1e-5)
    assert np.all((depth[top, col] >= t_in - 1e-4) & (depth[top, col] <= t_out + 1e-4))
    np.testing.assert_allclose(depth[front, col], t_in, rtol=1e-5)
    # Above the box the far wall is visible again.
    assert depth[int(v_top_far) - 2, col] == pytest.approx(6.0, abs=1e-4)
    # A box taller than the camera shows no top: its front face goes above the horizon.
    tall = dataclasses.replace(box, height=1.4)
    r2 = Renderer(world_of(cross_wall(m.x + 6.0), boxes=(tall,)), rig, quiet(config))
    d2 = r2.depth("ref", ORIGIN)
    assert d2[int(k.cy), col] == pytest.approx(t_in, abs=1e-4)


def test_pillar_depth_is_the_circle_entry(config: Config, rig: Rig) -> None:
    m = rig.stereo.reference.mount
    k = rig.stereo.intrinsics
    pillar = Pillar("p", (3.0, m.y), 0.3, 2.6, Surface("plain", 230.0))
    r = Renderer(world_of(cross_wall(m.x + 8.0), pillars=(pillar,)), rig, quiet(config))
    depth = r.depth("ref", ORIGIN).astype(np.float64)
    a = (k.cx - np.arange(k.width)) / k.fx
    cx = 3.0 - m.x
    q = 1 + a * a
    disc = cx * cx - q * (cx * cx - 0.09)
    hit = disc > 0
    t_in = (cx - np.sqrt(np.where(hit, disc, 0))) / q
    assert 30 < hit.sum() < 38  # 2 fx r / Z columns
    np.testing.assert_allclose(depth[40, hit], t_in[hit], rtol=1e-5)
    assert np.all(np.abs(depth[40, ~hit] - 8.0) < 1e-4)


def test_person_head_is_skin_coloured_and_shirt_below(config: Config, rig: Rig) -> None:
    cam = rig.colour
    k, m = cam.intrinsics, cam.mount
    skin, shirt = (224, 172, 140), (40, 70, 160)
    person = Person("ana", (3.0, m.y), "", skin=skin, shirt=shirt, facing=math.pi)
    r = Renderer(world_of(cross_wall(m.x + 8.0), people=(person,)), rig, quiet(config))
    img = r.colour(ORIGIN, 0.0, np.random.default_rng(0))
    assert img.shape == (k.height, k.width, 3) and img.dtype == np.uint8
    z_face = 3.0 - person.head_radius - m.x
    col = int(round(k.cx))

    def row(zw: float, depth: float) -> int:
        return int(round(k.cy - k.fy * (zw - m.z) / depth))

    chin = person.shoulder_height
    head = img[row(chin + 0.16, z_face) : row(chin + 0.01, z_face), col - 2 : col + 3]
    med = np.median(head.reshape(-1, 3).astype(float), axis=0)
    assert med[0] > med[1] > med[2]
    assert med[0] / med[1] == pytest.approx(skin[0] / skin[1], rel=0.08)
    assert med[1] / med[2] == pytest.approx(skin[1] / skin[2], rel=0.08)
    z_body = 3.0 - person.radius - m.x
    torso = img[row(chin - 0.1, z_body) : row(chin - 0.3, z_body), col - 4 : col - 1]
    tmed = np.median(torso.reshape(-1, 3).astype(float), axis=0)
    assert tmed[2] > tmed[1] > tmed[0]  # blue shirt
    # Depth of the stereo camera at the face: the head's front.
    depth = r.depth("ref", ORIGIN)
    ref = rig.stereo.reference
    v_head = int(round(ref.intrinsics.cy - ref.intrinsics.fy * (chin + 0.1 - ref.mount.z) / z_face))
    assert depth[v_head, col] == pytest.approx(z_face, abs=0.01)


def test_nearer_person_hides_the_farther_one(config: Config, rig: Rig) -> None:
    m = rig.stereo.reference.mount
    k = rig.stereo.intrinsics
    people = tuple(Person(f"p{i}", (x, m.y), "g") for i, x in enumerate((5.0, 3.0, 4.0)))
    r = Renderer(world_of(cross_wall(m.x + 8.0), people=people), rig, quiet(config))
    depth = r.depth("ref", ORIGIN)
    col = int(round(k.cx))
    assert depth[int(k.cy), col] == pytest.approx(3.0 - 0.22 - m.x, abs=1e-3)


# --------------------------------------------------------------------------- floor, ceiling


def test_floor_and_ceiling_rows_map_to_their_distance(config: Config, rig: Rig) -> None:
    r = Renderer(world_of(), rig, quiet(config))
    k = rig.stereo.intrinsics
    zc = rig.stereo.reference.mount.z
    depth = r.depth("ref", ORIGIN).astype(np.float64)
    v = np.arange(k.height, dtype=np.float64)
    below = v > k.cy
    above = v < k.cy
    np.testing.assert_allclose(depth[below, 100], k.fy * zc / (v[below] - k.cy), rtol=1e-5)
    np.testing.assert_allclose(depth[above, 100], k.fy * (2.6 - zc) / (k.cy - v[above]), rtol=1e-5)
    assert np.isinf(depth[int(k.cy), 100])  # the horizon row sees the floor at infinity


def test_floor_texture_is_anchored_to_the_world(config: Config, rig: Rig) -> None:
    """Moving 0.5 m forward, a floor point seen at depth Z is then seen at Z - 0.5."""
    r = Renderer(world_of(), rig, quiet(config))
    k = rig.stereo.intrinsics
    zc = rig.stereo.reference.mount.z
    rng = np.random.default_rng(0)
    col = int(round(k.cx))
    a = r.grey("ref", ORIGIN, 0.0, rng)[:, col].astype(float)
    b = r.grey("ref", SE2(0.5, 0.0, 0.0), 0.0, rng)[:, col].astype(float)
    zb = np.linspace(1.1, 1.35, 60)
    vb = k.cy + k.fy * zc / zb
    va = k.cy + k.fy * zc / (zb + 0.5)
    rows = np.arange(k.height)
    pa, pb = np.interp(va, rows, a), np.interp(vb, rows, b)
    assert np.corrcoef(pa, pb)[0, 1] > 0.85


# --------------------------------------------------------------------------- grid worlds


def test_grid_world_wall_depth_and_disparity(config: Config, rig: Rig) -> None:
    res = 0.05
    cells = np.zeros((100, 200), np.int8)
    m = rig.stereo.reference.mount
    x_wall = m.x + 2.4
    j = int(round((x_wall + 2.5) / res))
    cells[:, j:] = 100
    grid = GridMap(cells, res, (-2.5, -2.5, 0.0))
    world = World("grid", "test", ORIGIN, solid=grid, ceiling_height=2.6)
    r = Renderer(world, rig, quiet(config))
    views = r.render(ORIGIN, 0.0, np.random.default_rng(0))
    depth = r.depth("ref", views.cast)
    k = rig.stereo.intrinsics
    # The wall is perpendicular to the optical axis: the same depth in every column.
    np.testing.assert_allclose(depth[int(k.cy) - 10], 2.4, atol=1e-5)
    for u, v in [(100, 40), (160, 30), (220, 50)]:
        assert abs(sad_disparity(views.ref, views.right, u, v, axis=1) - 8.0) <= 0.25
    # Turned 60 degrees left the side of the grid (y = 2.5, outside counts as solid) is seen.
    d2 = r.depth("ref", SE2(0.0, 0.0, math.radians(60)))
    assert np.all(np.isfinite(d2[int(k.cy) - 10]))


# --------------------------------------------------------------------------- noise, errors


@pytest.mark.parametrize("supersample", [1, 5])
def test_same_seed_same_images_other_seed_other_noise(
    config: Config, rig: Rig, supersample: int
) -> None:
    sim = dataclasses.replace(
        config.sim, image_noise=2.0, brightness_change=0.0, supersample=supersample
    )
    world = world_of(cross_wall(3.0), cross_wall(1.5, y_left=0.0, name="n", surface=PANELS))
    r = Renderer(world, rig, sim)
    a = r.render(ORIGIN, 0.0, np.random.default_rng(7))
    b = r.render(ORIGIN, 0.0, np.random.default_rng(7))
    c = r.render(ORIGIN, 0.0, np.random.default_rng(8))
    for name in ("ref", "right", "top", "colour"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
        assert not np.array_equal(getattr(a, name), getattr(c, name))
    clean_sim = dataclasses.replace(quiet(config), supersample=supersample)
    clean = Renderer(world, rig, clean_sim).grey("ref", ORIGIN, 0.0, np.random.default_rng(0))
    noise = a.ref.astype(float) - clean.astype(float)
    assert noise.std() == pytest.approx(2.0, rel=0.15)
    assert abs(noise.mean()) < 0.2


def test_brightness_change_follows_the_time(config: Config, rig: Rig) -> None:
    sim = dataclasses.replace(
        config.sim, image_noise=0.0, brightness_change=0.2, brightness_period=60.0
    )
    r = Renderer(world_of(cross_wall(3.0, surface=PANELS)), rig, sim)
    rng = np.random.default_rng(0)
    base = r.grey("ref", ORIGIN, 0.0, rng).astype(float)
    bright = r.grey("ref", ORIGIN, 15.0, rng).astype(float)
    dark = r.grey("ref", ORIGIN, 45.0, rng).astype(float)
    ok = (base > 20) & (base < 200)
    assert float(np.median(bright[ok] / base[ok])) == pytest.approx(1.2, abs=0.02)
    assert float(np.median(dark[ok] / base[ok])) == pytest.approx(0.8, abs=0.02)


def test_pitched_camera_is_refused_with_a_clear_error(config: Config) -> None:
    stereo = dataclasses.replace(
        config.rig.stereo, camera=dataclasses.replace(config.rig.stereo.camera, pitch_deg=5.0)
    )
    rig = Rig.from_config(dataclasses.replace(config.rig, stereo=stereo))
    with pytest.raises(RenderError, match=r"camera ref: pitch 5.0 deg.*level cameras only"):
        Renderer(world_of(), rig, quiet(config))
    assert issubclass(RenderError, InputError)


def test_bad_image_size_and_camera_height_are_refused(config: Config) -> None:
    colour = dataclasses.replace(config.rig.colour, width=4, height=3)
    rig = Rig.from_config(dataclasses.replace(config.rig, colour=colour))
    with pytest.raises(RenderError, match=r"camera colour: image size 4x3"):
        Renderer(world_of(), rig, quiet(config))
    high = dataclasses.replace(config.rig.colour, position=(0.1, 0.0, 3.0))
    rig = Rig.from_config(dataclasses.replace(config.rig, colour=high))
    with pytest.raises(RenderError, match=r"height 3.00 m must be between the floor"):
        Renderer(world_of(), rig, quiet(config))


def test_unknown_camera_and_bad_pose_are_refused(config: Config, rig: Rig) -> None:
    r = Renderer(world_of(cross_wall(3.0)), rig, quiet(config))
    with pytest.raises(ValueError, match="unknown camera 'left'"):
        r.depth("left", ORIGIN)
    with pytest.raises(ValueError, match="use colour"):
        r.grey("colour", ORIGIN, 0.0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="pose must be an SE2"):
        r.cast((0.0, 0.0, 0.0))  # type: ignore[arg-type]


# --------------------------------------------------------------------------- internals, worlds


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 6),
    st.integers(1, 5),
    st.integers(0, 40),
    st.data(),
)
def test_run_length_layers_match_painting_far_to_near(
    k: int, w: int, split: int, data: st.DataObject
) -> None:
    h = 40
    start = np.array(
        data.draw(st.lists(st.integers(0, h), min_size=k * w, max_size=k * w)), np.int32
    ).reshape(k, w)
    span = np.array(
        data.draw(st.lists(st.integers(0, h), min_size=k * w, max_size=k * w)), np.int32
    ).reshape(k, w)
    stop = np.minimum(start + span, h).astype(np.int32)
    cell, counts = _visible_runs(start, stop, k, h, split)
    got = np.repeat(cell, counts).reshape(w, h).T
    # Painter's algorithm: background, then layers from far (k - 1) to near (0).
    want = np.where(np.arange(h)[:, None] >= split, k, k + 1) * np.ones((1, w), int)
    for layer in range(k - 1, -1, -1):
        for u in range(w):
            want[start[layer, u] : stop[layer, u], u] = layer
    want = want * w + np.arange(w)[None, :]
    assert np.array_equal(got, want)


@pytest.mark.parametrize("name", ["hallway", "office", "reception"])
def test_built_in_worlds_render_at_their_start(config: Config, rig: Rig, name: str) -> None:
    from robot.sim.worldfile import load_world

    world = load_world(name)
    r = Renderer(world, rig, config.sim)
    views = r.render(world.start, 0.0, np.random.default_rng(0))
    k = rig.stereo.intrinsics
    for img in (views.ref, views.right, views.top):
        assert img is not None and img.shape == (k.height, k.width) and img.dtype == np.uint8
        assert 10.0 < img.std() < 90.0
    assert views.colour.shape == (rig.colour.intrinsics.height, rig.colour.intrinsics.width, 3)
    depth = r.depth("ref", views.cast)
    # Inside a closed building every pixel above the floor horizon meets something.
    assert np.isfinite(depth[: int(k.cy) - 1]).all()
    assert float(depth[depth < np.inf].min()) > 0.0


@pytest.mark.parametrize("name", ["hallway", "reception"])
def test_compiled_pixel_maps_equal_the_numpy_reference(config: Config, rig: Rig, name: str) -> None:
    """The compiled per-pixel lookup is the numpy implementation bit for bit
    (every camera, poses all over the world, box and person tops included)."""
    from robot.sim.worldfile import load_world

    world = load_world(name)
    r = Renderer(world, rig, dataclasses.replace(config.sim, supersample=5))
    pts = np.concatenate([np.asarray(w.points, float) for w in world.walls])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    rng = np.random.default_rng(7)
    tops = fine = 0
    for _ in range(25):
        x, y = rng.uniform(lo, hi)
        rc = r.cast(SE2(float(x), float(y), float(rng.uniform(-math.pi, math.pi))))
        cases = [(rc, r._view(cam)) for cam in r.camera_names]
        if rc.fine is not None:  # and the sub-pixel rays of the edge pixels
            for cam in r.camera_names:
                view = r._view(cam)
                width = rc.fine.rays[view.group].size
                if width:
                    cases.append((rc.fine.cast, dataclasses.replace(view, width=width)))
                    fine += 1
        for cast, view in cases:
            want = r._maps_numpy(cast, view)
            got = r._maps_compiled(cast, view)
            tops += got.top_px.size
            for f in ("mapx", "mapy", "gain", "is_h", "t_pix", "top_px", "top_depth"):
                a, b = getattr(want, f), getattr(got, f)
                assert a.dtype == b.dtype and a.shape == b.shape, f
                assert np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f
    assert fine > 0
    if name == "reception":
        assert tops > 0  # the people's heads and the tables are seen from above


def test_compiled_shading_equals_the_opencv_steps() -> None:
    """_k_shade is cv2.multiply by each pixel's gain (a table row per pixel), the
    noise, cv2.max and cv2.convertScaleAbs, bit for bit."""
    rng = np.random.default_rng(3)
    h, w, rows = 60, 80, 5
    img = rng.integers(0, 256, (h, w)).astype(np.uint8)
    img[0, :4] = (0, 255, 128, 1)
    table = (rng.random((rows, w)) * 1.4).astype(np.float32)
    table[0, :4] = (0.0, 1.2, 0.5, 0.5)  # saturation and exact halves (round to even)
    label = rng.integers(0, rows, (w, h)).astype(np.int16)
    label[:4, 0] = 0
    gain = table[label.T, np.arange(w)[None, :]]
    noise = (8.0 * rng.standard_normal(img.size)).astype(np.float32)
    noise[:4] = (-3.0, 0.0, 0.0, 1.0)
    for n in (noise, noise[:0]):
        want = cv2.multiply(img, gain, dtype=cv2.CV_32F)
        if n.size:
            want += n.reshape(img.shape)
        want = cv2.convertScaleAbs(cv2.max(want, 0.0))
        got = np.empty_like(img)
        _k_shade(img, label, table, n, got)
        assert np.array_equal(got, want)


def occluding_edge_track(config: Config, rig: Rig, supersample: int) -> np.ndarray:
    """Error (px) of the detected position of an occluding edge (a dark wall's end
    before a bright far wall) while the camera slides sideways by 1/8 pixel steps."""
    from robot.perception.edges import detect_image_edges

    cam = rig.stereo.reference
    k, m = cam.intrinsics, cam.mount
    near = cross_wall(m.x + 2.0, y_left=0.0, surface=Surface("plain", 60.0, (60, 60, 60), 1))
    far = cross_wall(m.x + 6.0, surface=Surface("plain", 200.0, (200, 200, 200), 2))
    sim = dataclasses.replace(quiet(config), supersample=supersample)
    r = Renderer(world_of(near, far), rig, sim)
    row = cam.horizon_row()
    errors = []
    for i in range(16):
        dy = i * (1.0 / 8.0) * 2.0 / k.fx  # 1/8 px at the near wall's 2 m
        truth = k.cx - k.fx * (0.0 - (m.y + dy)) / 2.0
        edges = detect_image_edges(
            r.grey("ref", SE2(0.0, dy, 0.0), 0.0, np.random.default_rng(0)),
            row,
            config.perception.edges,
        )
        j = int(np.argmin(np.abs(edges.positions - truth)))
        errors.append(float(edges.positions[j] - truth))
    return np.array(errors)


def test_supersampling_blends_occluding_edges_over_the_pixel(config: Config, rig: Rig) -> None:
    """One ray per column draws an occluding edge at a pixel boundary whatever
    its true position (errors up to half a pixel); four rays across the edge
    pixels blend them, so the edge moves smoothly with the camera."""
    single = occluding_edge_track(config, rig, 1)
    quad = occluding_edge_track(config, rig, 4)
    assert np.abs(single).max() > 0.3
    assert np.abs(quad).max() < 0.15
    sim = dataclasses.replace(quiet(config), supersample=4)
    r = Renderer(world_of(cross_wall(3.0)), rig, sim)
    views = r.render(ORIGIN, 0.0, np.random.default_rng(0))
    k = rig.stereo.intrinsics
    assert views.ref.shape == (k.height, k.width)
    assert views.colour.shape[:2] == (rig.colour.intrinsics.height, rig.colour.intrinsics.width)
    depth = r.depth("ref", ORIGIN)
    assert depth.shape == (k.height, k.width)
    assert depth[int(k.cy), int(k.cx)] == pytest.approx(
        3.0 - rig.stereo.reference.mount.x, abs=1e-4
    )
    assert r.camera("ref") == rig.stereo.reference


def test_sub_rays_fill_the_pixel_halves_next_to_each_discontinuity() -> None:
    from robot.sim.render import _sub_rays

    # k = 5: offsets -0.4, -0.2, 0 (the pixel's own ray), 0.2, 0.4.
    assert _sub_rays(np.array([3]), 5).tolist() == [18, 19, 20, 21]
    # k = 4: offsets -3/8, -1/8, 1/8, 3/8; pixel 4 lies between two discontinuities.
    assert _sub_rays(np.array([3, 4]), 4).tolist() == list(range(14, 22))
    assert _sub_rays(np.zeros(0, np.intp), 3).size == 0


def test_edge_pairs_are_occluding_edges_not_slanted_walls_or_round_pillars(
    config: Config, rig: Rig
) -> None:
    """Discontinuities lie where a wall ends or a pillar's silhouette is, not
    across a slanted wall or a pillar's round face."""
    from robot.sim.render import _edge_pairs

    m, k = rig.stereo.reference.mount, rig.stereo.intrinsics
    plain = Surface("plain", 90.0, (90, 90, 90), 5)
    ends = ((m.x + 2.0, m.y + 1.2), (m.x + 6.0, m.y - 0.2))
    slanted = Wall("s", np.array(ends), 2.6, plain, 0.0)
    pillar = Pillar("p", (m.x + 4.0, m.y - 1.5), 0.3, 2.6, Surface("plain", 230.0, (230,) * 3, 6))
    world = world_of(cross_wall(m.x + 9.0), slanted, pillars=(pillar,))
    r = Renderer(world, rig, dataclasses.replace(quiet(config), supersample=5))
    pairs = _edge_pairs(r.cast(ORIGIN).groups[r._view("ref").group])

    def column(bearing: float) -> float:
        return k.cx - k.fx * math.tan(bearing)

    d = math.hypot(4.0, 1.5)
    truth = [column(math.atan2(y - m.y, x - m.x)) for x, y in ends]
    truth += [column(math.atan2(-1.5, 4.0) + s * math.asin(0.3 / d)) for s in (-1, 1)]
    # Each edge lies between the centres of columns j and j + 1.
    for u in truth:
        assert int(math.floor(u)) in pairs, u
    # None inside the slanted wall; on the pillar only near its limbs, where
    # depth and shading curve steeply.
    assert all(min(abs(j + 0.5 - u) for u in truth) < 3.0 for j in pairs), pairs
    inside = truth[:2]
    assert not any(min(inside) + 1 < j < max(inside) - 2 for j in pairs)


def test_edge_supersampling_equals_casting_every_column_k_times(config: Config, rig: Rig) -> None:
    """Away from discontinuities a pixel sees one surface, so supersampling
    only the edge pixels gives about the image that casting every pixel's k
    rays gives (up to the fine texture they average), while one ray per
    pixel is far off at the edges."""
    from robot.sim.render import RayCast, _FineCast

    m = rig.stereo.reference.mount
    near = cross_wall(
        m.x + 2.0, y_left=1.0, y_right=0.3, surface=Surface("plain", 60.0, (60,) * 3, 1)
    )
    grey = Surface("plain", 130.0, (130,) * 3, 3)
    mid = cross_wall(m.x + 4.0, y_left=-0.2, y_right=-1.0, name="m", surface=grey)
    far = cross_wall(m.x + 6.0, surface=Surface("plain", 200.0, (200,) * 3, 2))
    world = world_of(near, mid, far)
    k = 5
    r = Renderer(world, rig, dataclasses.replace(quiet(config), supersample=k))
    one = Renderer(world, rig, dataclasses.replace(quiet(config), supersample=1))
    band = slice(int(rig.stereo.intrinsics.cy) - 10, int(rig.stereo.intrinsics.cy) + 10)
    rng = np.random.default_rng(0)
    err_fine, err_one = [], []
    for dy in np.linspace(0.0, 0.02, 5):
        pose = SE2(0.0, float(dy), 0.0)
        rc = r.cast(pose)
        assert rc.fine is not None and rc.fine.rays[0].size == 4 * (k - 1)  # 3 walls, 4 edges
        every = [np.arange(len(g.a) * k) for g in r._groups]
        brute = RayCast(
            pose, rc.groups, fine=_FineCast(every, RayCast(pose, r._cast_all(pose, every)))
        )
        want = r.grey("ref", brute, 0.0, rng)[band].astype(int)
        got = r.grey("ref", rc, 0.0, rng)[band].astype(int)
        single = one.grey("ref", pose, 0.0, rng)[band].astype(int)
        cols = np.unique(rc.fine.rays[0] // k)
        err_fine.append(np.abs(got - want)[:, cols].mean())
        err_one.append(np.abs(single - want)[:, cols].mean())
        assert np.array_equal(r.depth("ref", rc), one.depth("ref", pose))
    # The edges sweep over a pixel as the camera slides 2 cm.
    assert max(err_fine) < 2.0
    assert np.mean(err_one) > 4.0 * np.mean(err_fine)
