"""The simulator's 2.5D renderer: camera images and depth from any robot pose.

Every rendered camera is level (no pitch, no roll), so each image column is
a vertical plane through the camera centre. The 2.5D world is then drawn
exactly by casting one ray per column:

- along the column's ray every object is an interval of ray depth (``Z``,
  metres along the optical axis) and height: walls and door leaves (planes),
  lintels above doorways, pillars and people (cylinders), boxes (their front
  face, plus the top face when the camera is above it), and the first solid
  cell of a map world's grid (``World.solid``, by grid ray marching);
- a vertical face at depth ``Z`` covers the rows whose height
  ``z = zc - (v - cy) * Z / fy`` lies on it; a horizontal face (floor,
  ceiling, a box top) at height ``h`` is seen in row ``v`` at depth
  ``Z = (zc - h) * fy / (v - cy)``;
- the rays of all columns of all cameras are intersected with the world's
  primitives in one vectorised batch over (column, primitive) pairs that
  can meet (each primitive's column span comes from its bearings); per
  column the hits are sorted near to far and cut after the first
  floor-to-ceiling one;
- per camera, each column becomes a run-length code of what its rows see
  (the nearest layer covering each run of rows, else floor or ceiling),
  expanded by repetition into per-pixel texture coordinates; one
  ``cv2.remap`` then samples a mip-mapped texture atlas (the mip level of a
  vertical face follows its per-column pixel footprint, of the floor and
  ceiling their per-row footprint).

Cameras that share a column plane set (same x, y, yaw, fx, cx and width:
the reference, top and colour cameras of the default rig) share one cast.
The world is preprocessed once (primitive arrays, texture atlas).

One ray per column draws an occluding edge (a wall's end, a jamb, a person)
at a pixel boundary wherever it truly lies, so it moves in whole-pixel
steps as the robot moves: a bias for anything that measures small motions
from edge positions (the wall model's visual compass). ``sim.supersample``
= k anti-aliases them where it matters: after the one-ray cast, every
column next to a discontinuity (a depth jump, another surface, a change in
the layers a column sees) is cast again with k rays spread over the pixel,
and their shaded samples are averaged into it, as a real pixel integrates
the light over its width. Smooth surfaces are already filtered by the mip
levels, so the other columns keep their single ray; depth is always that of
the pixel's central ray.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt, gaussian_filter
from scipy.sparse import csr_matrix

from robot.core.camera import MountedCamera, Rig
from robot.core.config import SimConfig
from robot.core.errors import InputError
from robot.core.geometry import SE2
from robot.core.jit import AVAILABLE as JIT_AVAILABLE
from robot.core.jit import jit
from robot.sim import textures as tx
from robot.sim.world import Person, Surface, Wall, World

NEAR = 0.02
"""Nearest rendered depth, m (anything closer is not drawn)."""

HORIZONTAL_PERIOD = 6.4
"""Repeat of floor and ceiling textures along world x and y, m."""

TOP_PERIOD = 1.6
"""Repeat of box-top textures along world x and y, m."""

SMALL_TOP_PERIOD = 0.64
"""Repeat of the textures on top of pillars and people, m."""

WALL_PERIOD = 12.8
"""Repeat of wall textures along the wall, m (posters: twice as long)."""

GRID_NORMAL_SMOOTHING = 2.0
"""Blur of a map world's solid mask for its wall normals, cells (1 sigma)."""

DOOR_FRAME_WIDTH = 0.06
"""Width of the frame strips around doorways, m."""

LIGHT_AZIMUTH = math.radians(30.0)
"""Direction of the (horizontal part of the) light in the world frame, rad."""

AMBIENT = 0.62
"""Brightness of a vertical face seen edge-on to the light (fraction)."""

SHADE_FLOOR, SHADE_CEILING, SHADE_TOP = 1.0, 0.9, 1.06
"""Brightness factors of horizontal faces."""

_HAIR = ((40, 30, 25), (70, 50, 35), (22, 20, 22), (160, 130, 80), (110, 70, 40), (150, 150, 150))

_VERTICAL, _HORIZONTAL = 0, 1

EDGE_DEPTH_JUMP = 0.02
"""A step in a layer's inverse depth between neighbouring columns that the
neighbouring column pairs do not continue, relative to the inverse depth,
marks a discontinuity there (its pixels get ``sim.supersample`` rays)."""

EDGE_GAIN_STEP = 0.01
"""The same for a step in shading (a corner between two walls)."""

EDGE_HEIGHT_STEP = 0.01
"""A step in a layer's height span between neighbouring columns marks one too, m."""


class RenderError(InputError):
    """A rig or world the renderer cannot draw."""


# --------------------------------------------------------------------------- atlas


class _Atlas:
    """All textures of a world and their mip levels packed into one image.

    A texture coordinate (s, z) in metres of tile ``i`` at level ``L`` maps
    to atlas pixel ``(ox[i, L] + s * sx[i, L], oy[i, L] + z * sy[i, L])``
    (pixel centres at integers, as ``cv2.remap`` expects).
    """

    def __init__(self, textures: list[tx.TextureImage], levels: int) -> None:
        pads: list[list[tuple[NDArray[np.uint8], NDArray[np.uint8]]]] = []
        for tex in textures:
            row = []
            for lev in tx.mip_levels(tex, levels):
                mode_r = "wrap" if lev.wrap_t else "edge"
                mode_c = "wrap" if lev.wrap_s else "edge"
                g = np.pad(
                    np.pad(lev.grey, ((1, 1), (0, 0)), mode=mode_r), ((0, 0), (1, 1)), mode=mode_c
                )
                c = np.pad(
                    np.pad(lev.rgb, ((1, 1), (0, 0), (0, 0)), mode=mode_r),
                    ((0, 0), (1, 1), (0, 0)),
                    mode=mode_c,
                )
                row.append((g, c))
            pads.append(row)
        items = [(i, lv) for i in range(len(pads)) for lv in range(levels)]
        items.sort(key=lambda it: -pads[it[0]][it[1]][0].shape[0])
        width = max(2048, max(pads[i][lv][0].shape[1] for i, lv in items))
        x = y = shelf = 0
        where: dict[tuple[int, int], tuple[int, int]] = {}
        for i, lv in items:
            h, w = pads[i][lv][0].shape
            if x + w > width:
                x, y, shelf = 0, y + shelf, 0
            where[(i, lv)] = (x, y)
            x += w
            shelf = max(shelf, h)
        height = y + shelf
        if height >= 32767 or width >= 32767:
            raise RenderError(
                "Renderer",
                "textures",
                f"texture atlas too large ({width}x{height} texels): raise sim.texel_size",
            )
        self.grey = np.zeros((height, width), np.uint8)
        self.rgb = np.zeros((height, width, 3), np.uint8)
        n = len(textures)
        self.ox = np.zeros((n, levels), np.float32)
        self.oy = np.zeros((n, levels), np.float32)
        self.sx = np.zeros((n, levels), np.float32)
        self.sy = np.zeros((n, levels), np.float32)
        for (i, lv), (x0, y0) in where.items():
            g, c = pads[i][lv]
            h, w = g.shape
            self.grey[y0 : y0 + h, x0 : x0 + w] = g
            self.rgb[y0 : y0 + h, x0 : x0 + w] = c
            base = textures[i]
            h0, w0 = base.grey.shape
            self.sx[i, lv] = (w - 2) / (w0 * base.texel)
            self.sy[i, lv] = (h - 2) / (h0 * base.texel)
            self.ox[i, lv] = x0 + 0.5
            self.oy[i, lv] = y0 + 0.5
        self.period = np.array([t.size[0] for t in textures], np.float64)
        """Along-surface extent of each tile at level 0, m."""
        self.wraps = np.array([t.wrap_s for t in textures], bool)


class _TileBook:
    """Collects the textures a world needs, once per distinct look."""

    def __init__(self, texel: float) -> None:
        self.texel = texel
        self.textures: list[tx.TextureImage] = []
        self._ids: dict[object, int] = {}

    def get(self, key: object, make: Callable[[], tx.TextureImage]) -> int:
        if key not in self._ids:
            self._ids[key] = len(self.textures)
            self.textures.append(make())
        return self._ids[key]

    def surface(self, surface: Surface, role: str, size: tuple[float, float]) -> int:
        w = tx.aligned_pixels(size[0], self.texel)
        return self.get(
            ("surface", surface, role, w, round(size[1], 3)),
            lambda: tx.surface_texture(surface, role, size, self.texel),
        )


# --------------------------------------------------------------------------- scene


@dataclass
class _Prims:
    """Arrays of one primitive family (N items), world frame."""

    z0: NDArray[np.float64]
    z1: NDArray[np.float64]
    zt: NDArray[np.float64]
    """Height of texture row 0, m."""
    tile: NDArray[np.int64]
    top_tile: NDArray[np.int64]
    """Horizontal tile of the top face, -1 = no visible top."""
    full: NDArray[np.bool_]
    """Floor to ceiling: hides everything behind it."""


@dataclass
class _Planes(_Prims):
    """Double-sided vertical rectangles over segments a -> a + e."""

    ax: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    ay: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    ex: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    ey: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    s0: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    """Texture s at the start point, m."""
    sd: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    """Texture s per metre along a -> a + e: +1, or -1 so that wall textures
    read the right way round from the left of the wall's direction (the
    inside of a counter-clockwise outline)."""


@dataclass
class _Cylinders(_Prims):
    cx: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    cy: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    r: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    a0: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    """World angle where texture s = 0, rad."""


@dataclass
class _Boxes(_Prims):
    corners: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4, 2)))
    """(N, 4, 2) footprint corners, counter-clockwise."""
    side_s0: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)))
    """(N, 4) texture s at the start corner of each side (perimeter position), m."""


P = TypeVar("P", bound=_Prims)


def _empty_prims(cls: type[P]) -> P:
    z = np.zeros(0)
    zi = np.zeros(0, np.int64)
    return cls(z, z, z, zi, zi, np.zeros(0, bool))


def _stack(rows: list[dict[str, float]], cls: type[P]) -> P:
    """Primitive arrays from one dict of scalars per primitive."""
    if not rows:
        return _empty_prims(cls)
    keys = rows[0].keys()
    arrs = {k: np.array([r[k] for r in rows]) for k in keys}
    for k in ("tile", "top_tile"):
        arrs[k] = arrs[k].astype(np.int64)
    arrs["full"] = arrs["full"].astype(bool)
    return cls(**arrs)


class _Scene:
    """The world turned into arrays, with its textures."""

    def __init__(self, world: World, texel: float, cam_zmax: float) -> None:
        self.ceiling = float(world.ceiling_height)
        book = _TileBook(texel)
        ceil = self.ceiling
        wall_h = ceil
        planes: list[dict[str, float]] = []
        for wall in world.walls:
            self._wall(world, wall, book, planes, wall_h)
        for door in world.doors:
            leaf = door.leaf_segment()
            tile = book.get(
                ("door", door.surface, round(door.width, 3), round(door.height, 3)),
                lambda d=door: tx.door_texture(d.surface, d.width, d.height, texel),
            )
            planes.append(
                self._plane(leaf[0], leaf[1], 0.0, min(door.height, ceil), 0.0, tile, 0.0, 1.0)
            )
        cyl: list[dict[str, float]] = []
        for p in world.pillars:
            circ = 2 * math.pi * p.radius
            tile = book.surface(p.surface, "wall", (circ, wall_h))
            top = -1
            z1 = min(p.height, ceil)
            if z1 < cam_zmax:
                top = book.surface(p.surface, "top", (SMALL_TOP_PERIOD, SMALL_TOP_PERIOD))
            cyl.append(
                dict(
                    cx=p.center[0],
                    cy=p.center[1],
                    r=p.radius,
                    a0=0.0,
                    z0=0.0,
                    z1=z1,
                    zt=0.0,
                    tile=tile,
                    top_tile=top,
                    full=z1 >= ceil - 1e-6,
                )
            )
        for person in world.people:
            cyl.extend(self._person(person, book, texel, cam_zmax))
        boxes: list[tuple[NDArray[np.float64], float, int, int, bool]] = []
        for b in world.boxes:
            h = min(b.height, ceil)
            side = book.surface(b.surface, "object", (WALL_PERIOD / 4, max(h, 0.1)))
            top_s = b.top if b.top is not None else b.surface
            top = -1
            if h < cam_zmax:
                top = book.surface(top_s, "top", (TOP_PERIOD, TOP_PERIOD))
            boxes.append((b.corners(), h, side, top, h >= ceil - 1e-6))
        if world.home is not None:
            home = world.home
            corners = _rect_corners(home.pose, home.size)
            hid = book.get(
                ("home", home.pose, home.size),
                lambda: tx.home_texture(home, TOP_PERIOD * 2, texel),
            )
            boxes.append((corners, 0.002, hid, hid, False))  # a 2 mm flat marking
        self.planes: _Planes = _stack(planes, _Planes)
        self.cylinders: _Cylinders = _stack(cyl, _Cylinders)
        self.boxes = self._box_arrays(boxes)
        self.floor_tile = book.surface(world.floor, "floor", (HORIZONTAL_PERIOD, HORIZONTAL_PERIOD))
        self.ceiling_tile = book.surface(
            world.ceiling, "ceiling", (HORIZONTAL_PERIOD, HORIZONTAL_PERIOD)
        )
        self.grid: _SolidGrid | None = None
        if world.solid is not None:
            tile = book.surface(world.solid_surface, "wall", (WALL_PERIOD, wall_h))
            self.grid = _SolidGrid(world, tile)
        self.atlas = _Atlas(book.textures, tx.MIP_LEVELS)
        self.texel = texel

    # -- walls and doors
    def _wall(
        self, world: World, wall: Wall, book: _TileBook, out: list[dict[str, float]], wall_h: float
    ) -> None:
        """Planes of one wall: both faces of full-height pieces, door jambs, frames and
        lintels, and the end faces where the wall stops (at doorways and open ends).

        The faces lie half the wall's thickness either side of its centre line, as
        the collision model and the ground truth have them, mitred at corners so
        that no ray slips through a joint.
        """
        pts = np.asarray(wall.points, np.float64)
        h = min(float(wall.height), self.ceiling)
        kind_period = 2 * WALL_PERIOD if wall.surface.texture == "posters" else WALL_PERIOD
        tile = book.surface(wall.surface, "wall", (kind_period, wall_h))
        fsurf = tx.frame_surface(wall.surface)
        ftile = book.surface(fsurf, "object", (TOP_PERIOD, wall_h))
        seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg_len)])
        offset = (tx.texture_seed("wall", wall.name) % 10007) / 10007 * kind_period
        doors = [d for d in world.doors if d.wall == wall.name]
        fw = DOOR_FRAME_WIDTH
        half = 0.5 * float(wall.thickness)
        left, right = _offset_polyline(pts, half)
        closed = len(pts) > 2 and float(np.linalg.norm(pts[0] - pts[-1])) < 1e-9

        def faces(
            i: int, p: float, q: float, z0: float, z1: float, tl: int, s_start: float
        ) -> None:
            # Centre-line piece [p, q] of segment i -> its left and right faces.
            ca, cb = cum[i], cum[i + 1]
            u = (pts[i + 1] - pts[i]) / (cb - ca)
            n = np.array([-u[1], u[0]])
            a = pts[i] + (p - ca) * u
            b = pts[i] + (q - ca) * u
            la = left[i] if p <= ca + 1e-9 else a + half * n
            lb = left[i + 1] if q >= cb - 1e-9 else b + half * n
            ra = right[i] if p <= ca + 1e-9 else a - half * n
            rb = right[i + 1] if q >= cb - 1e-9 else b - half * n
            if half <= 0.0:
                out.append(self._plane(a, b, z0, z1, 0.0, tl, s_start, -1.0))
                return
            out.append(self._plane(la, lb, z0, z1, 0.0, tl, s_start, -1.0))
            out.append(self._plane(ra, rb, z0, z1, 0.0, tl, -s_start, 1.0))

        def end_face(
            point: NDArray[np.float64], u: NDArray[np.float64], z1: float, tl: int
        ) -> None:
            if half <= 0.0:
                return
            n = np.array([-u[1], u[0]])
            out.append(self._plane(point - half * n, point + half * n, 0.0, z1, 0.0, tl, 0.0, 1.0))

        for i in range(len(pts) - 1):
            ca, cb = cum[i], cum[i + 1]
            if cb - ca < 1e-9:
                continue
            u = (pts[i + 1] - pts[i]) / (cb - ca)
            cuts = {ca, cb}
            mine = []
            for d in doors:
                g0, g1 = d.offset, d.offset + d.width
                if g1 < ca - 1e-6 or g0 > cb + 1e-6:
                    continue
                mine.append(d)
                for c in (g0 - fw, g0, g1, g1 + fw):
                    if ca < c < cb:
                        cuts.add(c)
                for g in (g0, g1):
                    if ca - 1e-6 <= g <= cb + 1e-6:
                        end_face(pts[i] + (g - ca) * u, u, min(d.height, h), ftile)
            edges = sorted(cuts)
            for p, q in zip(edges[:-1], edges[1:], strict=True):
                if q - p < 1e-6:
                    continue
                mid = 0.5 * (p + q)
                gap = next((d for d in mine if d.offset < mid < d.offset + d.width), None)
                jamb = next(
                    (d for d in mine if d.offset - fw < mid < d.offset + d.width + fw), None
                )
                if gap is not None:
                    dh = min(gap.height, h)
                    top = min(dh + fw, h)
                    if top > dh:
                        faces(i, p, q, dh, top, ftile, -p)
                    if h > top:
                        faces(i, p, q, top, h, tile, offset - p)
                elif jamb is not None:
                    top = min(min(jamb.height, h) + fw, h)
                    faces(i, p, q, 0.0, top, ftile, -p)
                    if h > top:
                        faces(i, p, q, top, h, tile, offset - p)
                else:
                    faces(i, p, q, 0.0, h, tile, offset - p)
        if not closed and len(pts) >= 2 and cum[-1] > 1e-9:
            u0 = (pts[1] - pts[0]) / max(float(np.linalg.norm(pts[1] - pts[0])), 1e-12)
            u1 = (pts[-1] - pts[-2]) / max(float(np.linalg.norm(pts[-1] - pts[-2])), 1e-12)
            end_face(pts[0], u0, h, tile)
            end_face(pts[-1], u1, h, tile)

    def _plane(
        self,
        a: NDArray[np.float64],
        b: NDArray[np.float64],
        z0: float,
        z1: float,
        zt: float,
        tile: int,
        s0: float,
        sd: float,
    ) -> dict[str, float]:
        return dict(
            ax=float(a[0]),
            ay=float(a[1]),
            ex=float(b[0] - a[0]),
            ey=float(b[1] - a[1]),
            s0=s0,
            sd=sd,
            z0=z0,
            z1=z1,
            zt=zt,
            tile=tile,
            top_tile=-1,
            full=z0 <= 1e-9 and z1 >= self.ceiling - 1e-6,
        )

    def _person(
        self, p: Person, book: _TileBook, texel: float, cam_zmax: float
    ) -> list[dict[str, float]]:
        shoulder = min(p.shoulder_height, self.ceiling)
        top_h = min(p.height, self.ceiling)
        waist = 0.58 * p.height
        hair = _HAIR[tx.texture_seed("hair", p.name) % len(_HAIR)]
        seed = tx.texture_seed("person", p.name)
        bc = 2 * math.pi * p.radius
        body = book.get(
            ("body", p.shirt, p.trousers, round(bc, 3), round(shoulder, 3), round(waist, 3), seed),
            lambda: tx.body_texture(p.shirt, p.trousers, bc, shoulder, waist, texel, seed),
        )
        hc = 2 * math.pi * p.head_radius
        head = book.get(
            ("head", p.skin, hair, round(hc, 3), round(top_h - shoulder, 3)),
            lambda: tx.head_texture(p.skin, hair, hc, top_h - shoulder, texel),
        )
        small = (SMALL_TOP_PERIOD, SMALL_TOP_PERIOD)
        shirt_top = hair_top = -1
        if shoulder < cam_zmax:  # seen from above only by a camera higher than the shoulders
            luma = float(np.dot(p.shirt, (0.299, 0.587, 0.114)))
            shirt_top = book.surface(Surface("fabric", luma, p.shirt, seed), "top", small)
        if top_h < cam_zmax:
            luma = float(np.dot(hair, (0.299, 0.587, 0.114)))
            hair_top = book.surface(Surface("fabric", luma, hair, seed), "top", small)
        # Texture s runs from the back of the person, so the face/front is at s = P/2.
        back = p.facing + math.pi
        out = [
            dict(
                cx=p.position[0],
                cy=p.position[1],
                r=p.radius,
                a0=back,
                z0=0.0,
                z1=shoulder,
                zt=0.0,
                tile=body,
                top_tile=shirt_top,
                full=False,
            )
        ]
        if top_h > shoulder:
            out.append(
                dict(
                    cx=p.position[0],
                    cy=p.position[1],
                    r=p.head_radius,
                    a0=back,
                    z0=shoulder,
                    z1=top_h,
                    zt=shoulder,
                    tile=head,
                    top_tile=hair_top,
                    full=False,
                )
            )
        return out

    @staticmethod
    def _box_arrays(boxes: list[tuple[NDArray[np.float64], float, int, int, bool]]) -> _Boxes:
        """Box arrays from (corners, height, side tile, top tile, full) per box."""
        if not boxes:
            return _empty_prims(_Boxes)
        corners = np.stack([np.asarray(b[0], np.float64) for b in boxes])
        # Counter-clockwise order so that outward normals are consistent.
        area = 0.5 * np.sum(
            corners[:, :, 0] * np.roll(corners[:, :, 1], -1, axis=1)
            - corners[:, :, 1] * np.roll(corners[:, :, 0], -1, axis=1),
            axis=1,
        )
        corners[area < 0] = corners[area < 0][:, ::-1]
        side_len = np.linalg.norm(np.roll(corners, -1, axis=1) - corners, axis=2)
        side_s0 = np.concatenate(
            [np.zeros((len(boxes), 1)), np.cumsum(side_len, axis=1)[:, :-1]], axis=1
        )
        n = len(boxes)
        return _Boxes(
            z0=np.zeros(n),
            z1=np.array([b[1] for b in boxes]),
            zt=np.zeros(n),
            tile=np.array([b[2] for b in boxes], np.int64),
            top_tile=np.array([b[3] for b in boxes], np.int64),
            full=np.array([b[4] for b in boxes], bool),
            corners=corners,
            side_s0=side_s0,
        )


def _offset_polyline(
    pts: NDArray[np.float64], half: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Left and right offset polylines (N, 2) at distance ``half``, mitred.

    Interior vertices (and both ends of a closed polyline) get the miter point
    where the neighbouring offset lines meet; open ends are offset square.
    """
    n_pts = len(pts)
    d = np.diff(pts, axis=0)
    lens = np.linalg.norm(d, axis=1)
    u = d / np.maximum(lens, 1e-12)[:, None]
    normals = np.stack([-u[:, 1], u[:, 0]], axis=1)
    closed = n_pts > 2 and float(np.linalg.norm(pts[0] - pts[-1])) < 1e-9
    vn = np.zeros((n_pts, 2))
    for k in range(n_pts):
        before = k - 1 if k > 0 else (n_pts - 2 if closed else None)
        after = k if k < n_pts - 1 else (0 if closed else None)
        if before is None:
            vn[k] = normals[after]
            continue
        if after is None:
            vn[k] = normals[before]
            continue
        m = normals[before] + normals[after]
        norm = float(np.linalg.norm(m))
        if norm < 1e-9:  # the wall doubles back on itself: square end
            vn[k] = normals[after]
            continue
        m /= norm
        cos_half = max(float(np.dot(m, normals[after])), 0.2)  # limit very sharp miters
        vn[k] = m / cos_half
    return pts + half * vn, pts - half * vn


def _rect_corners(pose: SE2, size: tuple[float, float]) -> NDArray[np.float64]:
    hx, hy = size[0] / 2.0, size[1] / 2.0
    return pose.apply(np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]))


# --------------------------------------------------------------------------- grid worlds


class _SolidGrid:
    """Floor-to-ceiling solid cells of a map world, cast by grid ray marching.

    Rays march cell by cell (Amanatides & Woo) and leap through open space
    using the distance to the nearest solid cell (precomputed), so long
    corridors cost few steps. Cells outside the grid count as solid; any
    non-zero cell value is solid. Depth is exact for the blocky cells, but
    shading and texture use the wall direction of a smoothed solid mask, so
    a diagonal wall of a map looks like one flat wall, not a staircase.
    """

    def __init__(self, world: World, tile: int) -> None:
        grid = world.solid
        assert grid is not None
        self.solid = np.ascontiguousarray(np.asarray(grid.cells) != 0)
        self.dist = distance_transform_edt(~self.solid).astype(np.float32)
        soft = gaussian_filter(self.solid.astype(np.float32), GRID_NORMAL_SMOOTHING, mode="nearest")
        g_row, g_col = np.gradient(soft)
        mag = np.hypot(g_row, g_col)
        ok = mag > 1e-3
        self.snx = np.where(ok, -g_col / np.maximum(mag, 1e-9), 0.0).astype(np.float32)
        self.sny = np.where(ok, -g_row / np.maximum(mag, 1e-9), 0.0).astype(np.float32)
        """Smoothed outward wall normal of each cell (grid frame), 0 where undefined."""
        self.arc = _contour_arc(self.solid, self.snx, self.sny)
        """Position of each boundary cell along its wall outline, cells (texture s)."""
        self.res = float(grid.resolution)
        self.ox, self.oy, self.yaw = (float(v) for v in grid.origin)
        self.tile = tile
        self.rows, self.cols = self.solid.shape

    def cast(
        self,
        px: NDArray[np.float64],
        py: NDArray[np.float64],
        dx: NDArray[np.float64],
        dy: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], ...]:
        """Rays p + t d (t = depth Z): hit t, texture s (m) and world normal per ray."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        gx0 = (c * (px - self.ox) + s * (py - self.oy)) / self.res
        gy0 = (-s * (px - self.ox) + c * (py - self.oy)) / self.res
        dgx = (c * dx + s * dy) / self.res
        dgy = (-s * dx + c * dy) / self.res
        n = len(dgx)
        t_hit = np.full(n, np.inf)
        axis_hit = np.zeros(n, np.int64)
        cell_hit = np.full(n, -1, np.int64)
        with np.errstate(divide="ignore"):
            tdx = np.where(dgx != 0, 1.0 / np.abs(dgx), np.inf)
            tdy = np.where(dgy != 0, 1.0 / np.abs(dgy), np.inf)
        stx = np.where(dgx >= 0, 1, -1)
        sty = np.where(dgy >= 0, 1, -1)
        speed = np.hypot(dgx, dgy)
        act = np.arange(n)
        t = np.zeros(n)
        axis = np.full(n, -1)
        i, j, tmx, tmy = self._start(gx0, gy0, dgx, dgy, stx, sty, t)
        for _ in range(20000):
            inside = (i >= 0) & (i < self.rows) & (j >= 0) & (j < self.cols)
            ic, jc = np.clip(i, 0, self.rows - 1), np.clip(j, 0, self.cols - 1)
            hit = ~inside | self.solid[ic, jc]
            if hit.any():
                k = act[hit]
                t_hit[k] = t[hit]
                axis_hit[k] = axis[hit]
                cell_hit[k] = np.where(inside[hit], ic[hit] * self.cols + jc[hit], -1)
                keep = ~hit
                act, t, axis, i, j, tmx, tmy = (v[keep] for v in (act, t, axis, i, j, tmx, tmy))
                ic, jc = ic[keep], jc[keep]
                if act.size == 0:
                    break
            d = self.dist[ic, jc]
            leap = d > 2.5
            if leap.any():
                a = act[leap]
                tn = t[leap] + (d[leap] - 1.5) / speed[a]
                li, lj, lmx, lmy = self._start(gx0[a], gy0[a], dgx[a], dgy[a], stx[a], sty[a], tn)
                t[leap], i[leap], j[leap], tmx[leap], tmy[leap] = tn, li, lj, lmx, lmy
                axis[leap] = -1
            step = ~leap
            if step.any():
                a = act[step]
                xs = tmx[step] < tmy[step]
                tt = np.where(xs, tmx[step], tmy[step])
                t[step] = tt
                j[step] += np.where(xs, stx[a], 0)
                i[step] += np.where(xs, 0, sty[a])
                tmx[step] += np.where(xs, tdx[a], 0.0)
                tmy[step] += np.where(xs, 0.0, tdy[a])
                axis[step] = np.where(xs, 0, 1)
        # Hit point, texture coordinate along the face, normal (grid frame -> world).
        gxh = gx0 + t_hit * dgx
        gyh = gy0 + t_hit * dgy
        on_x = axis_hit == 0
        nxg = np.where(on_x, -stx, 0).astype(np.float64)
        nyg = np.where(on_x, 0, -sty).astype(np.float64)
        # A ray that starts inside a solid cell (axis -1) gets a normal facing it.
        none = axis_hit < 0
        nxg[none], nyg[none] = -dgx[none] / speed[none], -dgy[none] / speed[none]
        # The smoothed wall normal where it is defined and faces the ray.
        cell = np.maximum(cell_hit, 0)
        snx, sny = self.snx.ravel()[cell], self.sny.ravel()[cell]
        smooth = (cell_hit >= 0) & ~none & (snx * dgx + sny * dgy < 0)
        nxg = np.where(smooth, snx, nxg)
        nyg = np.where(smooth, sny, nyg)
        # Along the wall outline, increasing to the right of a viewer facing it.
        ci, cj = cell // self.cols, cell % self.cols
        along = -nyg * (gxh - cj - 0.5) + nxg * (gyh - ci - 0.5)
        s_tex = np.where(cell_hit >= 0, self.arc.ravel()[cell] + along, -nyg * gxh + nxg * gyh)
        return t_hit, s_tex * self.res, c * nxg - s * nyg, s * nxg + c * nyg

    @staticmethod
    def _start(
        gx0: NDArray[np.float64],
        gy0: NDArray[np.float64],
        dgx: NDArray[np.float64],
        dgy: NDArray[np.float64],
        stx: NDArray[np.int64],
        sty: NDArray[np.int64],
        t: NDArray[np.float64],
    ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
        """Cell and next boundary crossings of rays restarted at depth ``t``."""
        gx = gx0 + t * dgx
        gy = gy0 + t * dgy
        j = np.floor(gx).astype(np.int64)
        i = np.floor(gy).astype(np.int64)
        with np.errstate(divide="ignore", invalid="ignore"):
            tmx = np.where(dgx != 0, t + ((j + (stx > 0)) - gx) / dgx, np.inf)
            tmy = np.where(dgy != 0, t + ((i + (sty > 0)) - gy) / dgy, np.inf)
        return i, j, tmx, tmy


def _contour_arc(
    solid: NDArray[np.bool_], nx: NDArray[np.float32], ny: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Arc length along the outlines of the solid cells, cells; 0 off the outlines.

    Each outline is walked once; its direction is chosen so that the arc
    length grows to the right of a viewer looking at the wall from the free
    side (the smoothed normals tell the side), so wall textures run on
    continuously along a diagonal (staircase) wall and read the right way.
    """
    out = np.zeros(solid.shape, np.float32)
    contours = cv2.findContours(solid.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)[0]
    for c in contours:
        p = c[:, 0, :].astype(np.float64)  # (N, 2): column, row
        if len(p) < 2:
            continue
        step = np.hypot(*(np.roll(p, -1, axis=0) - p).T)
        arc = np.concatenate([[0.0], np.cumsum(step)[:-1]])
        d = np.roll(p, -1, axis=0) - np.roll(p, 1, axis=0)
        cols, rows = p[:, 0].astype(np.intp), p[:, 1].astype(np.intp)
        right = np.stack([-ny[rows, cols], nx[rows, cols]], axis=1)
        sign = 1.0 if float(np.sum(d * right)) >= 0.0 else -1.0
        out[rows, cols] = sign * arc
    return out


# --------------------------------------------------------------------------- cameras


@dataclass(frozen=True)
class _Group:
    """Cameras sharing one set of column planes."""

    x: float
    y: float
    yaw: float
    a: NDArray[np.float64]
    """(W,) lateral slope of each column's ray: left offset per metre of depth."""
    cx: float
    fx: float
    fy_min: float
    """Smallest row focal length of the group's cameras, pixels (for mip levels)."""
    z_max: float
    """Highest camera of the group, m."""


@dataclass(frozen=True)
class _View:
    """Per-camera constants: the rows of one camera inside its group."""

    name: str
    group: int
    camera: MountedCamera
    zc: float
    cy: float
    fy: float
    height: int
    width: int
    invrow: NDArray[np.float32]
    """(H, 1) fy / (v - cy) (huge on the horizon row)."""
    below: NDArray[np.bool_]
    """(H, 1) rows that look down (they see the floor when nothing is in the way)."""
    rowfac_t: NDArray[np.float32]
    """(1, H) (v - cy) / fy: per-row constants are row vectors, as pixel
    arrays are column-major (W, H) inside the renderer."""
    bg_depth_t: NDArray[np.float32]
    """(1, H) depth of the floor (rows below the horizon) or ceiling (above), m."""
    bg_ox_t: NDArray[np.float32]
    """(1, H) atlas column of world x = 0 on the row's floor/ceiling tile and mip level."""
    bg_oy_t: NDArray[np.float32]
    bg_scale_t: NDArray[np.float32]
    """(1, H) atlas texels per texture period on that tile and level."""


@dataclass
class _GroupCast:
    """Per-column layers of one group at one pose, near to far, plus background.

    Tables are (K + 2, W): rows 0..K-1 are the k-th nearest hit of each
    column (up to the first floor-to-ceiling one), row K the floor and row
    K + 1 the ceiling.
    """

    px: float
    py: float
    """Optical centre of the group, world frame, m."""
    dxw: NDArray[np.float32]
    """(1, W) world x of each column's ray per metre of depth."""
    dyw: NDArray[np.float32]
    layers: int
    """K, the number of hit layers."""
    kind: NDArray[np.float32]
    """Vertical face (0) or horizontal (top) face (1)."""
    t: NDArray[np.float32]
    """Depth of a vertical face, entry depth of a top face, m (inf: no hit)."""
    t_out: NDArray[np.float32]
    """Exit depth of a top face, m."""
    z0: NDArray[np.float32]
    z1: NDArray[np.float32]
    """Height span of vertical faces; a horizontal face's height is z1, m."""
    ax: NDArray[np.float32]
    """Atlas column of vertical faces."""
    ay0: NDArray[np.float32]
    """Atlas row of height 0 on vertical faces."""
    sy: NDArray[np.float32]
    """Atlas rows per metre of height."""
    tile: NDArray[np.float32]
    """Texture tile (an integer)."""
    gain: NDArray[np.float32]
    """Shading factor."""
    has_tops: bool


_TABLE_FIELDS = ("kind", "t", "t_out", "z0", "z1", "ax", "ay0", "sy", "tile", "gain")
"""Tables of a :class:`_GroupCast`, in field order."""
_TABLE_INDEX = {name: i for i, name in enumerate(_TABLE_FIELDS)}


@dataclass
class _PixelMap:
    """One camera's per-pixel texture lookup at one pose.

    The compiled path stores what every pixel sees as its row of the group's
    (K + 2, W) tables (``label``) and derives the per-pixel gain, kind and
    depth from it on demand; the numpy path stores those arrays directly.
    """

    mapx: NDArray[np.float32]
    mapy: NDArray[np.float32]
    """(H, W) atlas coordinates of each pixel."""
    top_px: NDArray[np.intp]
    """Flat (row-major, increasing) indices of the pixels that see a top face."""
    top_depth: NDArray[np.float32]
    label: NDArray[np.int16] | None = None
    """(W, H) table row each pixel sees (column-major), or None."""
    tables: tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]] | None = None
    """The group's (K + 2, W) gain, kind and depth tables ``label`` indexes."""
    pixel_gain: NDArray[np.float32] | None = None
    pixel_is_h: NDArray[np.bool_] | None = None
    pixel_t: NDArray[np.float32] | None = None

    def _lookup(self, i: int, cols: NDArray[np.intp] | None = None) -> NDArray[np.float32]:
        """(H, W) values of table ``i`` each pixel sees, or (H, P) in columns ``cols``."""
        assert self.label is not None and self.tables is not None
        if cols is None:
            return self.tables[i][self.label.T, np.arange(self.label.shape[0])[None, :]]
        return self.tables[i][self.label[cols].T, cols[None, :]]

    def columns_gain(self, cols: NDArray[np.intp]) -> NDArray[np.float32]:
        """(H, P) shading factor of the pixels in columns ``cols``."""
        if self.pixel_gain is not None or self.label is None or self.tables is None:
            return self.gain[:, cols]
        return self._lookup(0, cols)

    @property
    def gain(self) -> NDArray[np.float32]:
        """(H, W) shading factor of each pixel."""
        if self.pixel_gain is None:
            self.pixel_gain = self._lookup(0)
        return self.pixel_gain

    @property
    def is_h(self) -> NDArray[np.bool_]:
        """(H, W) pixels that see a horizontal face (floor, ceiling, a top)."""
        if self.pixel_is_h is None:
            self.pixel_is_h = self._lookup(1) == _HORIZONTAL
        return self.pixel_is_h

    @property
    def t_pix(self) -> NDArray[np.float32]:
        """(H, W) depth of the vertical face each pixel sees (inf elsewhere), m."""
        if self.pixel_t is None:
            self.pixel_t = self._lookup(2)
        return self.pixel_t


@dataclass
class RayCast:
    """The column casts of every camera group at one robot pose.

    Reused by every image and depth map of that pose; it also caches each
    camera's per-pixel texture lookup.
    """

    pose: SE2
    """True robot pose in the world frame."""
    groups: list[_GroupCast]
    maps: dict[str, _PixelMap] = field(default_factory=dict)
    fine: _FineCast | None = None
    """The edge columns cast again with ``sim.supersample`` rays each (None: none)."""


@dataclass
class _FineCast:
    """Sub-pixel rays next to the discontinuities of every group at one pose."""

    rays: list[NDArray[np.intp]]
    """Per group, the (N,) rays cast, increasing, on the ``supersample`` = k
    times finer grid: ray m lies at column (m + 1/2) / k - 1/2 of pixel m // k."""
    cast: RayCast
    """Their casts (group widths N)."""
    views: dict[str, _View] = field(default_factory=dict)
    """Per camera, its view narrowed to those N rays."""
    sums: dict[int, tuple[NDArray[np.intp], NDArray[np.float32], csr_matrix]] = field(
        default_factory=dict
    )
    """Per group, the (P,) pixel columns its rays fall in, the (P,) number of
    each pixel's slots not cast, and the sparse (P, N) 0/1 matrix that sums
    a row of ray samples per pixel."""


@dataclass(frozen=True)
class RenderedViews:
    """The world cameras of one sensor set."""

    ref: NDArray[np.uint8]
    """Reference camera, grey (H, W)."""
    right: NDArray[np.uint8]
    """Right camera, grey (H, W)."""
    top: NDArray[np.uint8] | None
    """Top camera, grey (H, W); None on a two-camera head."""
    colour: NDArray[np.uint8]
    """Colour camera, RGB (Hc, Wc, 3)."""
    cast: RayCast
    """The casts the images came from (depth of any camera is cheap from it)."""


# --------------------------------------------------------------------------- renderer


class Renderer:
    """Grey stereo images, the colour image and ground-truth depth of a world.

    ``rig``'s stereo cameras (ref, right, top) and colour camera are
    rendered; all must be level. ``sim`` gives the image noise, the
    brightness change and the texture resolution. Images at a pose depend
    only on the pose, the time ``t`` (brightness) and the random generator
    passed in (noise): the same seed gives identical images.
    """

    def __init__(self, world: World, rig: Rig, sim: SimConfig) -> None:
        cams: list[MountedCamera] = [rig.stereo.reference, rig.stereo.right]
        if rig.stereo.top is not None:
            cams.append(rig.stereo.top)
        cams.append(rig.colour)
        for cam in cams:
            _check_camera(cam, world)
        ref = rig.stereo.intrinsics
        for cam in cams[:-1]:
            if cam.intrinsics != ref:
                raise RenderError(
                    "Renderer",
                    f"camera {cam.name}",
                    "stereo cameras must share the reference intrinsics",
                )
        if not sim.texel_size > 0.0:
            raise RenderError("Renderer", "sim.texel_size", f"must be > 0, got {sim.texel_size}")
        self.world = world
        self.rig = rig
        self.supersample = int(sim.supersample)
        """Rays cast per edge column (sim.supersample; 1: one ray per column)."""
        if self.supersample < 1:
            raise RenderError("Renderer", "sim.supersample", f"must be >= 1, got {sim.supersample}")
        self._cameras = {cam.name: cam for cam in cams}
        self.noise_sigma = float(sim.image_noise)
        self.brightness_change = float(sim.brightness_change)
        self.brightness_period = float(sim.brightness_period)
        self._levels = tx.MIP_LEVELS
        self._lod_edges = (sim.texel_size * 2.0 ** np.arange(1, self._levels)).astype(np.float32)
        self._groups: list[_Group] = []
        keys: list[tuple[float, ...]] = []
        owner: dict[str, int] = {}
        for cam in cams:
            k, m = cam.intrinsics, cam.mount
            key = (m.x, m.y, m.yaw, k.fx, k.cx, float(k.width))
            if key not in keys:
                keys.append(key)
                a = (k.cx - np.arange(k.width, dtype=np.float64)) / k.fx
                self._groups.append(_Group(m.x, m.y, m.yaw, a, k.cx, k.fx, k.fy, m.z))
            gi = keys.index(key)
            g = self._groups[gi]
            self._groups[gi] = _Group(
                g.x, g.y, g.yaw, g.a, g.cx, g.fx, min(g.fy_min, k.fy), max(g.z_max, m.z)
            )
            owner[cam.name] = gi
        z_max = max(g.z_max for g in self._groups)
        self.scene = _Scene(world, float(sim.texel_size), z_max)
        atlas = self.scene.atlas
        self._ox, self._oy = atlas.ox, atlas.oy
        self._sx, self._sy = atlas.sx, atlas.sy
        self._oxf, self._oyf = atlas.ox.ravel(), atlas.oy.ravel()
        self._wpx = (atlas.sx * atlas.period[:, None]).ravel()  # texels per tile period
        self._views = {cam.name: self._make_view(cam, owner[cam.name]) for cam in cams}
        # One pool of Gaussian noise; each image takes a slice at a random offset.
        pool_rng = np.random.default_rng(0x5EED)
        biggest = max(v.width * v.height for v in self._views.values()) * 3
        self._noise = (self.noise_sigma * pool_rng.standard_normal(4 * biggest + 65536)).astype(
            np.float32
        )

    # -- public
    @property
    def camera_names(self) -> tuple[str, ...]:
        """Names of the rendered cameras: ref, right, [top,] colour."""
        return tuple(self._views)

    def camera(self, name: str) -> MountedCamera:
        """The mounted camera called ``name``."""
        self._view(name)
        return self._cameras[name]

    def cast(self, pose: SE2) -> RayCast:
        """Cast every group's column rays at the true robot ``pose`` (world frame),
        and the edge columns' sub-pixel rays when supersampling."""
        if not isinstance(pose, SE2):
            raise TypeError(f"Renderer.cast: pose must be an SE2, got {type(pose).__name__}")
        rc = RayCast(pose, self._cast_all(pose))
        k = self.supersample
        if k > 1:
            sub = [_sub_rays(_edge_pairs(gc), k) for gc in rc.groups]
            if any(m.size for m in sub):
                rc.fine = _FineCast(sub, RayCast(pose, self._cast_all(pose, sub)))
        return rc

    def grey(
        self, name: str, at: SE2 | RayCast, t: float, rng: np.random.Generator
    ) -> NDArray[np.uint8]:
        """Grey image (H, W) uint8 of stereo camera ``name`` (ref, right, top) at
        time ``t`` (s: the brightness change), noise drawn from ``rng``."""
        view = self._grey_view(name)
        rc = self._as_cast(at)
        noise = self._noise_slice(view.width * view.height, rng)
        return self._grey(view, rc, t, noise)

    def colour(self, at: SE2 | RayCast, t: float, rng: np.random.Generator) -> NDArray[np.uint8]:
        """RGB image (H, W, 3) uint8 of the colour camera at time ``t``."""
        rc, view = self._as_cast(at), self._view("colour")
        b = self._brightness(t)
        out = self._shaded(self.scene.atlas.rgb, rc, view, b)
        fine = self._fine(rc, view, self.scene.atlas.rgb, b)
        if fine is not None:
            out[:, fine[0]] = self._blend(out[:, fine[0]], fine)
        return self._finish(out, rng)

    def depth(self, name: str, at: SE2 | RayCast) -> NDArray[np.float32]:
        """Ground-truth depth (H, W) float32 of camera ``name``: metres along
        the optical axis, inf where the ray meets nothing."""
        view = self._view(name)
        rc = self._as_cast(at)
        pm = self._maps(rc, view)
        depth = np.where(pm.is_h, view.bg_depth_t.T, pm.t_pix)
        if pm.top_px.size:
            depth.flat[pm.top_px] = pm.top_depth
        depth[~(depth < 1e5)] = np.inf
        return np.ascontiguousarray(depth, dtype=np.float32)

    def render(self, pose: SE2, t: float, rng: np.random.Generator) -> RenderedViews:
        """Every world camera at ``pose``: ref, right, top (or None) and colour."""
        rc = self.cast(pose)
        ref = self.grey("ref", rc, t, rng)
        right = self.grey("right", rc, t, rng)
        top = self.grey("top", rc, t, rng) if "top" in self._views else None
        return RenderedViews(ref=ref, right=right, top=top, colour=self.colour(rc, t, rng), cast=rc)

    # -- set-up
    def _make_view(self, cam: MountedCamera, group: int) -> _View:
        k = cam.intrinsics
        zc = float(cam.mount.z)
        v = np.arange(k.height, dtype=np.float64)[:, None]
        rowfac = (v - k.cy) / k.fy
        flat_row = np.abs(rowfac) <= 1e-9
        inv = np.where(flat_row, 1e9, 1.0 / np.where(flat_row, 1.0, rowfac))
        below = rowfac > 0
        dh = np.where(below, zc, zc - self.scene.ceiling)
        depth = np.where(flat_row, 1e6, dh * inv)
        foot = depth * np.maximum(1.0, depth / np.abs(dh)) / k.fy
        lod = np.searchsorted(self._lod_edges, foot.ravel()).reshape(-1, 1)
        tile = np.where(below, self.scene.floor_tile, self.scene.ceiling_tile)
        return _View(
            name=cam.name,
            group=group,
            camera=cam,
            zc=zc,
            cy=float(k.cy),
            fy=float(k.fy),
            height=k.height,
            width=k.width,
            invrow=inv.astype(np.float32),
            below=below,
            rowfac_t=rowfac.T.astype(np.float32),
            bg_depth_t=depth.T.astype(np.float32),
            bg_ox_t=self._ox[tile, lod].T.astype(np.float32),
            bg_oy_t=self._oy[tile, lod].T.astype(np.float32),
            bg_scale_t=(self._sx[tile, lod] * HORIZONTAL_PERIOD).T.astype(np.float32),
        )

    # -- internals
    def _view(self, name: str) -> _View:
        try:
            return self._views[name]
        except KeyError:
            raise ValueError(
                f"Renderer: unknown camera {name!r} (known: {', '.join(self._views)})"
            ) from None

    def _as_cast(self, at: SE2 | RayCast) -> RayCast:
        return at if isinstance(at, RayCast) else self.cast(at)

    def _brightness(self, t: float) -> float:
        if self.brightness_change == 0.0:
            return 1.0
        return 1.0 + self.brightness_change * math.sin(2 * math.pi * t / self.brightness_period)

    def _grey_view(self, name: str) -> _View:
        view = self._view(name)
        if name == "colour":
            raise ValueError("Renderer.grey: 'colour' is the colour camera; use colour()")
        return view

    def _grey(
        self, view: _View, rc: RayCast, t: float, noise: NDArray[np.float32]
    ) -> NDArray[np.uint8]:
        """Grey image of ``view`` from ``rc`` at time ``t`` with this noise (or none),
        its edge columns supersampled when ``rc`` has them."""
        b = self._brightness(t)
        atlas = self.scene.atlas.grey
        pm = self._maps(rc, view)
        img = self._sample(atlas, pm)
        if pm.label is None or pm.tables is None:
            gain = pm.gain if b == 1.0 else pm.gain * np.float32(b)
            out = self._add_noise(cv2.multiply(img, gain, dtype=cv2.CV_32F), noise)
        else:
            # The same products per pixel, taken from the table each pixel sees.
            gain_t = pm.tables[0] if b == 1.0 else pm.tables[0] * np.float32(b)
            out = np.empty_like(img)
            _k_shade(img, pm.label, gain_t, noise, out)
        fine = self._fine(rc, view, atlas, b)
        if fine is not None:
            cols = fine[0]
            own = img[:, cols] * (pm.columns_gain(cols) * np.float32(b))
            mixed = self._blend(own, fine)
            out[:, cols] = self._add_noise(
                mixed, noise.reshape(img.shape)[:, cols] if noise.size else noise
            )
        return out

    @staticmethod
    def _sample(atlas: NDArray[np.uint8], pm: _PixelMap) -> NDArray[np.uint8]:
        """The atlas sampled at every pixel of ``pm`` (bilinear)."""
        return cv2.remap(atlas, pm.mapx, pm.mapy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def _shaded(
        self, atlas: NDArray[np.uint8], rc: RayCast, view: _View, b: float
    ) -> NDArray[np.float32]:
        """``view`` sampled from ``atlas`` (grey or RGB) and shaded, at brightness ``b``."""
        pm = self._maps(rc, view)
        img = self._sample(atlas, pm)
        gain = pm.gain if b == 1.0 else pm.gain * np.float32(b)
        if img.ndim == 3:
            gain = cv2.merge([gain, gain, gain])
        return cv2.multiply(img, gain, dtype=cv2.CV_32F)

    def _fine(
        self, rc: RayCast, view: _View, atlas: NDArray[np.uint8], b: float
    ) -> tuple[NDArray[np.intp], NDArray[np.float32], NDArray[np.float32]] | None:
        """The sub-pixel rays of ``rc.fine`` in ``view``, shaded and summed per
        pixel: its (P,) columns, (P,) number of its ``supersample`` slots not
        cast (the pixel's own ray stands for them) and (H, P[, 3]) sums; None
        when there are none."""
        fine = rc.fine
        if fine is None or not fine.rays[view.group].size:
            return None
        rays = fine.rays[view.group]
        sub_view = fine.views.get(view.name)
        if sub_view is None:
            sub_view = dataclasses.replace(view, width=int(rays.size))
            fine.views[view.name] = sub_view
        sub = self._shaded(atlas, fine.cast, sub_view, b)
        per_pixel = fine.sums.get(view.group)
        if per_pixel is None:
            cols, which, count = np.unique(
                rays // self.supersample, return_inverse=True, return_counts=True
            )
            # Per-pixel sums as a sparse matrix product: far faster than a
            # segmented reduction across the image's columns.
            n = rays.size
            pick = csr_matrix((np.ones(n, np.float32), (which, np.arange(n))), shape=(cols.size, n))
            per_pixel = (cols, (self.supersample - count).astype(np.float32), pick)
            fine.sums[view.group] = per_pixel
        cols, rest, pick = per_pixel
        flat = np.moveaxis(sub, 1, 0).reshape(rays.size, -1)
        sums = pick @ flat
        return (
            cols,
            rest,
            np.moveaxis(sums.reshape(cols.size, *sub.shape[:1], *sub.shape[2:]), 0, 1),
        )

    def _blend(
        self,
        own: NDArray[np.float32],
        fine: tuple[NDArray[np.intp], NDArray[np.float32], NDArray[np.float32]],
    ) -> NDArray[np.float32]:
        """Shaded edge pixels: the mean of their own ray ``own`` (H, P[, 3]), for
        the slots not cast, and their sub-pixel rays."""
        _, rest, sums = fine
        rest = rest.reshape((1, -1) + (1,) * (own.ndim - 2))
        return (own * rest + sums) * np.float32(1.0 / self.supersample)

    def _noise_slice(self, n: int, rng: np.random.Generator) -> NDArray[np.float32]:
        """``n`` noise values from the pool at a random offset (none without noise)."""
        if self.noise_sigma > 0.0:
            off = int(rng.integers(0, len(self._noise) - n))
            return self._noise[off : off + n]
        return self._noise[:0]

    def _finish(self, img: NDArray[np.float32], rng: np.random.Generator) -> NDArray[np.uint8]:
        return self._add_noise(img, self._noise_slice(img.size, rng))

    def _add_noise(self, img: NDArray[np.float32], noise: NDArray[np.float32]) -> NDArray[np.uint8]:
        """``img`` plus ``noise`` (when not empty), rounded and saturated to uint8."""
        if noise.size:
            img += noise.reshape(img.shape)
        # Round and saturate to 0..255 (negatives clipped first: convertScaleAbs takes |x|).
        return cv2.convertScaleAbs(cv2.max(img, 0.0))

    def _centre(self, g: _Group, pose: SE2) -> tuple[float, float, float]:
        """World position and heading of a group's optical centre."""
        c, s = math.cos(pose.theta), math.sin(pose.theta)
        return (pose.x + c * g.x - s * g.y, pose.y + s * g.x + c * g.y, pose.theta + g.yaw)

    def _rays(self, pose: SE2, sub: list[NDArray[np.intp]] | None = None) -> _Rays:
        """The column rays of every group at ``pose``; with ``sub``, only those
        rays (per group, increasing) of the ``supersample`` times finer grid
        whose ray m lies at column (m + 1/2) / k - 1/2."""
        px, py, cf, sf = [], [], [], []
        for g in self._groups:
            x, y, phi = self._centre(g, pose)
            px.append(x)
            py.append(y)
            cf.append(math.cos(phi))
            sf.append(math.sin(phi))
        k = self.supersample if sub is not None else 1
        g_cx = np.array([g.cx * k + 0.5 * (k - 1) for g in self._groups])
        g_fx = np.array([g.fx * k for g in self._groups])
        grid_w = np.array([len(g.a) * k for g in self._groups], np.intp)
        if sub is None:
            widths = grid_w
            a = np.concatenate([g.a for g in self._groups])
        else:
            widths = np.array([len(m) for m in sub], np.intp)
            a = np.concatenate([(cx - m) / fx for cx, fx, m in zip(g_cx, g_fx, sub, strict=True)])
        rep = np.repeat(np.arange(len(self._groups)), widths)
        g_cf, g_sf = np.array(cf), np.array(sf)
        return _Rays(
            px=np.array(px)[rep],
            py=np.array(py)[rep],
            dx=g_cf[rep] - a * g_sf[rep],
            dy=g_sf[rep] + a * g_cf[rep],
            fx=np.array([g.fx for g in self._groups])[rep],
            fy=np.array([g.fy_min for g in self._groups])[rep],
            g_px=np.array(px),
            g_py=np.array(py),
            g_cf=g_cf,
            g_sf=g_sf,
            g_cx=g_cx,
            g_fx=g_fx,
            g_w=widths,
            g_off=np.cumsum(widths) - widths,
            g_grid_w=grid_w,
            g_sub=sub,
        )

    def _cast_all(self, pose: SE2, sub: list[NDArray[np.intp]] | None = None) -> list[_GroupCast]:
        """Hits of every column of every group (or of the ``sub`` rays, see
        :meth:`_rays`), in one batch, as per-group layers."""
        rays = self._rays(pose, sub)
        hits = _Hits()
        sc = self.scene
        _plane_hits(hits, rays, sc.planes)
        if sc.grid is not None:
            th, s_tex, nxw, nyw = sc.grid.cast(rays.px, rays.py, rays.dx, rays.dy)
            hits.add(
                col=np.arange(len(th)),
                t=np.where(th > NEAR, th, np.inf),
                t_out=th,
                s=s_tex,
                nx=nxw,
                ny=nyw,
                z0=0.0,
                z1=sc.ceiling,
                zt=0.0,
                tile=sc.grid.tile,
                kind=_VERTICAL,
                full=True,
            )
        # Cylinders and boxes behind the nearest floor-to-ceiling wall are skipped.
        limit = np.full(len(rays.px), np.inf)
        for t, full, col in zip(
            hits.parts["t"], hits.parts["full"], hits.parts["col"], strict=True
        ):
            f = np.asarray(full, bool)
            np.minimum.at(limit, np.asarray(col)[f], np.asarray(t)[f])
        _cylinder_hits(hits, rays, sc.cylinders, sc.atlas.period, limit)
        _box_hits(hits, rays, sc.boxes, limit)
        return self._layers(rays, hits)

    def _layers(self, rays: _Rays, hits: _Hits) -> list[_GroupCast]:
        """Sort the hits of each column near to far, cut after the first
        floor-to-ceiling one, and lay them out as per-group (K + 2, W) tables."""
        sc = self.scene
        atlas = sc.atlas
        w = len(rays.px)
        h = hits.cat()
        t_all, col_all = h["t"], h["col"]
        order = np.lexsort((t_all, col_all))
        order = order[np.isfinite(t_all[order])]
        col, t = col_all[order], t_all[order]
        full = h["full"][order]
        # Nearest floor-to-ceiling hit per column: the hits are sorted by column,
        # then depth, so it is the first full hit of each column.
        t_full = np.full(w, np.inf)
        fc, ft = col[full], t[full]
        first = np.ones(fc.shape[0], dtype=bool)
        first[1:] = fc[1:] != fc[:-1]
        t_full[fc[first]] = ft[first]
        keep = t <= t_full[col]
        sel = order[keep]
        col, t = col[keep], t[keep]
        n = len(col)
        rank = np.arange(n) - np.searchsorted(col, col, side="left")
        k = int(rank.max()) + 1 if n else 0
        # One float32 block holds every table: (field, layer, virtual column).
        block = np.zeros((len(_TABLE_FIELDS), k + 2, w), np.float32)
        f = _TABLE_INDEX
        block[f["kind"]] = _HORIZONTAL
        block[f["t"]] = np.inf
        block[f["t_out"]] = np.inf
        block[f["gain"], :k] = 1.0
        block[f["z1"], k + 1] = sc.ceiling
        block[f["tile"], k] = sc.floor_tile
        block[f["tile"], k + 1] = sc.ceiling_tile
        block[f["gain"], k] = SHADE_FLOOR
        block[f["gain"], k + 1] = SHADE_CEILING
        if n:
            kk = h["kind"][sel]
            tl = h["tile"][sel].astype(np.intp)
            nx, ny = h["nx"][sel], h["ny"][sel]
            # Mip level from the pixel footprint on the face: along the face
            # t / (fx |d.n|) (d the column's ray per unit depth), up t / fy.
            dn = np.maximum(np.abs(nx * rays.dx[col] + ny * rays.dy[col]), 1e-3)
            foot = np.maximum(t / (rays.fx[col] * dn), t / rays.fy[col])
            lod = np.searchsorted(self._lod_edges, foot)
            per = atlas.period[tl]
            s_ = h["s"][sel]
            s_w = np.where(atlas.wraps[tl], np.mod(s_, per), np.clip(s_, 0.0, per))
            syk = self._sy[tl, lod]
            # Shading: vertical faces by their world normal against the light.
            lit = np.abs(nx * math.cos(LIGHT_AZIMUTH) + ny * math.sin(LIGHT_AZIMUTH))
            shade = np.where(kk == _HORIZONTAL, SHADE_TOP, AMBIENT + (1.0 - AMBIENT) * lit)
            values = np.stack(
                [
                    kk,
                    t,
                    h["t_out"][sel],
                    h["z0"][sel],
                    h["z1"][sel],
                    self._ox[tl, lod] + s_w * self._sx[tl, lod],
                    self._oy[tl, lod] - h["zt"][sel] * syk,
                    syk,
                    tl,
                    shade,
                ]
            )
            block[:, rank, col] = values
        out = []
        for gi in range(len(self._groups)):
            sl = slice(int(rays.g_off[gi]), int(rays.g_off[gi] + rays.g_w[gi]))
            b = np.ascontiguousarray(block[:, :, sl])
            out.append(
                _GroupCast(
                    float(rays.g_px[gi]),
                    float(rays.g_py[gi]),
                    rays.dx[None, sl].astype(np.float32),
                    rays.dy[None, sl].astype(np.float32),
                    k,
                    *(b[i] for i in range(len(_TABLE_FIELDS))),
                    has_tops=bool(np.any(b[f["kind"], :k] == _HORIZONTAL)),
                )
            )
        return out

    def _maps(self, rc: RayCast, view: _View) -> _PixelMap:
        """Per-pixel atlas lookup (mapx, mapy) and gain of ``view`` (cached per cast).

        Compiled (:func:`_k_fill_maps`) when numba is installed; the numpy
        implementation (:meth:`_maps_numpy`) is the reference it equals bit
        for bit.
        """
        cached = rc.maps.get(view.name)
        if cached is not None:
            return cached
        pm = self._maps_numpy(rc, view) if not JIT_AVAILABLE else self._maps_compiled(rc, view)
        rc.maps[view.name] = pm
        return pm

    def _spans(
        self, gc: _GroupCast, view: _View
    ) -> tuple[NDArray[np.int32], NDArray[np.int32], int]:
        """First and one-past-last row (K, W) each layer covers in ``view``; the
        first row that sees the floor."""
        h, k = view.height, gc.layers
        zc, cy, fy = view.zc, view.cy, view.fy
        split = int(np.count_nonzero(~view.below))  # first row that sees the floor
        with np.errstate(divide="ignore", invalid="ignore"):
            # Row span of every layer in this camera: vertical faces by height,
            # top faces between their entry and exit depth.
            tk, z0k, z1k = gc.t[:k], gc.z0[:k], gc.z1[:k]
            horiz = gc.kind[:k] == _HORIZONTAL
            lo = np.where(horiz, cy + fy * (zc - z1k) / gc.t_out[:k], cy + fy * (zc - z1k) / tk)
            hi = np.where(horiz, cy + fy * (zc - z1k) / tk, cy + fy * (zc - z0k) / tk)
            empty = ~np.isfinite(tk) | (horiz & ~(zc > z1k))
            lo = np.nan_to_num(lo, nan=h, posinf=h, neginf=-1.0)
            hi = np.nan_to_num(hi, nan=-1.0, posinf=h, neginf=-1.0)
        start = np.clip(np.floor(lo) + 1, 0, h).astype(np.int32)
        stop = np.clip(np.floor(hi) + 1, 0, h).astype(np.int32)
        stop = np.where(empty, start, np.maximum(stop, start))
        return start, stop, split

    def _maps_compiled(self, rc: RayCast, view: _View) -> _PixelMap:
        """:meth:`_maps_numpy` with the per-pixel work in one compiled pass."""
        gc = rc.groups[view.group]
        h, w = view.height, view.width
        if gc.layers + 2 > np.iinfo(np.int16).max:  # pragma: no cover - never in practice
            return self._maps_numpy(rc, view)
        start, stop, split = self._spans(gc, view)
        inv_p = np.float32(1.0 / HORIZONTAL_PERIOD)
        with np.errstate(invalid="ignore", over="ignore"):
            ay = gc.ay0 + np.float32(view.zc) * gc.sy
            by = gc.t * gc.sy
        mapx = np.empty((h, w), np.float32)
        mapy = np.empty((h, w), np.float32)
        label = np.empty((w, h), np.int16)
        _k_fill_maps(
            start,
            stop,
            split,
            gc.ax,
            ay,
            by,
            gc.kind,
            view.rowfac_t[0],
            view.bg_depth_t[0],
            view.bg_ox_t[0],
            view.bg_oy_t[0],
            view.bg_scale_t[0],
            np.float32(gc.px * inv_p),
            np.float32(gc.py * inv_p),
            np.ascontiguousarray(gc.dxw[0] * inv_p),
            np.ascontiguousarray(gc.dyw[0] * inv_p),
            mapx,
            mapy,
            label,
        )
        top_px = np.zeros(0, np.intp)
        top_depth = np.zeros(0, np.float32)
        if gc.has_tops:
            is_top = (gc.kind == _HORIZONTAL) & np.isfinite(gc.t)
            top_px = np.empty(h * w, np.intp)
            top_px = top_px[: _k_table_pixels(label, is_top, top_px)]
            if top_px.size:
                rows, cols = top_px // w, top_px % w
                cells = label[cols, rows].astype(np.intp) * w + cols
                top_depth = self._top_faces(gc, view, cells, rows, cols, mapx, mapy)
        return _PixelMap(mapx, mapy, top_px, top_depth, label, (gc.gain, gc.kind, gc.t))

    def _maps_numpy(self, rc: RayCast, view: _View) -> _PixelMap:
        """Per-pixel atlas lookup (mapx, mapy) and gain of ``view``, in numpy.

        Pixels are laid out column-major, (W, H): each image column is one
        run-length coded list of layers, expanded by repetition.
        """
        gc = rc.groups[view.group]
        h, w = view.height, view.width
        k = gc.layers
        zc = view.zc
        start, stop, split = self._spans(gc, view)
        cell, counts = _visible_runs(start, stop, k, h, split)
        # Attributes of each run's layer, then one value per pixel by repetition.
        with np.errstate(invalid="ignore", over="ignore"):
            tables = np.stack(
                [gc.ax, gc.ay0 + np.float32(zc) * gc.sy, gc.t * gc.sy, gc.gain, gc.kind, gc.t]
            ).reshape(6, -1)
        ax_r, ay_r, by_r, gain_r, kind_r, t_r = np.take(tables, cell, axis=1)
        mapx = np.repeat(ax_r, counts).reshape(w, h)
        gain = np.repeat(gain_r, counts).reshape(w, h)
        is_h = np.repeat(kind_r == _HORIZONTAL, counts).reshape(w, h)
        t_pix = np.repeat(t_r, counts).reshape(w, h)
        # Vertical faces: the atlas column is fixed per column, the row follows the height.
        with np.errstate(invalid="ignore"):
            mapy = np.repeat(ay_r, counts).reshape(w, h) - view.rowfac_t * np.repeat(
                by_r, counts
            ).reshape(w, h)
        # Floor and ceiling: per-row depth and mip level, world x, y wrapped to the tile.
        inv_p = np.float32(1.0 / HORIZONTAL_PERIOD)
        fxw = (gc.px * inv_p) + view.bg_depth_t * (gc.dxw.T * inv_p)
        fxw -= np.floor(fxw)
        fyw = (gc.py * inv_p) + view.bg_depth_t * (gc.dyw.T * inv_p)
        fyw -= np.floor(fyw)
        np.copyto(mapx, view.bg_ox_t + fxw * view.bg_scale_t, where=is_h)
        np.copyto(mapy, view.bg_oy_t + fyw * view.bg_scale_t, where=is_h)
        top_px = np.zeros(0, np.intp)
        top_depth = np.zeros(0, np.float32)
        if gc.has_tops:
            top_cm = np.flatnonzero(is_h.ravel() & np.isfinite(t_pix.ravel()))
            if top_cm.size:
                cells = np.repeat(cell, counts)[top_cm]
                rows, cols = top_cm % h, top_cm // h
                depth = self._top_faces(gc, view, cells, rows, cols, mapx.T, mapy.T)
                # Row-major flat indices, in increasing order, as the compiled path.
                top_rm = rows * w + cols
                order = np.argsort(top_rm, kind="stable")
                top_px, top_depth = top_rm[order], depth[order]
        # Images are sampled in row-major order (the atlas is read far more
        # coherently that way); transposing the maps is cheap.
        return _PixelMap(
            cv2.transpose(mapx),
            cv2.transpose(mapy),
            top_px,
            top_depth,
            pixel_gain=cv2.transpose(gain),
            pixel_is_h=np.ascontiguousarray(is_h.T),
            pixel_t=cv2.transpose(t_pix),
        )

    def _top_faces(
        self,
        gc: _GroupCast,
        view: _View,
        cells: NDArray[np.intp],
        rows: NDArray[np.intp],
        cols: NDArray[np.intp],
        mapx: NDArray[np.float32],
        mapy: NDArray[np.float32],
    ) -> NDArray[np.float32]:
        """Texture lookup of the pixels that see box or cylinder tops; their depth.

        ``rows`` and ``cols`` are the pixels, ``cells`` index the group's
        (K + 2, W) tables; ``mapx`` and ``mapy`` are (H, W) and written there.
        """
        dh = view.zc - gc.z1.ravel()[cells]
        depth = dh * view.invrow[rows, 0]
        tile = gc.tile.ravel()[cells].astype(np.intp)
        period = self.scene.atlas.period[tile]
        fx_ = (gc.px + depth * gc.dxw[0, cols]) / period
        fy_ = (gc.py + depth * gc.dyw[0, cols]) / period
        fx_ -= np.floor(fx_)
        fy_ -= np.floor(fy_)
        foot = depth * np.maximum(1.0, depth / np.maximum(np.abs(dh), 1e-3)) / view.fy
        lod = np.searchsorted(self._lod_edges, foot)
        tl = tile * self._levels + lod
        scale = self._wpx[tl]
        mapx[rows, cols] = self._oxf[tl] + fx_ * scale
        mapy[rows, cols] = self._oyf[tl] + fy_ * scale
        return depth.astype(np.float32)


_BLOCK = 32
"""Columns per block of the compiled per-pixel loops."""


@jit
def _k_fill_maps(
    start: NDArray[np.int32],
    stop: NDArray[np.int32],
    split: int,
    ax: NDArray[np.float32],
    ay: NDArray[np.float32],
    by: NDArray[np.float32],
    kind: NDArray[np.float32],
    rowfac: NDArray[np.float32],
    bg_depth: NDArray[np.float32],
    bg_ox: NDArray[np.float32],
    bg_oy: NDArray[np.float32],
    bg_scale: NDArray[np.float32],
    fx0: np.float32,
    fy0: np.float32,
    dxw: NDArray[np.float32],
    dyw: NDArray[np.float32],
    mapx: NDArray[np.float32],
    mapy: NDArray[np.float32],
    label: NDArray[np.int16],
) -> None:
    """Every pixel's table row and atlas lookup, as :meth:`Renderer._maps_numpy`.

    A pixel sees the nearest layer whose rows ``start <= v < stop`` cover
    it, else the ceiling (row K + 1) above ``split`` and the floor (row K)
    from it on. ``label`` (W, H) receives the table row of every pixel,
    ``mapx`` and ``mapy`` (H, W) its atlas coordinates. The float32
    arithmetic is the numpy version's, operation for operation.
    """
    k = start.shape[0]
    w = start.shape[1]
    h = rowfac.shape[0]
    for c in range(w):
        lab = label[c]
        for v in range(h):
            lab[v] = k if v >= split else k + 1
        for i in range(k - 1, -1, -1):  # nearer layers overwrite farther ones
            for v in range(start[i, c], stop[i, c]):
                lab[v] = i
    horizontal = np.float32(_HORIZONTAL)
    # Row by row within blocks of columns: the labels are read column-major
    # and the maps written row-major, both within the cache.
    for c0 in range(0, w, _BLOCK):
        c1 = min(c0 + _BLOCK, w)
        for v in range(h):
            rf = rowfac[v]
            depth = bg_depth[v]
            ox, oy, scale = bg_ox[v], bg_oy[v], bg_scale[v]
            for c in range(c0, c1):
                li = label[c, v]
                if kind[li, c] == horizontal:
                    fxw = fx0 + depth * dxw[c]
                    fxw = fxw - np.floor(fxw)
                    fyw = fy0 + depth * dyw[c]
                    fyw = fyw - np.floor(fyw)
                    mapx[v, c] = ox + fxw * scale
                    mapy[v, c] = oy + fyw * scale
                else:
                    mapx[v, c] = ax[li, c]
                    mapy[v, c] = ay[li, c] - rf * by[li, c]


@jit
def _k_table_pixels(
    label: NDArray[np.int16], cell: NDArray[np.bool_], out: NDArray[np.intp]
) -> int:
    """Row-major flat indices (increasing) of the pixels whose table row is
    flagged in ``cell`` (K + 2, W), written to ``out``; returns their count."""
    w, h = label.shape
    n = 0
    for v in range(h):
        for c in range(w):
            if cell[label[c, v], c]:
                out[n] = v * w + c
                n += 1
    return n


@jit
def _k_shade(
    img: NDArray[np.uint8],
    label: NDArray[np.int16],
    gain: NDArray[np.float32],
    noise: NDArray[np.float32],
    out: NDArray[np.uint8],
) -> None:
    """``out = round(clip(img * gain + noise, 0, 255))`` per pixel (no noise when empty).

    Each pixel's gain is row ``label[c, v]`` of the (K + 2, W) table
    ``gain``. Bit for bit what ``cv2.multiply`` (to float32) by the
    per-pixel gain, the noise addition, ``cv2.max`` and
    ``cv2.convertScaleAbs`` give, in one pass.
    """
    h, w = img.shape
    zero = np.float32(0.0)
    top = np.float32(255.0)
    with_noise = noise.shape[0] > 0
    for c0 in range(0, w, _BLOCK):
        c1 = min(c0 + _BLOCK, w)
        for v in range(h):
            for c in range(c0, c1):
                x = np.float32(img[v, c]) * gain[label[c, v], c]
                if with_noise:
                    x = x + noise[v * w + c]
                if x < zero:
                    x = zero
                r = np.rint(x)
                if r > top:
                    r = top
                out[v, c] = np.uint8(r)


def _visible_runs(
    start: NDArray[np.int32], stop: NDArray[np.int32], k: int, h: int, split: int
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Run-length code of what every pixel sees, column after column.

    Layer ``i`` covers rows ``start[i] <= v < stop[i]`` of its column; the
    nearest (smallest ``i``) covering layer wins; uncovered rows see the
    ceiling (row K + 1 of the tables) above ``split`` and the floor (row K)
    from it on. Each column is cut into the runs between all layer
    boundaries and the winner of each run found at once. Returns each run's
    index into the (K + 2, W) tables and its length in rows (column-major
    order: expanding by repetition gives a (W, H) array).
    """
    w = start.shape[1]
    edges = np.concatenate(
        [
            start,
            stop,
            np.full((1, w), split, np.int32),
            np.zeros((1, w), np.int32),
            np.full((1, w), h, np.int32),
        ],
        axis=0,
    )
    edges.sort(axis=0)
    lo, length = edges[:-1], np.diff(edges, axis=0)
    label = np.where(lo >= split, k, k + 1)
    if k:
        cover = (start[:, None, :] <= lo[None]) & (lo[None] < stop[:, None, :])
        label = np.where(cover.any(axis=0), cover.argmax(axis=0), label)
    cell = label * w + np.arange(w)[None, :]
    return cell.T.ravel().astype(np.intp), length.T.ravel().astype(np.intp)


# --------------------------------------------------------------------------- ray hits


class _Hits:
    """Ray hits as flat arrays over (column, primitive) pairs."""

    _FIELDS = ("col", "t", "t_out", "s", "nx", "ny", "z0", "z1", "zt", "tile", "kind", "full")

    def __init__(self) -> None:
        self.parts: dict[str, list[NDArray[Any]]] = {f: [] for f in self._FIELDS}

    def add(self, **arrays: object) -> None:
        n = np.asarray(arrays["col"]).shape[0]
        for name in self._FIELDS:
            a = np.asarray(arrays[name])
            if a.shape != (n,):
                # Scalars are expanded (np.full is much cheaper than broadcast_to).
                a = np.full(n, a, a.dtype) if a.ndim == 0 else np.broadcast_to(a, (n,))
            self.parts[name].append(a)

    def cat(self) -> dict[str, NDArray[Any]]:
        out = {}
        for name, parts in self.parts.items():
            out[name] = np.concatenate(parts) if parts else np.zeros(0)
        out["col"] = out["col"].astype(np.intp)
        out["full"] = out["full"].astype(bool)
        out["kind"] = out["kind"].astype(np.int8)
        return out


@dataclass(frozen=True)
class _Rays:
    """Every column ray of every group at one pose: "virtual columns", group after group."""

    px: NDArray[np.float64]
    py: NDArray[np.float64]
    """(C,) world position of each ray's optical centre, m."""
    dx: NDArray[np.float64]
    dy: NDArray[np.float64]
    """(C,) world direction of each ray per metre of depth."""
    fx: NDArray[np.float64]
    fy: NDArray[np.float64]
    """(C,) focal lengths of the ray's group, pixels (fy: the group's smallest)."""
    g_px: NDArray[np.float64]
    g_py: NDArray[np.float64]
    g_cf: NDArray[np.float64]
    g_sf: NDArray[np.float64]
    """(G,) optical centre and heading (cos, sin) of each group."""
    g_cx: NDArray[np.float64]
    g_fx: NDArray[np.float64]
    g_w: NDArray[np.intp]
    g_off: NDArray[np.intp]
    """(G,) principal column and focal length of each group's ray grid, its
    number of rays and its first virtual column."""
    g_grid_w: NDArray[np.intp]
    """(G,) width of each group's ray grid (equals g_w unless a subset is cast)."""
    g_sub: list[NDArray[np.intp]] | None = None
    """Per group, the (increasing) grid columns cast, or None: all of them."""

    def camera_frame(
        self, x: NDArray[np.float64], y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World points (...) -> (G, ...) forward and left coordinates in each group's frame."""
        shape = (-1,) + (1,) * np.ndim(x)
        dx = x[None] - self.g_px.reshape(shape)
        dy = y[None] - self.g_py.reshape(shape)
        cf, sf = self.g_cf.reshape(shape), self.g_sf.reshape(shape)
        return dx * cf + dy * sf, -dx * sf + dy * cf


def _columns(
    rays: _Rays,
    a_lo: NDArray[np.float64],
    a_hi: NDArray[np.float64],
    ok: NDArray[np.bool_],
    near: NDArray[np.float64] | None = None,
    limit: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """(primitive, virtual column) pairs of primitives seen between ray slopes a_lo..a_hi.

    ``a_lo``, ``a_hi``, ``ok`` and ``near`` are (G, N): per group and
    primitive. Pairs whose primitive is nowhere nearer than ``near`` (a lower
    bound of its depth) while the column already meets a floor-to-ceiling
    face at depth ``limit`` (C,) are hidden and dropped.
    """
    n = a_lo.shape[1]
    cx, fx = rays.g_cx[:, None], rays.g_fx[:, None]
    w = rays.g_grid_w[:, None]
    with np.errstate(invalid="ignore"):
        u_lo = np.ceil(cx - fx * a_hi - 1e-6)
        u_hi = np.floor(cx - fx * a_lo + 1e-6)
    u_lo = np.clip(np.nan_to_num(u_lo, nan=1e9), 0, w).astype(np.intp)
    u_hi = np.clip(np.nan_to_num(u_hi, nan=-1.0), -1, w - 1).astype(np.intp)
    if rays.g_sub is not None:
        # Grid spans -> spans of the cast subset (contiguous, as it increases).
        for g, m in enumerate(rays.g_sub):
            u_lo[g] = np.searchsorted(m, u_lo[g], side="left")
            u_hi[g] = np.searchsorted(m, u_hi[g], side="right") - 1
    counts = np.where(ok, np.maximum(u_hi - u_lo + 1, 0), 0).ravel()
    total = int(counts.sum())
    entry = np.repeat(np.arange(counts.size), counts)
    starts = np.cumsum(counts) - counts
    first = (u_lo + rays.g_off[:, None]).ravel()
    col = np.arange(total) - np.repeat(starts - first, counts)
    if near is not None and limit is not None and total:
        seen = near.ravel()[entry] < limit[col]
        entry, col = entry[seen], col[seen]
    return entry % n, col


def _cross(ax: Any, ay: Any, bx: Any, by: Any) -> Any:
    return ax * by - ay * bx


def _plane_hits(hits: _Hits, rays: _Rays, pl: _Planes) -> None:
    """Double-sided vertical rectangles: solve p + t d = A + u E."""
    if not len(pl.ax):
        return
    xa, ya = rays.camera_frame(pl.ax, pl.ay)
    xb, yb = rays.camera_frame(pl.ax + pl.ex, pl.ay + pl.ey)
    # Clip to the near plane before taking the column span.
    with np.errstate(divide="ignore", invalid="ignore"):
        yn = ya + (NEAR - xa) / (xb - xa) * (yb - ya)
        ba, bb = xa < NEAR, xb < NEAR
        sa = np.where(ba, yn / NEAR, ya / xa)
        sb = np.where(bb, yn / NEAR, yb / xb)
    prim, col = _columns(rays, np.minimum(sa, sb), np.maximum(sa, sb), ~(ba & bb))
    if not prim.size:
        return
    ex, ey = pl.ex[prim], pl.ey[prim]
    rx, ry = pl.ax[prim] - rays.px[col], pl.ay[prim] - rays.py[col]
    dx, dy = rays.dx[col], rays.dy[col]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = _cross(dx, dy, ex, ey)
        t = _cross(rx, ry, ex, ey) / den
        u = _cross(rx, ry, dx, dy) / den
    valid = (u >= -1e-6) & (u <= 1.0 + 1e-6) & (t > NEAR)
    t = np.where(valid, t, np.inf)
    length = np.hypot(ex, ey)
    hits.add(
        col=col,
        t=t,
        t_out=t,
        s=pl.s0[prim] + pl.sd[prim] * np.clip(u, 0.0, 1.0) * length,
        nx=-ey / length,
        ny=ex / length,
        z0=pl.z0[prim],
        z1=pl.z1[prim],
        zt=pl.zt[prim],
        tile=pl.tile[prim],
        kind=_VERTICAL,
        full=pl.full[prim],
    )


def _cylinder_hits(
    hits: _Hits,
    rays: _Rays,
    cyl: _Cylinders,
    periods: NDArray[np.float64],
    limit: NDArray[np.float64],
) -> None:
    """Pillars and people: the entry point and, seen from above, the top disc."""
    if not len(cyl.cx):
        return
    xc, yc = rays.camera_frame(cyl.cx, cyl.cy)
    d = np.hypot(xc, yc)
    ok = (d > cyl.r + 1e-6) & (xc + cyl.r > NEAR)
    with np.errstate(invalid="ignore"):
        beta = np.arctan2(yc, xc)
        delta = np.arcsin(np.clip(cyl.r / np.maximum(d, 1e-9), 0.0, 1.0))
    lim = 0.5 * math.pi - 1e-3
    a_lo = np.tan(np.clip(beta - delta, -lim, lim))
    a_hi = np.tan(np.clip(beta + delta, -lim, lim))
    prim, col = _columns(rays, a_lo, a_hi, ok, xc - cyl.r, limit)
    if not prim.size:
        return
    r = cyl.r[prim]
    rx, ry = rays.px[col] - cyl.cx[prim], rays.py[col] - cyl.cy[prim]
    dx, dy = rays.dx[col], rays.dy[col]
    qa = dx * dx + dy * dy
    qb = dx * rx + dy * ry
    disc = qb * qb - qa * (rx * rx + ry * ry - r * r)
    root = np.sqrt(np.maximum(disc, 0.0))
    t_in = (-qb - root) / qa
    t_out = (-qb + root) / qa
    valid = (disc > 0.0) & (t_in > NEAR)
    t_in = np.where(valid, t_in, np.inf)
    nx = (rx + t_in * dx) / r
    ny = (ry + t_in * dy) / r
    ang = np.arctan2(ny, nx) - cyl.a0[prim]
    s = ((ang / (2 * math.pi)) % 1.0) * periods[cyl.tile[prim]]
    hits.add(
        col=col,
        t=t_in,
        t_out=t_out,
        s=s,
        nx=nx,
        ny=ny,
        z0=cyl.z0[prim],
        z1=cyl.z1[prim],
        zt=cyl.zt[prim],
        tile=cyl.tile[prim],
        kind=_VERTICAL,
        full=cyl.full[prim],
    )
    _top_hits(hits, cyl, prim, col, t_in, t_out)


def _box_hits(hits: _Hits, rays: _Rays, bx: _Boxes, limit: NDArray[np.float64]) -> None:
    """Boxes: the face the ray enters (outward normal) and the top face."""
    if not len(bx.z1):
        return
    xc, yc = rays.camera_frame(bx.corners[..., 0], bx.corners[..., 1])  # (G, N, 4)
    front = xc > NEAR
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = yc / xc
    some_behind = ~front.all(axis=2)
    a_lo = np.where(some_behind, -np.inf, np.min(np.where(front, slope, np.inf), axis=2))
    a_hi = np.where(some_behind, np.inf, np.max(np.where(front, slope, -np.inf), axis=2))
    prim, col = _columns(rays, a_lo, a_hi, front.any(axis=2), xc.min(axis=2), limit)
    if not prim.size:
        return
    cx, cy = bx.corners[prim, :, 0], bx.corners[prim, :, 1]  # (P, 4)
    ex = np.roll(cx, -1, axis=1) - cx
    ey = np.roll(cy, -1, axis=1) - cy
    rx, ry = cx - rays.px[col, None], cy - rays.py[col, None]
    dx, dy = rays.dx[col, None], rays.dy[col, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        den = _cross(dx, dy, ex, ey)
        t = _cross(rx, ry, ex, ey) / den
        u = _cross(rx, ry, dx, dy) / den
    on = (u >= -1e-9) & (u <= 1.0 + 1e-9) & (t > NEAR)
    t_hit = np.where(on, t, np.inf)
    side = np.argmin(t_hit, axis=1)
    rows = np.arange(len(prim))
    t_in = t_hit[rows, side]
    t_out = np.max(np.where(on, t, -np.inf), axis=1)
    exs, eys = ex[rows, side], ey[rows, side]
    length = np.hypot(exs, eys)
    s = bx.side_s0[prim, side] + np.clip(u[rows, side], 0.0, 1.0) * length
    # Outward normal of a counter-clockwise polygon side: (ey, -ex) / length.
    hits.add(
        col=col,
        t=t_in,
        t_out=t_out,
        s=s,
        nx=eys / length,
        ny=-exs / length,
        z0=bx.z0[prim],
        z1=bx.z1[prim],
        zt=bx.zt[prim],
        tile=bx.tile[prim],
        kind=_VERTICAL,
        full=bx.full[prim],
    )
    _top_hits(hits, bx, prim, col, t_in, t_out)


def _top_hits(
    hits: _Hits,
    prims: _Prims,
    prim: NDArray[np.intp],
    col: NDArray[np.intp],
    t_in: NDArray[np.float64],
    t_out: NDArray[np.float64],
) -> None:
    """Top faces: horizontal layers between the entry and exit depth."""
    top = prims.top_tile[prim]
    sel = (top >= 0) & np.isfinite(t_in)
    if not sel.any():
        return
    p = prim[sel]
    hits.add(
        col=col[sel],
        t=t_in[sel] * (1.0 + 1e-7),
        t_out=np.maximum(t_out[sel], t_in[sel]),
        s=0.0,
        nx=1.0,
        ny=0.0,
        z0=prims.z1[p],
        z1=prims.z1[p],
        zt=0.0,
        tile=top[sel],
        kind=_HORIZONTAL,
        full=False,
    )


def _edge_pairs(gc: _GroupCast) -> NDArray[np.intp]:
    """(N,) columns j of a group cast such that a discontinuity lies between
    column j and j + 1, increasing.

    A discontinuity is a layer that starts or ends, another surface (texture
    tile or kind), a height span that steps, or a step in inverse depth or
    shading that the neighbouring column pairs do not continue (so a slanted
    wall or a round pillar, whose inverse depth and shading change smoothly,
    is not one; its silhouette is).
    """
    k, w = gc.layers, gc.t.shape[1]
    if k == 0 or w < 2:
        return np.zeros(0, np.intp)
    fin = np.isfinite(gc.t[:k])
    both = fin[:, 1:] & fin[:, :-1]
    with np.errstate(divide="ignore"):
        inv = np.where(fin, 1.0 / gc.t[:k], 0.0)
    scale = np.maximum(inv[:, 1:], inv[:, :-1])

    def unexplained(x: NDArray[np.floating[Any]]) -> NDArray[np.floating[Any]]:
        """Per pair, the smallest change of its step against either
        neighbouring pair (|step| when neither is on the same surface)."""
        d = np.where(both, x[:, 1:] - x[:, :-1], np.nan)
        prev = np.full_like(d, np.nan)
        prev[:, 1:] = d[:, :-1]
        after = np.full_like(d, np.nan)
        after[:, :-1] = d[:, 1:]
        out = np.abs(d)
        for o in (prev, after):
            dd = np.abs(d - o)
            out = np.where(np.isfinite(dd), np.fmin(out, dd), out)
        return np.nan_to_num(out, nan=0.0)

    def step(x: NDArray[np.float32], tol: float) -> NDArray[np.bool_]:
        return np.abs(x[:k, 1:] - x[:k, :-1]) > tol

    with np.errstate(invalid="ignore"):
        other = (
            (unexplained(inv) > EDGE_DEPTH_JUMP * scale)
            | (unexplained(gc.gain[:k].astype(np.float64)) > EDGE_GAIN_STEP)
            | (gc.tile[:k, 1:] != gc.tile[:k, :-1])
            | (gc.kind[:k, 1:] != gc.kind[:k, :-1])
            | step(gc.z0, EDGE_HEIGHT_STEP)
            | step(gc.z1, EDGE_HEIGHT_STEP)
        )
    return np.flatnonzero(((fin[:, 1:] != fin[:, :-1]) | (both & other)).any(axis=0))


def _sub_rays(pairs: NDArray[np.intp], k: int) -> NDArray[np.intp]:
    """Rays of the k times finer grid (see :class:`_FineCast`) between the
    centres of columns j and j + 1 for every j in ``pairs``: the half of each
    pixel where the discontinuity can lie (increasing, unique)."""
    off = np.arange(k) - 0.5 * (k - 1)
    right, left = np.flatnonzero(off > 0), np.flatnonzero(off < 0)
    m = np.concatenate(
        [(pairs[:, None] * k + right).ravel(), ((pairs[:, None] + 1) * k + left).ravel()]
    )
    return np.unique(m)


def _check_camera(cam: MountedCamera, world: World) -> None:
    """The renderer draws level cameras of a sane size inside the building."""
    if not cam.is_level:
        raise RenderError(
            "Renderer",
            f"camera {cam.name}",
            f"pitch {math.degrees(cam.mount.pitch):.1f} deg: the 2.5D renderer draws level "
            "cameras only (set pitch_deg: 0 and move the principal point cy to look down)",
        )
    k = cam.intrinsics
    if not (8 <= k.width <= 4096 and 8 <= k.height <= 4096):
        raise RenderError(
            "Renderer",
            f"camera {cam.name}",
            f"image size {k.width}x{k.height} outside 8..4096 pixels",
        )
    if not 0.0 < cam.mount.z < world.ceiling_height:
        raise RenderError(
            "Renderer",
            f"camera {cam.name}",
            f"height {cam.mount.z:.2f} m must be between the floor and the "
            f"ceiling ({world.ceiling_height:.2f} m)",
        )
