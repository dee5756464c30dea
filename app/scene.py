"""Meshes of the simulator's world and of the robot, built with trimesh.

Pure geometry, no viser: the layers in ``app.layers`` send these meshes to
the page once and then only move them. Everything is in metres; world parts
are in the world frame, robot parts in the robot frame (x forward, y left,
z up, origin on the floor under the robot's centre).

Parts are grouped by colour so that a whole building is a handful of scene
nodes, not one per wall; a map world's solid cells become one merged mesh
of extruded rectangles plus one image on the floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from numpy.typing import NDArray
from scipy import ndimage

from robot.core.camera import Rig
from robot.core.config import BodyConfig
from robot.core.gridmap import GridMap
from robot.sim.world import Box, Door, Person, Wall, World

RGB = tuple[int, int, int]

FLOOR_THICKNESS = 0.02
"""The floor slab's thickness below z = 0, m."""
FLOOR_MARGIN = 1.0
"""How far the floor slab reaches past the world's bounds, m."""
DOOR_LEAF_THICKNESS = 0.04
"""Thickness of a drawn door leaf, m (thinner than the wall, so it shows)."""
TOP_SLAB = 0.02
"""Thickness of a furniture top drawn in its own colour, m."""
MAP_WALL_SKIN = 0.15
"""Solid map cells within this distance of a free cell are extruded, m; the
deep inside of solid regions shows only on the floor image."""
MAP_IMAGE_MIN_PIXELS = 1024
"""Small map grids are upsampled to about this many pixels on the long side
(textures are filtered linearly, so a few big cells would look blurred)."""
HOME_RGB: RGB = (60, 170, 90)
HOME_ARROW_RGB: RGB = (230, 240, 230)
MAP_FREE_RGB: RGB = (236, 233, 226)
MAP_SOLID_RGB: RGB = (70, 72, 80)

_UNIT_BOX = trimesh.creation.box(extents=(1.0, 1.0, 1.0))


@dataclass(frozen=True)
class MeshPart:
    """One scene node's worth of geometry in a single colour."""

    name: str
    """Node name relative to the layer's root, e.g. 'walls/0'."""
    mesh: trimesh.Trimesh
    """Geometry, metres, in the layer's frame."""
    color: RGB
    """Colour 0-255."""
    flat: bool = True
    """Flat shading (boxes); False for smooth round things."""
    opacity: float | None = None
    """None: opaque; otherwise 0-1 (glass)."""


@dataclass(frozen=True)
class FloorImage:
    """An image lying on the floor (a map world's solid and free cells)."""

    image: NDArray[np.uint8]
    """(H, W, 3) RGB; row index along +y, column along +x of the grid frame."""
    width: float
    """Size along the grid's x, m."""
    height: float
    """Size along the grid's y, m."""
    center: tuple[float, float, float]
    """Centre of the image in the world frame, m."""
    yaw: float
    """Rotation of the grid about z, rad."""


# --------------------------------------------------------------------------- primitives


def boxes_mesh(
    centers: NDArray[np.float64], extents: NDArray[np.float64], yaws: NDArray[np.float64]
) -> trimesh.Trimesh:
    """Many boxes as one mesh: centres (K, 3), extents (K, 3), yaws (K,), metres/radians."""
    centers = np.asarray(centers, dtype=np.float64).reshape(-1, 3)
    extents = np.asarray(extents, dtype=np.float64).reshape(-1, 3)
    yaws = np.asarray(yaws, dtype=np.float64).reshape(-1)
    k = len(centers)
    if not (len(extents) == k and len(yaws) == k):
        raise ValueError(
            f"boxes_mesh: need as many extents and yaws as centres, got {k}, "
            f"{len(extents)}, {len(yaws)}"
        )
    template_v = np.asarray(_UNIT_BOX.vertices)
    template_f = np.asarray(_UNIT_BOX.faces)
    local = template_v[None, :, :] * extents[:, None, :]
    c, s = np.cos(yaws)[:, None], np.sin(yaws)[:, None]
    x = c * local[..., 0] - s * local[..., 1]
    y = s * local[..., 0] + c * local[..., 1]
    verts = np.stack([x, y, local[..., 2]], axis=-1) + centers[:, None, :]
    faces = template_f[None, :, :] + (np.arange(k) * len(template_v))[:, None, None]
    return trimesh.Trimesh(verts.reshape(-1, 3), faces.reshape(-1, 3), process=False)


def _cylinder(
    radius: float, z0: float, z1: float, xy: tuple[float, float] = (0.0, 0.0), sections: int = 32
) -> trimesh.Trimesh:
    """Upright cylinder from height z0 to z1 centred on ``xy``."""
    height = max(z1 - z0, 1e-3)
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_translation((xy[0], xy[1], z0 + height / 2.0))
    return mesh


def _segment_box(
    a: NDArray[np.float64], b: NDArray[np.float64], thickness: float, z0: float, z1: float
) -> tuple[NDArray[np.float64], ...]:
    """Centre, extents and yaw of a box along the floor segment a-b."""
    d = b - a
    length = float(np.hypot(d[0], d[1]))
    mid = (a + b) / 2.0
    return (
        np.array([mid[0], mid[1], (z0 + z1) / 2.0]),
        np.array([max(length, 1e-3), thickness, max(z1 - z0, 1e-3)]),
        np.array(math.atan2(d[1], d[0])),
    )


class _Collector:
    """Gathers boxes and meshes by (group, colour) and merges each group once."""

    def __init__(self) -> None:
        self._boxes: dict[tuple[str, RGB, float | None], list[tuple[NDArray[np.float64], ...]]] = {}
        self._meshes: dict[tuple[str, RGB, float | None], list[trimesh.Trimesh]] = {}

    def box(
        self,
        group: str,
        color: RGB,
        center: NDArray[np.float64],
        extents: NDArray[np.float64],
        yaw: float | NDArray[np.float64],
        opacity: float | None = None,
    ) -> None:
        key = (group, _rgb(color), opacity)
        self._boxes.setdefault(key, []).append((center, extents, np.asarray(yaw)))

    def mesh(
        self, group: str, color: RGB, mesh: trimesh.Trimesh, opacity: float | None = None
    ) -> None:
        self._meshes.setdefault((group, _rgb(color), opacity), []).append(mesh)

    def parts(self) -> list[MeshPart]:
        out: list[MeshPart] = []
        counters: dict[str, int] = {}

        def name(group: str) -> str:
            i = counters.get(group, 0)
            counters[group] = i + 1
            return f"{group}/{i}"

        for (group, color, opacity), items in self._boxes.items():
            mesh = boxes_mesh(
                np.stack([c for c, _, _ in items]),
                np.stack([e for _, e, _ in items]),
                np.array([float(y) for _, _, y in items]),
            )
            out.append(MeshPart(name(group), mesh, color, True, opacity))
        for (group, color, opacity), meshes in self._meshes.items():
            merged = trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
            out.append(MeshPart(name(group), merged, color, False, opacity))
        return out


def _rgb(color: tuple[int, ...]) -> RGB:
    r, g, b = (int(min(max(round(v), 0), 255)) for v in color[:3])
    return (r, g, b)


def _opacity(texture: str) -> float | None:
    return 0.45 if texture == "glass" else None


# --------------------------------------------------------------------------- world


def world_parts(world: World) -> list[MeshPart]:
    """Floor, walls (with door gaps and lintels), door leaves, pillars,
    furniture, people and the home base marking of ``world``."""
    col = _Collector()
    _add_floor(col, world)
    doors_by_wall: dict[str, list[Door]] = {}
    for door in world.doors:
        doors_by_wall.setdefault(door.wall, []).append(door)
    for wall in world.walls:
        _add_wall(col, wall, doors_by_wall.get(wall.name, []))
    for door in world.doors:
        _add_door_leaf(col, door)
    for pillar in world.pillars:
        col.mesh(
            "pillars",
            pillar.surface.rgb,
            _cylinder(pillar.radius, 0.0, pillar.height, pillar.center, sections=40),
            _opacity(pillar.surface.texture),
        )
    for box in world.boxes:
        _add_box(col, box)
    for person in world.people:
        _add_person(col, person)
    if world.home is not None:
        _add_home(col, world)
    return col.parts()


def _add_floor(col: _Collector, world: World) -> None:
    xmin, ymin, xmax, ymax = world.bounds()
    xmin, ymin = xmin - FLOOR_MARGIN, ymin - FLOOR_MARGIN
    xmax, ymax = xmax + FLOOR_MARGIN, ymax + FLOOR_MARGIN
    col.box(
        "floor",
        world.floor.rgb,
        np.array([(xmin + xmax) / 2.0, (ymin + ymax) / 2.0, -FLOOR_THICKNESS / 2.0]),
        np.array([xmax - xmin, ymax - ymin, FLOOR_THICKNESS]),
        0.0,
    )


def _door_intervals(wall: Wall, doors: list[Door]) -> list[list[tuple[float, float, Door]]]:
    """Per segment of ``wall``: the (start, end) distances along the segment
    taken by each door."""
    seg_len = np.linalg.norm(np.diff(wall.points, axis=0), axis=1)
    starts = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    out: list[list[tuple[float, float, Door]]] = [[] for _ in seg_len]
    for door in doors:
        for i, (s0, length) in enumerate(zip(starts, seg_len, strict=True)):
            a, b = door.offset - s0, door.offset + door.width - s0
            if a >= -1e-6 and b <= length + 1e-6:
                out[i].append((max(a, 0.0), min(b, float(length)), door))
                break
    for iv in out:
        iv.sort(key=lambda item: item[0])
    return out


def _add_wall(col: _Collector, wall: Wall, doors: list[Door]) -> None:
    pts = np.asarray(wall.points, dtype=np.float64)
    n_seg = len(pts) - 1
    half_t = wall.thickness / 2.0
    color = wall.surface.rgb
    opacity = _opacity(wall.surface.texture)
    for i, intervals in enumerate(_door_intervals(wall, doors)):
        a, b = pts[i], pts[i + 1]
        length = float(np.hypot(*(b - a)))
        if length < 1e-9:
            continue
        u = (b - a) / length
        # Pieces of full-height wall between doors; interior polyline joints
        # are extended by half the thickness so that corners close.
        cursor = -half_t if i > 0 else 0.0
        for s0, s1, door in intervals:
            if s0 - cursor > 1e-6:
                col.box(
                    "walls",
                    color,
                    *_segment_box(a + u * cursor, a + u * s0, wall.thickness, 0.0, wall.height),
                    opacity=opacity,
                )
            if door.height < wall.height - 1e-6:
                col.box(
                    "walls",
                    color,
                    *_segment_box(a + u * s0, a + u * s1, wall.thickness, door.height, wall.height),
                    opacity=opacity,
                )
            cursor = s1
        end = length + (half_t if i < n_seg - 1 else 0.0)
        if end - cursor > 1e-6:
            col.box(
                "walls",
                color,
                *_segment_box(a + u * cursor, a + u * end, wall.thickness, 0.0, wall.height),
                opacity=opacity,
            )


def _add_door_leaf(col: _Collector, door: Door) -> None:
    seg = door.leaf_segment()
    col.box(
        "doors",
        door.surface.rgb,
        *_segment_box(seg[0], seg[1], DOOR_LEAF_THICKNESS, 0.0, door.height),
        opacity=_opacity(door.surface.texture),
    )


def _add_box(col: _Collector, box: Box) -> None:
    cx, cy = box.center
    sx, sy = box.size
    opacity = _opacity(box.surface.texture)
    if box.top is None or box.height <= 2.0 * TOP_SLAB:
        col.box(
            "furniture",
            box.surface.rgb,
            np.array([cx, cy, box.height / 2.0]),
            np.array([sx, sy, box.height]),
            box.yaw,
            opacity,
        )
        return
    body = box.height - TOP_SLAB
    col.box(
        "furniture",
        box.surface.rgb,
        np.array([cx, cy, body / 2.0]),
        np.array([sx, sy, body]),
        box.yaw,
        opacity,
    )
    col.box(
        "furniture",
        box.top.rgb,
        np.array([cx, cy, body + TOP_SLAB / 2.0]),
        np.array([sx, sy, TOP_SLAB]),
        box.yaw,
        _opacity(box.top.texture),
    )


def _add_person(col: _Collector, person: Person) -> None:
    """Trousers, shirt up to the shoulders, and a skin-coloured head."""
    xy = person.position
    shoulder = person.shoulder_height
    hip = 0.5 * shoulder
    col.mesh("people", person.trousers, _cylinder(person.radius * 0.85, 0.0, hip, xy, 24))
    col.mesh("people", person.shirt, _cylinder(person.radius, hip, shoulder, xy, 24))
    r = min(person.head_radius, person.head_height / 2.0)
    head = trimesh.creation.capsule(
        height=max(person.head_height - 2.0 * r, 0.0), radius=r, count=[16, 16]
    )
    head.apply_translation((xy[0], xy[1], shoulder + person.head_height / 2.0))
    col.mesh("people", person.skin, head)


def _add_home(col: _Collector, world: World) -> None:
    assert world.home is not None
    pose = world.home.pose
    sx, sy = world.home.size
    col.box(
        "home_base",
        HOME_RGB,
        np.array([pose.x, pose.y, 0.004]),
        np.array([sx, sy, 0.008]),
        pose.theta,
    )
    # An arrow showing the docking direction (the robot faces out of the base).
    tip = pose.apply(np.array([sx * 0.4, 0.0]))
    tail = pose.apply(np.array([-sx * 0.3, 0.0]))
    c, e, y = _segment_box(tail, tip, 0.06, 0.008, 0.012)
    col.box("home_base", HOME_ARROW_RGB, c, e, float(y))


# --------------------------------------------------------------------------- map worlds


def solid_rectangles(mask: NDArray[np.bool_]) -> NDArray[np.int64]:
    """Cover the True cells of ``mask`` (H, W) with disjoint rectangles.

    Returns (K, 4) rows ``[r0, c0, r1, c1)``: runs along each row, merged
    with identical runs in the rows below. A few thousand rectangles cover
    a building-sized laser map.
    """
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise ValueError(f"solid_rectangles: mask must be 2D, got shape {m.shape}")
    h, w = m.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = m
    edges = np.diff(padded, axis=1)
    open_runs: dict[tuple[int, int], int] = {}
    rects: list[tuple[int, int, int, int]] = []
    for r in range(h + 1):
        if r < h:
            row = edges[r]
            runs = set(
                zip(
                    np.flatnonzero(row == 1).tolist(),
                    np.flatnonzero(row == -1).tolist(),
                    strict=True,
                )
            )
        else:
            runs = set()
        for key in [k for k in open_runs if k not in runs]:
            rects.append((open_runs.pop(key), key[0], r, key[1]))
        for key in runs:
            open_runs.setdefault(key, r)
    return np.array(rects, dtype=np.int64).reshape(-1, 4)


def solid_mask(solid: GridMap) -> NDArray[np.bool_]:
    """(H, W) True where a map world is solid: every non-zero cell (occupied,
    or unknown, which the simulator treats as solid too)."""
    return np.asarray(solid.cells) != 0


def map_wall_cells(solid: GridMap) -> NDArray[np.bool_]:
    """Solid cells near free space (the visible 'skin' of the walls)."""
    is_solid = solid_mask(solid)
    free = ~is_solid
    skin = max(1, int(math.ceil(MAP_WALL_SKIN / solid.resolution)))
    near_free = ndimage.binary_dilation(free, structure=np.ones((3, 3), bool), iterations=skin)
    return is_solid & near_free


def map_wall_mesh(solid: GridMap, height: float) -> trimesh.Trimesh | None:
    """The wall skin of a map world as one mesh of extruded rectangles."""
    rects = solid_rectangles(map_wall_cells(solid))
    if len(rects) == 0:
        return None
    res = solid.resolution
    r0, c0, r1, c1 = (rects[:, i].astype(np.float64) for i in range(4))
    local = np.stack([(c0 + c1) / 2.0 * res, (r0 + r1) / 2.0 * res], axis=-1)
    ox, oy, yaw = solid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    centers = np.stack(
        [
            ox + c * local[:, 0] - s * local[:, 1],
            oy + s * local[:, 0] + c * local[:, 1],
            np.full(len(rects), height / 2.0),
        ],
        axis=-1,
    )
    extents = np.stack([(c1 - c0) * res, (r1 - r0) * res, np.full(len(rects), height)], axis=-1)
    return boxes_mesh(centers, extents, np.full(len(rects), yaw))


def map_floor_image(solid: GridMap) -> FloorImage:
    """The solid/free cells of a map world as an image lying on the floor."""
    is_solid = solid_mask(solid)
    h, w = is_solid.shape
    img = np.empty((h, w, 3), dtype=np.uint8)
    img[:] = MAP_FREE_RGB
    img[is_solid] = MAP_SOLID_RGB
    k = int(min(max(math.ceil(MAP_IMAGE_MIN_PIXELS / max(h, w)), 1), 8))
    if k > 1:
        img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    res = solid.resolution
    ox, oy, yaw = solid.origin
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = w * res / 2.0, h * res / 2.0
    return FloorImage(
        image=img,
        width=w * res,
        height=h * res,
        center=(ox + c * lx - s * ly, oy + s * lx + c * ly, 0.001),
        yaw=yaw,
    )


# --------------------------------------------------------------------------- robot


ROBOT_BASE_RGB: RGB = (55, 60, 70)
ROBOT_MAST_RGB: RGB = (150, 155, 160)
ROBOT_HEAD_RGB: RGB = (30, 30, 35)
ROBOT_TRAY_RGB: RGB = (200, 170, 120)
ROBOT_HEADING_RGB: RGB = (230, 50, 40)
ROBOT_BASE_HEIGHT = 0.3
"""Height of the drawn round base, m."""


def robot_parts(body: BodyConfig, rig: Rig) -> list[MeshPart]:
    """The robot in its own frame: round base, mast, trinocular head with
    the colour camera, the food tray, and a red heading marker pointing +x."""
    col = _Collector()
    r = body.radius
    col.mesh("base", ROBOT_BASE_RGB, _cylinder(r, 0.0, ROBOT_BASE_HEIGHT, sections=48))
    head = rig.stereo
    cams = [head.reference, head.right] + ([head.top] if head.top is not None else [])
    cam_pts = np.array([c.mount.position for c in cams] + [rig.colour.mount.position])
    top_z = float(cam_pts[:, 2].max())
    col.mesh("mast", ROBOT_MAST_RGB, _cylinder(0.03, ROBOT_BASE_HEIGHT, top_z, sections=16))
    lo, hi = cam_pts.min(axis=0) - 0.04, cam_pts.max(axis=0) + 0.04
    lo[0] = min(lo[0], -0.02)  # the head reaches back to the mast
    col.box("head", ROBOT_HEAD_RGB, (lo + hi) / 2.0, hi - lo, 0.0)
    tray_z = ROBOT_BASE_HEIGHT + 0.6 * (top_z - ROBOT_BASE_HEIGHT)
    col.mesh("tray", ROBOT_TRAY_RGB, _cylinder(0.6 * r, tray_z, tray_z + 0.02, sections=40))
    col.box(
        "heading",
        ROBOT_HEADING_RGB,
        np.array([r * 0.5, 0.0, ROBOT_BASE_HEIGHT + 0.01]),
        np.array([r * 0.9, 0.08, 0.02]),
        0.0,
    )
    cone = trimesh.creation.cone(radius=0.07, height=0.14, sections=16)
    cone.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2.0, (0, 1, 0)))
    cone.apply_translation((r * 0.95, 0.0, ROBOT_BASE_HEIGHT + 0.02))
    col.mesh("heading", ROBOT_HEADING_RGB, cone)
    return col.parts()
