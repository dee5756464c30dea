"""World files: YAML descriptions of 2.5D buildings, loaded with strict checks.

The format is documented in docs/WORLDS.md. :func:`load_world` is the one
entry point: a built-in world by name (``hallway``, ``office``,
``reception``), a world YAML file, or a ROS map_server ``map.yaml`` (handed
to :mod:`robot.sim.mapworld`). Every mistake in a file raises
:class:`~robot.core.errors.WorldError` naming the file and the item, e.g.
``hallway.yaml: doors[3] (d3): width 1.6 m exceeds the 1.2 m wall segment it
sits on``; no numpy or YAML traceback reaches the user.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from robot.core.configtool import describe_value as _kind
from robot.core.errors import WorldError
from robot.core.geometry import SE2, points_in_polygon
from robot.sim.body import Obstacles, segment_segment
from robot.sim.world import (
    BOX_KINDS,
    TEXTURES,
    Box,
    Door,
    HomeBase,
    Person,
    Pillar,
    Surface,
    Wall,
    World,
)

WORLDS_DIR = Path(__file__).resolve().parent / "worlds"
"""Folder of the built-in worlds (``NAME.yaml``)."""

DEFAULT_WALL_THICKNESS = 0.1
"""Wall thickness when a wall gives none, m."""
DEFAULT_DOOR_THICKNESS = 0.04
"""Door leaf thickness when a door gives none, m."""
MAX_OPEN_DEG = 120.0
"""Largest door opening angle, degrees."""

_TOP_KEYS = {
    "name": True,
    "description": False,
    "ceiling_height": True,
    "floor": True,
    "ceiling": True,
    "surfaces": False,
    "start": True,
    "home": False,
    "walls": True,
    "doors": False,
    "pillars": False,
    "boxes": False,
    "groups": False,
}
_WALL_KEYS = {
    "name": True,
    "points": True,
    "surface": True,
    "height": False,
    "thickness": False,
    "closed": False,
}
_DOOR_KEYS = {
    "name": True,
    "wall": True,
    "offset": True,
    "width": True,
    "height": True,
    "open_deg": True,
    "hinge": True,
    "surface": True,
    "thickness": False,
}
_PILLAR_KEYS = {"name": True, "center": True, "radius": True, "surface": True, "height": False}
_BOX_KEYS = {
    "name": True,
    "kind": True,
    "center": True,
    "size": True,
    "height": True,
    "surface": True,
    "yaw_deg": False,
    "top": False,
}
_GROUP_KEYS = {"name": True, "people": True}
_PERSON_KEYS = {
    "name": True,
    "position": True,
    "skin": True,
    "shirt": True,
    "trousers": True,
    "facing_deg": False,
    "radius": False,
    "height": False,
    "head_radius": False,
    "head_height": False,
}
_HOME_KEYS = {"pose": True, "size": False}
_SURFACE_KEYS = {"texture": False, "grey": False, "rgb": False, "seed": False, "like": False}


def builtin_worlds() -> list[str]:
    """Names of the worlds shipped in ``robot/sim/worlds``."""
    return sorted(p.stem for p in WORLDS_DIR.glob("*.yaml"))


def load_world(name_or_path: str, start: SE2 | None = None) -> World:
    """Load a world by built-in name, world YAML path or ROS map.yaml path.

    ``start`` overrides the world's start pose (it must lie on free floor).
    """
    name = str(name_or_path)
    if name in builtin_worlds():
        path = WORLDS_DIR / f"{name}.yaml"
        display = path.name
    else:
        path = Path(name).expanduser()
        display = name
        if not path.is_file():
            raise WorldError(
                display,
                "",
                f"no such world: not a built-in world ({', '.join(builtin_worlds())}) "
                "and no such file",
            )
        if path.suffix.lower() not in (".yaml", ".yml"):
            raise WorldError(display, "", "expected a world .yaml file or a ROS map .yaml file")
    data = _read_yaml(path, display)
    if isinstance(data, Mapping) and "image" in data and "resolution" in data:
        from robot.sim.mapworld import load_map_world

        return load_map_world(path, start)
    return parse_world(data, display, source=str(path), start=start)


def parse_world(
    data: Any, display: str, source: str | None = None, start: SE2 | None = None
) -> World:
    """Build and check a World from parsed YAML data; errors name ``display``."""
    return _Parser(display).world(data, source if source is not None else display, start)


# --------------------------------------------------------------------------- YAML


class _DuplicateKeyError(Exception):
    def __init__(self, key: object, line: int) -> None:
        super().__init__(key, line)
        self.key = key
        self.line = line


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping."""


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=True)
        try:
            dup = key in seen
        except TypeError:
            continue
        if dup:
            raise _DuplicateKeyError(key, key_node.start_mark.line + 1)
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=True)


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_yaml(path: Path, display: str) -> Any:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise WorldError(
            display, "", f"cannot read: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
    except _DuplicateKeyError as exc:
        raise WorldError(display, f"line {exc.line}", f"key {exc.key!r} given twice") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else ""
        raise WorldError(
            display, where, f"not valid YAML: {getattr(exc, 'problem', None) or exc}"
        ) from None


# --------------------------------------------------------------------------- parser


class _Parser:
    """Reads one world file; every error names the file and the item."""

    def __init__(self, display: str) -> None:
        self.display = display
        self.surfaces: dict[str, Surface] = {}
        self.person_items: list[str] = []

    def fail(self, item: str, problem: str) -> WorldError:
        return WorldError(self.display, item, problem)

    # ------------------------------------------------------------ primitives

    def fields(self, item: str, data: Any, keys: dict[str, bool]) -> dict[str, Any]:
        if not isinstance(data, Mapping):
            raise self.fail(item, f"expected a mapping, got {_kind(data)}")
        for key in data:
            if key not in keys:
                known = ", ".join(sorted(keys))
                raise self.fail(item, f"unknown key {key!r} (known: {known})")
        for key, required in keys.items():
            if required and key not in data:
                raise self.fail(item, f"missing required key '{key}'")
        return dict(data)

    def number(
        self,
        item: str,
        key: str,
        value: Any,
        *,
        gt: float | None = None,
        ge: float | None = None,
        le: float | None = None,
    ) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(item, f"{key}: expected a number, got {_kind(value)}")
        v = float(value)
        if not math.isfinite(v):
            raise self.fail(item, f"{key}: expected a finite number, got {value}")
        if gt is not None and not v > gt:
            raise self.fail(item, f"{key}: must be > {gt:g}, got {v:g}")
        if ge is not None and not v >= ge:
            raise self.fail(item, f"{key}: must be >= {ge:g}, got {v:g}")
        if le is not None and not v <= le:
            raise self.fail(item, f"{key}: must be <= {le:g}, got {v:g}")
        return v

    def integer(self, item: str, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(item, f"{key}: expected an integer, got {_kind(value)}")
        if not lo <= value <= hi:
            raise self.fail(item, f"{key}: must be in {lo}..{hi}, got {value}")
        return int(value)

    def string(self, item: str, key: str, value: Any) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(item, f"{key}: expected a non-empty string, got {_kind(value)}")
        return value

    def boolean(self, item: str, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(item, f"{key}: expected true or false, got {_kind(value)}")
        return value

    def vector(self, item: str, key: str, value: Any, n: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(item, f"{key}: expected a list of {n} numbers, got {_kind(value)}")
        return tuple(self.number(item, f"{key}[{i}]", v) for i, v in enumerate(value))

    def point(self, item: str, key: str, value: Any) -> tuple[float, float]:
        x, y = self.vector(item, key, value, 2)
        return (x, y)

    def rgb(self, item: str, key: str, value: Any) -> tuple[int, int, int]:
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            raise self.fail(item, f"{key}: expected [r, g, b] (0-255 each), got {_kind(value)}")
        r, g, b = (self.integer(item, f"{key}[{i}]", v, 0, 255) for i, v in enumerate(value))
        return (r, g, b)

    def pose(self, item: str, key: str, value: Any) -> SE2:
        x, y, th = self.vector(item, key, value, 3)
        return SE2(x, y, math.radians(th))

    def items(self, key: str, value: Any) -> list[Any]:
        if value is None:
            return []
        if not isinstance(value, list):
            raise self.fail(key, f"expected a list, got {_kind(value)}")
        return value

    @staticmethod
    def label(section: str, i: int, data: Any) -> str:
        name = data.get("name") if isinstance(data, Mapping) else None
        return f"{section}[{i}] ({name})" if isinstance(name, str) and name else f"{section}[{i}]"

    def surface(self, item: str, key: str, value: Any) -> Surface:
        """A surface given by preset name or as a mapping (``like`` starts from a preset)."""
        if key == item:
            return self._surface(item, "", value)
        return self._surface(item, key, value)

    def _surface(self, item: str, key: str, value: Any) -> Surface:
        k = f"{key}." if key else ""
        what = key or "surface"
        if isinstance(value, str):
            if value not in self.surfaces:
                known = ", ".join(sorted(self.surfaces)) or "none defined"
                raise self.fail(item, f"{what}: unknown surface {value!r} (surfaces: {known})")
            return self.surfaces[value]
        d = self.fields(item, value, _SURFACE_KEYS) if isinstance(value, Mapping) else None
        if d is None:
            raise self.fail(
                item, f"{what}: expected a surface name or a mapping, got {_kind(value)}"
            )
        base: Surface | None = None
        if "like" in d:
            like = d["like"]
            if not isinstance(like, str) or like not in self.surfaces:
                raise self.fail(item, f"{k}like: unknown surface {like!r}")
            base = self.surfaces[like]
        if base is None:
            for req in ("texture", "grey"):
                if req not in d:
                    raise self.fail(
                        item, f"{what}: missing required key '{req}' (or 'like' naming a surface)"
                    )
        texture = d.get("texture", base.texture if base else "plain")
        if texture not in TEXTURES:
            raise self.fail(
                item, f"{k}texture: unknown texture {texture!r} (known: {', '.join(TEXTURES)})"
            )
        grey = (
            self.number(item, f"{k}grey", d["grey"], ge=0.0, le=255.0)
            if "grey" in d
            else base.grey
            if base
            else 160.0
        )
        if "rgb" in d:
            rgb = self.rgb(item, f"{k}rgb", d["rgb"])
        elif base is not None and "grey" not in d:
            rgb = base.rgb
        else:
            g = int(round(grey))
            rgb = (g, g, g)
        seed = (
            self.integer(item, f"{k}seed", d["seed"], 0, 2**31 - 1)
            if "seed" in d
            else base.seed
            if base
            else 0
        )
        return Surface(str(texture), grey, rgb, seed)

    # ------------------------------------------------------------ the world

    def world(self, data: Any, source: str, start_override: SE2 | None) -> World:
        if not isinstance(data, Mapping):
            raise self.fail("", f"expected a mapping of world sections, got {_kind(data)}")
        top = self.fields("", data, _TOP_KEYS)
        name = self.string("name", "name", top["name"])
        if "description" in top and not isinstance(top["description"], str):
            raise self.fail("description", f"expected a string, got {_kind(top['description'])}")
        ceiling_height = self.number(
            "ceiling_height", "ceiling_height", top["ceiling_height"], gt=0.5, le=20.0
        )
        surfaces = top.get("surfaces") or {}
        if not isinstance(surfaces, Mapping):
            raise self.fail(
                "surfaces", f"expected a mapping of named surfaces, got {_kind(surfaces)}"
            )
        for sname, sdata in surfaces.items():
            if not isinstance(sname, str):
                raise self.fail("surfaces", f"surface names must be strings, got {_kind(sname)}")
            self.surfaces[sname] = self.surface(f"surfaces.{sname}", f"surfaces.{sname}", sdata)
        floor = self.surface("floor", "floor", top["floor"])
        ceiling = self.surface("ceiling", "ceiling", top["ceiling"])
        start = self.pose("start", "start", top["start"])

        walls = [
            self.wall(i, w, ceiling_height) for i, w in enumerate(self.items("walls", top["walls"]))
        ]
        raw_doors = self.items("doors", top.get("doors"))
        pillars = [
            self.pillar(i, p, ceiling_height)
            for i, p in enumerate(self.items("pillars", top.get("pillars")))
        ]
        boxes = [self.box(i, b) for i, b in enumerate(self.items("boxes", top.get("boxes")))]
        people = self.groups(self.items("groups", top.get("groups")))
        home = self.home(top["home"]) if "home" in top and top["home"] is not None else None

        self.unique_names(walls, raw_doors, pillars, boxes, people)
        by_name = {w.name: w for w in walls}
        doors = [self.door(i, d, by_name) for i, d in enumerate(raw_doors)]
        self.doors_apart(doors, raw_doors)

        world = World(
            name=name,
            source=source,
            start=start,
            walls=tuple(walls),
            doors=tuple(doors),
            pillars=tuple(pillars),
            boxes=tuple(boxes),
            people=tuple(people),
            home=home,
            floor=floor,
            ceiling=ceiling,
            ceiling_height=ceiling_height,
        )
        self.check_placement(world, raw_doors)
        if start_override is not None:
            world = dataclasses.replace(world, start=start_override)
            self.check_free(world, "start (override)", start_override)
        return world

    def wall(self, i: int, data: Any, ceiling_height: float) -> Wall:
        item = self.label("walls", i, data)
        d = self.fields(item, data, _WALL_KEYS)
        name = self.string(item, "name", d["name"])
        pts = d["points"]
        if not isinstance(pts, list):
            raise self.fail(item, f"points: expected a list of [x, y], got {_kind(pts)}")
        if len(pts) < 2:
            raise self.fail(item, f"points: a wall needs at least 2 points, got {len(pts)}")
        points = np.array([self.point(item, f"points[{k}]", p) for k, p in enumerate(pts)])
        closed = self.boolean(item, "closed", d["closed"]) if "closed" in d else False
        if closed:
            if len(points) < 3:
                raise self.fail(item, "closed: a closed wall needs at least 3 points")
            if not np.allclose(points[0], points[-1]):
                points = np.vstack([points, points[:1]])
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        for k in np.flatnonzero(seg < 1e-6):
            raise self.fail(item, f"points[{k + 1}] repeats points[{k}] (zero-length segment)")
        height = (
            self.number(item, "height", d["height"], gt=0.0, le=20.0)
            if "height" in d
            else ceiling_height
        )
        thickness = (
            self.number(item, "thickness", d["thickness"], gt=0.0, le=2.0)
            if "thickness" in d
            else DEFAULT_WALL_THICKNESS
        )
        surface = self.surface(item, "surface", d["surface"])
        return Wall(name, points, height, surface, thickness)

    def door(self, i: int, data: Any, walls: dict[str, Wall]) -> Door:
        item = self.label("doors", i, data)
        d = self.fields(item, data, _DOOR_KEYS)
        name = self.string(item, "name", d["name"])
        wall_name = self.string(item, "wall", d["wall"])
        if wall_name not in walls:
            raise self.fail(item, f"wall {wall_name!r} does not exist")
        wall = walls[wall_name]
        offset = self.number(item, "offset", d["offset"], ge=0.0)
        width = self.number(item, "width", d["width"], gt=0.0)
        height = self.number(item, "height", d["height"], gt=0.0)
        open_deg = self.number(item, "open_deg", d["open_deg"], ge=-MAX_OPEN_DEG, le=MAX_OPEN_DEG)
        hinge = d["hinge"]
        if hinge not in ("start", "end"):
            raise self.fail(item, f"hinge: must be 'start' or 'end', got {_kind(hinge)}")
        thickness = (
            self.number(item, "thickness", d["thickness"], gt=0.0, le=0.3)
            if "thickness" in d
            else DEFAULT_DOOR_THICKNESS
        )
        surface = self.surface(item, "surface", d["surface"])
        if height > wall.height + 1e-9:
            raise self.fail(
                item,
                f"height {height:g} m exceeds the {wall.height:g} m height of wall {wall_name}",
            )
        # Find the wall segment holding the near jamb.
        seg_lengths = np.linalg.norm(np.diff(wall.points, axis=0), axis=1)
        ends = np.cumsum(seg_lengths)
        total = float(ends[-1])
        if offset >= total - 1e-9:
            raise self.fail(
                item, f"offset {offset:g} m is past the end of wall {wall_name} ({total:g} m long)"
            )
        k = int(np.searchsorted(ends, offset, side="right"))
        k = min(k, len(seg_lengths) - 1)
        seg_start = float(ends[k] - seg_lengths[k])
        seg_len = float(seg_lengths[k])
        if width > seg_len + 1e-9:
            raise self.fail(
                item,
                f"width {width:g} m exceeds the {seg_len:g} m wall "
                f"segment it sits on (wall {wall_name}, segment {k})",
            )
        if offset + width > seg_start + seg_len + 1e-9:
            raise self.fail(
                item,
                f"runs past the end of its wall segment (wall {wall_name}, segment {k}: "
                f"offset {offset:g} + width {width:g} = {offset + width:g} m > "
                f"{seg_start + seg_len:g} m)",
            )
        a, b = wall.points[k], wall.points[k + 1]
        u = (b - a) / seg_len
        near = a + (offset - seg_start) * u
        far = near + width * u
        at_start = hinge == "start"
        hinge_pt = near if at_start else far
        closed_angle = math.atan2(u[1], u[0]) if at_start else math.atan2(-u[1], -u[0])
        return Door(
            name,
            wall_name,
            offset,
            width,
            height,
            open_deg,
            at_start,
            surface,
            (float(hinge_pt[0]), float(hinge_pt[1])),
            closed_angle,
            thickness,
        )

    def doors_apart(self, doors: list[Door], raw: list[Any]) -> None:
        by_wall: dict[str, list[int]] = {}
        for i, d in enumerate(doors):
            by_wall.setdefault(d.wall, []).append(i)
        for idx in by_wall.values():
            idx.sort(key=lambda i: doors[i].offset)
            for i, j in zip(idx, idx[1:], strict=False):
                if doors[j].offset < doors[i].offset + doors[i].width - 1e-9:
                    raise self.fail(
                        self.label("doors", j, raw[j]),
                        f"overlaps door {doors[i].name} on wall {doors[i].wall}",
                    )

    def pillar(self, i: int, data: Any, ceiling_height: float) -> Pillar:
        item = self.label("pillars", i, data)
        d = self.fields(item, data, _PILLAR_KEYS)
        name = self.string(item, "name", d["name"])
        center = self.point(item, "center", d["center"])
        radius = self.number(item, "radius", d["radius"], gt=0.0, le=10.0)
        height = (
            self.number(item, "height", d["height"], gt=0.0, le=20.0)
            if "height" in d
            else ceiling_height
        )
        return Pillar(name, center, radius, height, self.surface(item, "surface", d["surface"]))

    def box(self, i: int, data: Any) -> Box:
        item = self.label("boxes", i, data)
        d = self.fields(item, data, _BOX_KEYS)
        name = self.string(item, "name", d["name"])
        kind = d["kind"]
        if kind not in BOX_KINDS:
            raise self.fail(item, f"kind: must be one of {', '.join(BOX_KINDS)}, got {_kind(kind)}")
        center = self.point(item, "center", d["center"])
        sx, sy = self.vector(item, "size", d["size"], 2)
        if not (sx > 0 and sy > 0):
            raise self.fail(item, f"size: both sides must be > 0, got [{sx:g}, {sy:g}]")
        height = self.number(item, "height", d["height"], gt=0.0, le=20.0)
        yaw = math.radians(self.number(item, "yaw_deg", d["yaw_deg"])) if "yaw_deg" in d else 0.0
        surface = self.surface(item, "surface", d["surface"])
        top = self.surface(item, "top", d["top"]) if "top" in d else None
        return Box(name, str(kind), center, (sx, sy), yaw, height, surface, top)

    def groups(self, raw: list[Any]) -> list[Person]:
        people: list[Person] = []
        for g, gdata in enumerate(raw):
            gitem = self.label("groups", g, gdata)
            gd = self.fields(gitem, gdata, _GROUP_KEYS)
            gname = self.string(gitem, "name", gd["name"])
            members = gd["people"]
            if not isinstance(members, list) or not members:
                raise self.fail(gitem, f"people: expected a non-empty list, got {_kind(members)}")
            parsed: list[tuple[str, dict[str, Any]]] = []
            for k, pdata in enumerate(members):
                item = f"{gitem}.{self.label('people', k, pdata)}"
                parsed.append((item, self.fields(item, pdata, _PERSON_KEYS)))
            positions = [self.point(item, "position", pd["position"]) for item, pd in parsed]
            centre = np.mean(np.array(positions), axis=0)
            for (item, pd), pos in zip(parsed, positions, strict=True):
                self.person_items.append(item)
                if "facing_deg" in pd:
                    facing = math.radians(self.number(item, "facing_deg", pd["facing_deg"]))
                elif len(parsed) > 1:
                    facing = math.atan2(centre[1] - pos[1], centre[0] - pos[0])
                else:
                    facing = 0.0
                radius = (
                    self.number(item, "radius", pd["radius"], gt=0.05, le=1.0)
                    if "radius" in pd
                    else 0.22
                )
                height = (
                    self.number(item, "height", pd["height"], gt=0.5, le=2.5)
                    if "height" in pd
                    else 1.72
                )
                head_r = (
                    self.number(item, "head_radius", pd["head_radius"], gt=0.02, le=0.3)
                    if "head_radius" in pd
                    else 0.1
                )
                head_h = (
                    self.number(item, "head_height", pd["head_height"], gt=0.05, le=0.5)
                    if "head_height" in pd
                    else 0.25
                )
                if head_h >= height:
                    raise self.fail(
                        item, f"head_height {head_h:g} m must be below the height {height:g} m"
                    )
                people.append(
                    Person(
                        self.string(item, "name", pd["name"]),
                        pos,
                        gname,
                        radius,
                        height,
                        head_r,
                        head_h,
                        self.rgb(item, "skin", pd["skin"]),
                        self.rgb(item, "shirt", pd["shirt"]),
                        self.rgb(item, "trousers", pd["trousers"]),
                        facing,
                    )
                )
        return people

    def home(self, data: Any) -> HomeBase:
        d = self.fields("home", data, _HOME_KEYS)
        pose = self.pose("home", "pose", d["pose"])
        if "size" in d:
            sx, sy = self.vector("home", "size", d["size"], 2)
            if not (sx > 0 and sy > 0):
                raise self.fail("home", f"size: both sides must be > 0, got [{sx:g}, {sy:g}]")
            return HomeBase(pose, (sx, sy))
        return HomeBase(pose)

    def unique_names(
        self,
        walls: list[Wall],
        raw_doors: list[Any],
        pillars: list[Pillar],
        boxes: list[Box],
        people: list[Person],
    ) -> None:
        seen: dict[str, str] = {}

        def add(name: str, where: str) -> None:
            if name in seen:
                raise self.fail(where, f"duplicate name {name!r} (also used by {seen[name]})")
            seen[name] = where

        for i, w in enumerate(walls):
            add(w.name, f"walls[{i}] ({w.name})")
        for i, d in enumerate(raw_doors):
            item = self.label("doors", i, d)
            if isinstance(d, Mapping):
                add(self.string(item, "name", d.get("name")), item)
        for i, p in enumerate(pillars):
            add(p.name, f"pillars[{i}] ({p.name})")
        for i, b in enumerate(boxes):
            add(b.name, f"boxes[{i}] ({b.name})")
        for p, item in zip(people, self.person_items, strict=True):
            add(p.name, item)

    # ------------------------------------------------------------ placement

    def check_placement(self, world: World, raw_doors: list[Any]) -> None:
        # Lintels above doorways count only for people taller than the door.
        tallest = max((p.height for p in world.people), default=0.0)
        static = Obstacles.from_world(world, z_max=tallest, people=False)
        # People stand on free floor, apart from each other.
        if world.people:
            pos = np.array([p.position for p in world.people])
            clear = static.clearance(pos)
            for k, person in enumerate(world.people):
                if clear[k] < person.radius:
                    _, what = static.nearest(person.position)
                    raise self.fail(
                        self.person_items[k],
                        f"stands inside {what} (centre {max(float(clear[k]), 0.0):.2f} m from "
                        f"it, body radius {person.radius:g} m)",
                    )
            for i in range(len(world.people)):
                for j in range(i + 1, len(world.people)):
                    a, b = world.people[i], world.people[j]
                    d = math.dist(a.position, b.position)
                    if d < a.radius + b.radius:
                        raise self.fail(
                            self.person_items[j],
                            f"overlaps person {a.name} (centres {d:.2f} m apart, "
                            f"bodies need {a.radius + b.radius:.2f} m)",
                        )
        # An open door leaf swings into free space, not through walls or furniture.
        pieces = world.wall_pieces()
        for i, door in enumerate(world.doors):
            if not door.is_open:
                continue
            leaf = door.leaf_segment()
            u = (leaf[1] - leaf[0]) / door.width
            start = leaf[0] + u * min(0.1, door.width / 2)
            others = [
                p
                for p in pieces
                if not (p.wall == door.wall and p.segment == self._segment_of(world, door))
            ]
            if others:
                a = np.array([p.start for p in others])
                b = np.array([p.end for p in others])
                dist, _ = segment_segment(start[None], leaf[1][None], a, b)
                half = np.array([p.owner.thickness / 2 for p in others])
                k = int(np.argmin(dist[0] - half))
                if dist[0, k] - half[k] < door.thickness / 2:
                    raise self.fail(
                        self.label("doors", i, raw_doors[i]),
                        f"open leaf ({door.open_deg:g} deg) runs into wall {others[k].wall}",
                    )
            for p in world.pillars:
                dist, _ = segment_segment(
                    start[None], leaf[1][None], np.array([p.center]), np.array([p.center])
                )
                if dist[0, 0] < p.radius + door.thickness / 2:
                    raise self.fail(
                        self.label("doors", i, raw_doors[i]), f"open leaf runs into pillar {p.name}"
                    )
            for bx in world.boxes:
                c = bx.corners()
                dist, _ = segment_segment(start[None], leaf[1][None], c, np.roll(c, -1, axis=0))
                if dist.min() < door.thickness / 2 or points_in_polygon(leaf[1:], c)[0]:
                    raise self.fail(
                        self.label("doors", i, raw_doors[i]),
                        f"open leaf runs into {bx.kind} {bx.name}",
                    )
        self.check_free(world, "start", world.start)
        if world.home is not None:
            self.check_free(world, "home", world.home.pose)

    @staticmethod
    def _segment_of(world: World, door: Door) -> int:
        wall = world.wall(door.wall)
        ends = np.cumsum(np.linalg.norm(np.diff(wall.points, axis=0), axis=1))
        return min(int(np.searchsorted(ends, door.offset, side="right")), len(ends) - 1)

    def check_free(self, world: World, item: str, pose: SE2) -> None:
        # At floor level: a lintel over a doorway is no obstacle to a point on the floor
        # (SimBody checks the robot's whole footprint and height).
        obstacles = Obstacles.from_world(world, z_max=0.0)
        c, what = obstacles.nearest((pose.x, pose.y))
        if c <= 0.0:
            raise self.fail(item, f"({pose.x:g}, {pose.y:g}) lies inside {what}")
