"""The simulator's 2.5D building: the data model.

A world is a flat floor carrying vertical things: walls (polylines with a
height), hinged doors set into walls, round pillars, box furniture and
people (stacked cylinders: clothes, then a skin-coloured head). Everything
is described in the world frame (x, y on the floor, z up; metres, radians).

Worlds come from YAML files (see ``robot/sim/worldfile.py`` and the files in
``robot/sim/worlds/``) or from ROS map_server maps, whose solid cells are
kept as a grid (``World.solid``) instead of as wall polylines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from robot.core.geometry import SE2
from robot.core.gridmap import GridMap

TEXTURES = (
    "plain",
    "posters",
    "brick",
    "panels",
    "wood",
    "door",
    "tiles",
    "carpet",
    "concrete",
    "glass",
    "fabric",
    "marble",
)
"""Procedural surface textures known to the renderer."""

BOX_KINDS = ("table", "chair", "couch", "display_case", "cabinet", "plant", "counter", "bench")
"""Kinds of box furniture (the renderer may style them by kind)."""


@dataclass(frozen=True)
class Surface:
    """How a surface looks."""

    texture: str = "plain"
    """One of :data:`TEXTURES`."""
    grey: float = 160.0
    """Mean brightness of the surface in the grey stereo cameras, 0-255."""
    rgb: tuple[int, int, int] = (160, 160, 160)
    """Mean colour in the colour camera, 0-255 each."""
    seed: int = 0
    """Variation of the procedural texture (posters, marks)."""


@dataclass(frozen=True)
class Wall:
    """A vertical wall along a polyline, standing on the floor."""

    name: str
    points: NDArray[np.float64]
    """Polyline vertices (N, 2), N >= 2, metres."""
    height: float
    """Height above the floor, m."""
    surface: Surface
    thickness: float = 0.1
    """Thickness, m: the renderer draws both faces, half of it either side of the
    centre line, as the collision model and the true map have them."""

    def segments(self) -> NDArray[np.float64]:
        """Segments (N-1, 2, 2): start and end point of each piece."""
        return np.stack([self.points[:-1], self.points[1:]], axis=1)

    def length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.points, axis=0), axis=1)))


@dataclass(frozen=True)
class Door:
    """A hinged door set into a wall.

    The door fills the gap ``[offset, offset + width]`` measured along its
    wall's polyline from the wall's first point; the whole gap lies on one
    segment of the wall. Above the door the wall continues (a lintel).
    """

    name: str
    wall: str
    """Name of the wall the door is set into."""
    offset: float
    """Distance along the wall from its first point to the near door jamb, m."""
    width: float
    """Door leaf width, m (Mobi's doors are 60-140 cm)."""
    height: float
    """Door leaf height, m."""
    open_deg: float
    """Opening angle: 0 closed; positive swings to the left of the wall's
    direction, negative to the right; up to +-120."""
    hinge_at_start: bool
    """True: hinge at the near jamb (offset); False: at the far jamb."""
    surface: Surface
    """The leaf's look; closed doors differ in brightness from the wall."""
    hinge: tuple[float, float] = (0.0, 0.0)
    """Hinge point (x, y), m; derived from the wall by the loader."""
    closed_angle: float = 0.0
    """Direction from the hinge along the closed leaf, rad; derived."""
    thickness: float = 0.04
    """Leaf thickness used for collisions and the 3D view, m."""

    @property
    def leaf_angle(self) -> float:
        """Direction from the hinge along the leaf as it stands, rad."""
        sign = 1.0 if self.hinge_at_start else -1.0
        return self.closed_angle + sign * math.radians(self.open_deg)

    def leaf_segment(self) -> NDArray[np.float64]:
        """The leaf as it stands: (2, 2) hinge point and free end, m."""
        h = np.array(self.hinge)
        a = self.leaf_angle
        return np.stack([h, h + self.width * np.array([math.cos(a), math.sin(a)])])

    def gap_segment(self) -> NDArray[np.float64]:
        """The doorway in the wall: (2, 2) from jamb to jamb, m."""
        h = np.array(self.hinge)
        a = self.closed_angle
        return np.stack([h, h + self.width * np.array([math.cos(a), math.sin(a)])])

    @property
    def is_open(self) -> bool:
        return abs(self.open_deg) > 5.0


@dataclass(frozen=True)
class Pillar:
    """A round pillar from floor to ceiling."""

    name: str
    center: tuple[float, float]
    radius: float
    height: float
    surface: Surface


@dataclass(frozen=True)
class Box:
    """Box furniture standing on the floor (table, chair, couch, display case...)."""

    name: str
    kind: str
    """What it is: table, chair, couch, display_case, cabinet, plant, counter, bench."""
    center: tuple[float, float]
    size: tuple[float, float]
    """Length along its own x and width along its own y, m."""
    yaw: float
    """Rotation, rad."""
    height: float
    surface: Surface
    top: Surface | None = None
    """Look of the top face (None = same as the sides)."""

    def corners(self) -> NDArray[np.float64]:
        """Footprint corners (4, 2), counter-clockwise, m."""
        hx, hy = self.size[0] / 2.0, self.size[1] / 2.0
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        return SE2(self.center[0], self.center[1], self.yaw).apply(local)


@dataclass(frozen=True)
class Person:
    """A standing person: a clothes cylinder with a skin-coloured head on top."""

    name: str
    position: tuple[float, float]
    group: str
    """Name of the group the person stands in ('' if alone)."""
    radius: float = 0.22
    """Body radius, m."""
    height: float = 1.72
    """Top of the head above the floor, m."""
    head_radius: float = 0.1
    head_height: float = 0.25
    """Head length (chin to crown), m."""
    skin: tuple[int, int, int] = (224, 172, 140)
    shirt: tuple[int, int, int] = (40, 70, 140)
    trousers: tuple[int, int, int] = (40, 40, 50)
    facing: float = 0.0
    """Direction the person faces, rad."""

    @property
    def shoulder_height(self) -> float:
        return self.height - self.head_height


@dataclass(frozen=True)
class HomeBase:
    """Where the robot refills its tray."""

    pose: SE2
    """Pose the robot docks at (facing out of the base), world frame."""
    size: tuple[float, float] = (0.8, 0.8)
    """Footprint of the floor marking, m."""


@dataclass(frozen=True)
class World:
    """A whole building for the simulator."""

    name: str
    source: str
    """File the world came from (for error messages and display)."""
    start: SE2
    """Robot start pose, world frame."""
    walls: tuple[Wall, ...] = ()
    doors: tuple[Door, ...] = ()
    pillars: tuple[Pillar, ...] = ()
    boxes: tuple[Box, ...] = ()
    people: tuple[Person, ...] = ()
    home: HomeBase | None = None
    floor: Surface = field(default_factory=lambda: Surface("tiles", 120.0, (150, 140, 125)))
    ceiling: Surface = field(default_factory=lambda: Surface("panels", 200.0, (225, 225, 220)))
    ceiling_height: float = 2.6
    """Ceiling height, m."""
    solid: GridMap | None = None
    """For worlds made from occupancy maps: cells that are solid from floor to
    ceiling, in place of wall polylines. Cell values are 100 (solid) or 0
    (floor); ``solid.occupied`` is the (H, W) boolean mask of solid cells."""
    solid_surface: Surface = field(default_factory=lambda: Surface("posters", 170.0))
    """Look of the grid walls of a map world."""

    def bounds(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of everything in the world, m."""
        pts: list[NDArray[np.float64]] = [np.array([[self.start.x, self.start.y]])]
        pts += [w.points for w in self.walls]
        pts += [
            np.array([p.center]) + np.array([[-p.radius, -p.radius], [p.radius, p.radius]])
            for p in self.pillars
        ]
        pts += [b.corners() for b in self.boxes]
        pts += [np.array([p.position]) for p in self.people]
        if self.solid is not None:
            pts.append(self.solid.extent_corners())
        allp = np.concatenate(pts, axis=0)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        return (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))

    def wall(self, name: str) -> Wall:
        for w in self.walls:
            if w.name == name:
                return w
        raise KeyError(name)

    def door(self, name: str) -> Door:
        for d in self.doors:
            if d.name == name:
                return d
        raise KeyError(name)

    def groups(self) -> dict[str, tuple[Person, ...]]:
        """People by group name, in file order ('' collects people standing alone)."""
        out: dict[str, list[Person]] = {}
        for p in self.people:
            out.setdefault(p.group, []).append(p)
        return {k: tuple(v) for k, v in out.items()}

    def wall_pieces(self) -> list[WallPiece]:
        """The walls as straight pieces, with the doorways cut out.

        Each wall segment is split at the doorways that sit on it; the pieces
        are the solid parts from the floor to the wall's height. Above each
        doorway the wall continues from the door's height up (see
        :meth:`lintels`).
        """
        gaps: dict[str, list[tuple[float, float]]] = {}
        for d in self.doors:
            gaps.setdefault(d.wall, []).append((d.offset, d.offset + d.width))
        pieces: list[WallPiece] = []
        for w in self.walls:
            cuts = sorted(gaps.get(w.name, []))
            along = 0.0
            for k, (a, b) in enumerate(w.segments()):
                seg_len = float(np.linalg.norm(b - a))
                if seg_len <= 0.0:
                    continue
                u = (b - a) / seg_len
                start = 0.0
                for c0, c1 in cuts:
                    lo, hi = c0 - along, c1 - along
                    if hi <= 0.0 or lo >= seg_len:
                        continue
                    lo, hi = max(lo, 0.0), min(hi, seg_len)
                    if lo > start:
                        pieces.append(
                            WallPiece(w.name, k, a + start * u, a + lo * u, start == 0.0, False, w)
                        )
                    start = hi
                if start < seg_len:
                    pieces.append(
                        WallPiece(w.name, k, a + start * u, b.copy(), start == 0.0, True, w)
                    )
                along += seg_len
        return pieces

    def lintels(self) -> list[tuple[Door, Wall]]:
        """Each door with the wall above it (from the door's height to the wall's)."""
        return [(d, self.wall(d.wall)) for d in self.doors]


@dataclass(frozen=True)
class WallPiece:
    """A straight solid part of a wall between doorways (floor to wall height)."""

    wall: str
    """Name of the wall it belongs to."""
    segment: int
    """Index of the wall segment it lies on."""
    start: NDArray[np.float64]
    """(2,) start point, m."""
    end: NDArray[np.float64]
    """(2,) end point, m."""
    starts_at_vertex: bool
    """True when the piece starts at a wall vertex (not at a door jamb)."""
    ends_at_vertex: bool
    """True when the piece ends at a wall vertex (not at a door jamb)."""
    owner: Wall
    """The wall itself (height, thickness, surface)."""
